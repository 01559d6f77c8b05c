"""The object-tuned hand window: v2c-hand-tune on a tiny corpus, the tuned network spliced into the
pretrained one, the -handtuned extractor, and a model trained on it carrying its network."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from v2c_translator import hand_tune, train
from v2c_translator.features import FeatureExtractor, load_backbone
from v2c_translator.inference import HAND_NET, ModelLoadError, Translator
from v2c_translator.schedule import LR_SCHEDULES

COMMANDS = ["righthand take cup", "lefthand take milk box", "righthand pour milk box to cup", "garbage"]


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory, frames_corpus):
    """4 clips (frames folders of 8 frames, 64×80 px) with a square moving across each, distinct
    colours per clip; the same clips in train, val and test."""

    def frame(i: int, j: int) -> np.ndarray:
        img = np.zeros((64, 80, 3), np.uint8)
        img[..., i % 3] = 60 + 40 * i
        img[30:50, 6 + 8 * j : 22 + 8 * j] = (60 * i % 256, 255 - 50 * i, 120 + 30 * i)
        return img

    return frames_corpus(tmp_path_factory.mktemp("tiny_hand"), COMMANDS, "h", 8, frame)


def test_object_label() -> None:
    assert hand_tune.object_label("righthand pour milk box to cup") == "milk box"
    assert hand_tune.object_label("garbage") == "garbage"


def test_spliced_network_is_the_pretrained_one_when_nothing_was_tuned(tmp_path) -> None:
    hand_tune.write_untuned(tmp_path / "same.pt")
    spliced, pretrained = (
        hand_tune.load_hand_net(tmp_path / "same.pt", "efficientnet-lite0"),
        load_backbone("efficientnet-lite0"),
    )
    x = torch.randn(2, 3, 128, 128)
    with torch.inference_mode():
        assert torch.allclose(spliced.extract_features(x), pretrained.extract_features(x), atol=1e-4)
    frames = np.random.default_rng(0).integers(0, 255, (3, 120, 160, 3), dtype=np.uint8)
    tuned = FeatureExtractor("efficientnet-lite0-grid3-handtuned", runtime="torch", hand_net=tmp_path / "same.pt")
    plain = FeatureExtractor("efficientnet-lite0-grid3-hand", runtime="torch")
    assert np.allclose(tuned(frames), plain(frames), atol=1e-3)
    assert tuned.cache_name.startswith("efficientnet-lite0-grid3-handtuned-") and plain.cache_name == plain.name


def test_hand_net_errors(tmp_path) -> None:
    with pytest.raises(ValueError, match="needs a tuned hand network"):
        FeatureExtractor("efficientnet-lite0-grid3-handtuned")
    with pytest.raises(ValueError, match="takes no tuned hand network"):
        FeatureExtractor("efficientnet-lite0-grid3-hand", hand_net=tmp_path / "x.pt")
    with pytest.raises(hand_tune.HandNetError, match="no such tuned hand network"):
        hand_tune.load_hand_net(tmp_path / "missing.pt", "efficientnet-lite0")
    hand_tune.write_untuned(tmp_path / "lite0.pt")
    with pytest.raises(hand_tune.HandNetError, match="tuned on efficientnet-lite0, not efficientnet-lite1"):
        hand_tune.load_hand_net(tmp_path / "lite0.pt", "efficientnet-lite1")
    (tmp_path / "junk.pt").write_bytes(b"not a torch file")
    with pytest.raises(hand_tune.HandNetError, match="corrupt or incompatible"):
        hand_tune.load_hand_net(tmp_path / "junk.pt", "efficientnet-lite0")
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "val.txt").write_text("")
    cfg = hand_tune.HandTuneConfig(dataset=str(tmp_path / "empty"), out=str(tmp_path / "o.pt"))
    with pytest.raises(ValueError, match="lr_schedule 'linear': one of constant, cosine"):
        hand_tune.HandTuneConfig(dataset="d", out="o.pt", lr_schedule="linear")
    with pytest.raises(ValueError, match="split 'val' has no clips"):
        hand_tune.split_maps(hand_tune._pretrained("efficientnet-lite0"), cfg.dataset, "val", cfg, progress=False)
    with pytest.raises(ValueError, match="a -handtuned extractor needs one"):
        train.TrainConfig(dataset="d", out="o", extractor="efficientnet-lite0-grid3-handtuned")


def test_hand_tune_then_train_and_translate(tiny_dataset, tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.setenv("V2C_DATA", str(tmp_path / "cache"))
    net = tmp_path / "hand.pt"
    argv = [str(tiny_dataset), "--out", str(net), "--n-frames", "4", "--frames", "3", "--batch-size", "2",
            "--max-epochs", "3", "--patience", "3", "--lr", "0.001", "--head-lr", "0.01", "--seed", "3", "--quiet"]  # fmt: skip
    assert hand_tune.main(argv) == 0
    out = capsys.readouterr().out
    assert f"tuned hand network: {net}" in out
    record = torch.load(net, weights_only=True)
    assert record["classes"] == sorted({"cup", "milk box", "garbage"})
    assert 1 <= record["best_epoch"] <= len(record["history"]) <= 3
    assert 0.0 <= record["val_object_acc"] <= 1.0 and record["config"]["seed"] == 3
    assert all(v.dtype == torch.float16 for v in record["tail"].values() if v.is_floating_point())
    # tuning changed the network: the hand cell differs from the pretrained one's, the grid does not
    frames = np.random.default_rng(1).integers(0, 255, (2, 64, 80, 3), dtype=np.uint8)
    tuned = FeatureExtractor("efficientnet-lite0-grid3-handtuned", hand_net=net)(frames).reshape(2, 1280, 10)
    plain = FeatureExtractor("efficientnet-lite0-grid3-hand")(frames).reshape(2, 1280, 10)
    assert np.allclose(tuned[..., :9], plain[..., :9], atol=1e-4)
    assert not np.allclose(tuned[..., 9], plain[..., 9], atol=1e-2)
    # the same seed tunes the same network
    assert hand_tune.main([*argv[:2], str(tmp_path / "again.pt"), *argv[3:]]) == 0
    again = torch.load(tmp_path / "again.pt", weights_only=True)
    assert all(torch.equal(again["tail"][k], v) for k, v in record["tail"].items())

    run = tmp_path / "run"
    args = ["--dataset", str(tiny_dataset), "--out", str(run), "--arch", "attention", "--rnn", "gru",
            "--extractor", "efficientnet-lite0-grid3-handtuned", "--hand-net", str(net), "--n-frames", "4",
            "--hidden", "32", "--embed", "16", "--lr", "0.02", "--batch-size", "2", "--max-epochs", "20",
            "--patience", "20", "--seed", "7", "--quiet"]  # fmt: skip
    assert train.main(args) == 0
    capsys.readouterr()
    assert (run / HAND_NET).read_bytes() == net.read_bytes()
    assert json.loads((run / "metrics.json").read_text())["test"]["exact_match"] == 1.0
    assert any(
        p.name.startswith("efficientnet-lite0-grid3-handtuned-") for p in (tmp_path / "cache" / "features").iterdir()
    )
    tr = Translator.load(run)
    assert tr.hand_net == run / HAND_NET
    (run / HAND_NET).unlink()
    with pytest.raises(ModelLoadError, match=f"missing {HAND_NET}"):
        Translator.load(run)


@pytest.mark.parametrize("schedule", LR_SCHEDULES)
def test_an_interrupted_hand_tune_resumes_to_the_network_an_uninterrupted_run_gives(
    tiny_dataset, tmp_path, monkeypatch, capsys, schedule
) -> None:
    monkeypatch.setenv("V2C_DATA", str(tmp_path / "cache"))

    def argv(out: str, *more: str) -> list[str]:  # dropout 0.5 and random frame draws: both generators matter
        return [str(tiny_dataset), "--out", str(tmp_path / out), "--n-frames", "4", "--frames", "3", "--batch-size",
                "2", "--max-epochs", "4", "--patience", "4", "--lr", "0.001", "--head-lr", "0.01", "--seed", "5",
                "--lr-schedule", schedule, "--quiet", *more]  # fmt: skip

    assert hand_tune.main(argv("straight.pt")) == 0
    real, calls = hand_tune.accuracy, []

    def stopped_in_epoch_3(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt  # after epoch 3's training steps
        return real(*args, **kwargs)

    monkeypatch.setattr(hand_tune, "accuracy", stopped_in_epoch_3)
    with pytest.raises(KeyboardInterrupt):
        hand_tune.main(argv("cut.pt"))
    monkeypatch.setattr(hand_tune, "accuracy", real)
    saved = hand_tune.checkpoint_path(tmp_path / "cut.pt")
    assert saved.name == "cut.checkpoint.pt" and not (tmp_path / "cut.pt").exists()
    assert len(torch.load(saved, weights_only=True)["history"]) == 2
    capsys.readouterr()
    assert hand_tune.main(argv("cut.pt")) == 1
    assert "cut.checkpoint.pt holds an unfinished run: pass --resume" in capsys.readouterr().err
    assert hand_tune.main(argv("cut.pt", "--frames", "2", "--resume")) == 1
    assert capsys.readouterr().err.strip().endswith("was saved by another run: it differs in config.frames")

    assert hand_tune.main(argv("cut.pt", "--resume")) == 0 and not saved.exists()
    a, b = (torch.load(tmp_path / f, weights_only=True) for f in ("straight.pt", "cut.pt"))
    assert [dict(h, seconds=0) for h in a["history"]] == [dict(h, seconds=0) for h in b["history"]]
    assert len(b["history"]) == 4 and a["best_epoch"] == b["best_epoch"]
    lrs = [h["lr"] for h in b["history"]]  # the rate at each epoch's end: a resumed schedule goes on where it was
    if schedule == "cosine":
        assert lrs == sorted(lrs, reverse=True) and lrs[0] < 0.001 and lrs[-1] == pytest.approx(0.0, abs=1e-12)
    else:
        assert lrs == [0.001] * 4
    assert a["tail"].keys() == b["tail"].keys() and all(torch.equal(a["tail"][k], b["tail"][k]) for k in a["tail"])
