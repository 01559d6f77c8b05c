"""v2c-train end to end on a tiny frames dataset (run folder, determinism) and v2c-translate on its model."""

from __future__ import annotations

import json
import shutil

import cv2
import numpy as np
import pytest
import torch

from v2c_common.annotations import Annotation, read_annotations, write_annotations
from v2c_translator import evaluation, train, translate_cli
from v2c_translator.schedule import LR_SCHEDULES

COMMANDS = ["righthand take cup", "lefthand open fridge", "bothhand carry pan", "garbage"]


def coloured_frame(i: int, j: int) -> np.ndarray:
    """Frame ``j`` of video ``i``: a colour of its own with a white band that moves frame by frame."""
    img = np.zeros((40, 56, 3), np.uint8)
    img[..., i % 3] = 60 + 40 * i
    img[:, 8 * j : 8 * j + 8] = 255
    return img


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory, frames_corpus):
    """4 videos (frames folders) of 6 frames, each a distinct colour; the same clips in train/val/test."""
    return frames_corpus(tmp_path_factory.mktemp("tiny_v2c"), COMMANDS, "t", 6, coloured_frame)


def test_v2c_train_writes_a_run_folder_and_reproduces(tiny_dataset, tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.setenv("V2C_DATA", str(tmp_path / "cache"))
    args = ["--dataset", str(tiny_dataset), "--out", str(tmp_path / "run1"), "--arch", "attention", "--rnn", "gru",
            "--n-frames", "4", "--hidden", "32", "--embed", "16", "--lr", "0.02", "--batch-size", "2",
            "--max-epochs", "15", "--patience", "15", "--seed", "7", "--threads", "2", "--quiet"]  # fmt: skip
    assert train.main(args) == 0
    out = capsys.readouterr().out
    assert "test: BLEU_4" in out and "run folder" in out
    run = tmp_path / "run1"
    assert {p.name for p in run.iterdir()} == {
        *("config.json", "vocab.json", "model.pt", "metrics.json", "curves.png", "spellings.json")
    }
    config = json.loads((run / "config.json").read_text())
    assert config["train"]["seed"] == 7 and config["train"]["arch"] == "attention" and config["seed"] == 7
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["test"]["exact_match"] == 1.0  # train == test here: it must have learnt the 4 clips
    assert 1 <= metrics["best_epoch"] <= metrics["epochs"] == len(metrics["history"])
    assert "gap_val_minus_test" in metrics and set(metrics["val"]) >= {"BLEU_4", "METEOR", "CIDEr", "verb_acc"}
    # the committed config alone reproduces the run
    assert train.main(["--config", str(run / "config.json"), "--out", str(tmp_path / "run2"), "--quiet"]) == 0
    capsys.readouterr()
    again = json.loads((tmp_path / "run2" / "metrics.json").read_text())
    assert again["history"] == [
        dict(h, seconds=a["seconds"]) for h, a in zip(metrics["history"], again["history"], strict=True)
    ]
    assert again["test"] == metrics["test"]

    # v2c-translate on a frames folder, a video file and the clip list
    video = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 15, (56, 40))
    for f in sorted((tiny_dataset / "videos" / "P01_cam01_P01_t1").iterdir()):
        writer.write(cv2.imread(str(f)))
    writer.release()
    js = tmp_path / "out.json"
    inputs = [str(tiny_dataset / "videos" / "P01_cam01_P01_t2"), str(video), str(tiny_dataset / "test.txt")]
    assert translate_cli.main([*inputs, "--model", str(run), "--json", str(js), "--beam", "2"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].split("\t")[:2] == ["P01_cam01_P01_t2", "bothhand carry pan"]
    assert lines[1].split("\t")[0] == "clip"
    assert lines[-1] == "exact match 4/4 (100.0%)"
    records = json.loads(js.read_text())
    assert len(records) == 6 and records[0]["clip"] == "P01_cam01_P01_t2"
    assert (
        records[0]["command"] == "bothhand carry pan" and f"{records[0]['confidence']:.3f}" == lines[0].split("\t")[2]
    )

    # v2c-eval translation: the results table over two model folders, Markdown and JSON
    md, js = tmp_path / "results.md", tmp_path / "results.json"
    argv = ["--model", str(run), "--model", str(tmp_path / "run2"), "--dataset", str(tiny_dataset), "--split", "test"]
    assert evaluation.main([*argv, "--markdown", str(md), "--json", str(js)]) == 0
    table = capsys.readouterr().out
    assert table.count("| Attention (ours) GRU | efficientnet-lite0 |") == 2 and "100.0%" in table
    assert "| Clip | Ground truth | Prediction |" in md.read_text()
    assert md.read_text().count("Commonest object confusions") == 2 and "| True target | Predicted |" in md.read_text()
    written = json.loads(js.read_text())
    assert written["results"]["test"][str(run)]["exact_match"] == 1.0
    truth = {a.clip_id: a.command for a in read_annotations(tiny_dataset / "test.txt")}
    assert written["predictions"]["test"][str(run)] == truth  # every clip's prediction, all exact
    assert written["results"]["test"][str(run)]["task_acc"] == 1.0 and "| Task (spelling aside) |" in table
    train_commands = [a.command for a in read_annotations(tiny_dataset / "train.txt")]
    ceiling = evaluation.naming_ceiling(train_commands, list(truth.values()))
    assert written["naming_ceiling"] == {"test": ceiling} and f"Naming ceiling: {100 * ceiling:.1f}%" in md.read_text()
    assert evaluation.main(["--model", str(tmp_path / "none"), "--dataset", str(tiny_dataset)]) == 1
    assert "no such model folder" in capsys.readouterr().err
    # ROOT:SPLIT scores another dataset's split in the same table, named after its folder
    other = tmp_path / "other_v2c"
    shutil.copytree(tiny_dataset, other)
    write_annotations(other / "test.txt", [Annotation("P01_cam01_P01_t0_1", 0, 5, "lefthand open fridge")])
    argv = ["--model", str(run), "--dataset", str(tiny_dataset), "--split", "test", "--split", f"{other}:test"]
    assert evaluation.main([*argv, "--markdown", str(md), "--json", str(js)]) == 0
    capsys.readouterr()
    results = json.loads(js.read_text())["results"]
    assert set(results) == {"test", "other_v2c:test"}
    assert results["test"][str(run)]["clips"] == 4 and results["other_v2c:test"][str(run)]["clips"] == 1
    assert results["other_v2c:test"][str(run)]["exact_match"] == 0.0  # its one clip is relabelled
    assert "## Split `other_v2c:test`" in md.read_text()
    assert evaluation.main([*argv[:4], "--split", f"{tmp_path / 'absent'}:test"]) == 1
    assert "absent: no such dataset folder" in capsys.readouterr().err
    write_annotations(other / "empty.txt", [])  # an empty split is an error that names it, not a crash
    assert evaluation.main([*argv[:4], "--split", f"{other}:empty"]) == 1
    assert "the split has no clips" in capsys.readouterr().err

    # v2c-ensemble joins the two runs and scores the ensemble; v2c-train retrains a member from its config
    ens = tmp_path / "ens"
    assert train.ensemble_main([str(run), str(tmp_path / "run2"), "--out", str(ens), "--quiet"]) == 0
    assert "ensemble of 2" in capsys.readouterr().out
    made = {"config.json", "vocab.json", "model-0.pt", "model-1.pt", "metrics.json", "curves.png", "spellings.json"}
    assert {p.name for p in ens.iterdir()} == made
    ens_metrics = json.loads((ens / "metrics.json").read_text())
    assert ens_metrics["members"] == ["run1", "run2"] and ens_metrics["test"]["exact_match"] == 1.0
    # --dataset scores the ensemble on another dataset's splits: there, the one test clip is relabelled
    assert (
        train.ensemble_main([str(run), str(tmp_path / "run2"), "--out", str(ens), "--dataset", str(other), "--quiet"])
        == 0
    )
    capsys.readouterr()
    other_metrics = json.loads((ens / "metrics.json").read_text())
    assert other_metrics["test"]["clips"] == 1 and other_metrics["test"]["exact_match"] == 0.0
    assert translate_cli.main([str(tiny_dataset / "test.txt"), "--model", str(ens)]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == "exact match 4/4 (100.0%)"
    argv = ["--config", str(ens / "config.json"), "--member", "1", "--out", str(tmp_path / "run3"), "--quiet"]
    assert train.main(argv) == 0
    capsys.readouterr()
    assert json.loads((tmp_path / "run3" / "metrics.json").read_text())["test"] == metrics["test"]
    assert train.main([*argv[:2], "--out", str(tmp_path / "run4"), "--quiet"]) == 1
    assert "is an ensemble of 2: pick one with --member K" in capsys.readouterr().err
    assert train.ensemble_main([str(run), str(ens), "--out", str(tmp_path / "bad"), "--quiet"]) == 1
    assert "already an ensemble" in capsys.readouterr().err

    assert translate_cli.main([str(tmp_path / "nothing.avi"), "--model", str(run)]) == 1
    assert "no such video" in capsys.readouterr().err
    broken = tmp_path / "broken"
    shutil.copytree(run, broken)
    (broken / "model.pt").write_bytes(b"\0" * 10)
    assert translate_cli.main([str(video), "--model", str(broken)]) == 1
    err = capsys.readouterr().err
    assert "corrupt" in err and err.count("\n") == 1


def test_commonest_spelling_trains_on_each_tasks_commonest_spelling_and_scores_the_real_ones(
    tmp_path_factory, frames_corpus, tmp_path, monkeypatch, capsys
) -> None:
    monkeypatch.setenv("V2C_DATA", str(tmp_path / "cache"))
    commands = ["righthand take milk box", "righthand take milk box", "righthand take milk", "lefthand take cup"]
    root = frames_corpus(tmp_path_factory.mktemp("milk_v2c"), commands, "m", 6, coloured_frame)
    real_fit, seen = train.fit, []

    def fit_recording_its_targets(*args, **kwargs):
        seen.append(list(args[2].commands))  # the training FeatureSet
        return real_fit(*args, **kwargs)

    monkeypatch.setattr(train, "fit", fit_recording_its_targets)
    args = ["--dataset", str(root), "--out", str(tmp_path / "run"), "--arch", "attention", "--rnn", "gru",
            "--n-frames", "4", "--hidden", "32", "--embed", "16", "--lr", "0.02", "--batch-size", "2",
            "--max-epochs", "15", "--patience", "15", "--seed", "7", "--threads", "2", "--quiet",
            "--commonest-spelling", "true"]  # fmt: skip
    assert train.main(args) == 0
    capsys.readouterr()
    assert seen == [["righthand take milk box"] * 3 + ["lefthand take cup"]]
    config = json.loads((tmp_path / "run" / "config.json").read_text())
    assert config["train"]["commonest_spelling"] is True
    test = json.loads((tmp_path / "run" / "metrics.json").read_text())["test"]
    # scored against the real commands: the third clip, read as the milk box spelt the common way, is
    # the right task but not the reference's spelling
    assert test["task_acc"] == 1.0 and test["exact_match"] == 0.75
    # the run folder's spelling table, from the real training commands, respells the rarer spelling
    table = json.loads((tmp_path / "run" / "spellings.json").read_text())
    assert table["respell"] == {"righthand take milk": "righthand take milk box"} and table["commands"] == 4


def test_v2c_train_bad_config_is_a_one_line_error(tmp_path, capsys) -> None:
    assert train.main(["--out", str(tmp_path / "x"), "--quiet"]) == 2
    assert "need at least --dataset and --out" in capsys.readouterr().err
    assert train.main(["--dataset", str(tmp_path / "none"), "--out", str(tmp_path / "x"), "--quiet"]) == 1
    assert "no annotation file" in capsys.readouterr().err


@pytest.mark.parametrize("schedule", LR_SCHEDULES)
def test_an_interrupted_v2c_train_resumes_to_the_model_an_uninterrupted_run_gives(
    tiny_dataset, tmp_path, monkeypatch, capsys, schedule
) -> None:
    monkeypatch.setenv("V2C_DATA", str(tmp_path / "cache"))

    def argv(out: str) -> list[str]:  # dropout: the resumed run must also restore torch's global generator
        return ["--dataset", str(tiny_dataset), "--out", str(tmp_path / out), "--arch", "paper", "--n-frames", "4",
                "--hidden", "32", "--embed", "16", "--dropout", "0.3", "--lr", "0.02", "--batch-size", "2",
                "--max-epochs", "6", "--patience", "6", "--seed", "3", "--threads", "1", "--lr-schedule", schedule,
                "--quiet"]  # fmt: skip

    assert train.main(argv("straight")) == 0
    real, calls = train.evaluate_loss_and_exact, []

    def stopped_in_epoch_4(*args, **kwargs):
        calls.append(1)
        if len(calls) == 4:
            raise KeyboardInterrupt  # as a user's Ctrl-C, after epoch 4's training steps
        return real(*args, **kwargs)

    monkeypatch.setattr(train, "evaluate_loss_and_exact", stopped_in_epoch_4)
    with pytest.raises(KeyboardInterrupt):
        train.main(argv("cut"))
    monkeypatch.setattr(train, "evaluate_loss_and_exact", real)
    run = tmp_path / "cut"
    checkpoint = run / train.CHECKPOINT
    assert not (run / "model.pt").exists() and len(torch.load(checkpoint, weights_only=True)["history"]) == 3
    capsys.readouterr()
    # a new run into its folder, or a resume with another config, is refused and the checkpoint kept
    assert train.main(argv("cut")) == 1
    assert "checkpoint.pt holds an unfinished run: pass --resume" in capsys.readouterr().err
    assert train.main([*argv("cut"), "--lr", "0.01", "--resume"]) == 1
    err = capsys.readouterr().err.strip()  # refused before the features load: only the config is compared
    assert err.endswith("was saved by another run: it differs in train.lr")
    assert checkpoint.is_file()

    assert train.main([*argv("cut"), "--resume"]) == 0
    assert not checkpoint.exists() and not checkpoint.with_name("checkpoint.pt.tmp").exists()
    straight, resumed = (json.loads((tmp_path / r / "metrics.json").read_text()) for r in ("straight", "cut"))
    drop = lambda h: {k: v for k, v in h.items() if k != "seconds"}  # noqa: E731
    assert [drop(h) for h in resumed["history"]] == [drop(h) for h in straight["history"]]
    assert len(resumed["history"]) == 6 and resumed["test"] == straight["test"]
    a, b = (torch.load(tmp_path / r / "model.pt", weights_only=True) for r in ("straight", "cut"))
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
