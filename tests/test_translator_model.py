"""Translator model: overfitting, masked loss, greedy = beam 1, save/load, model-folder errors (tiny synthetic data)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from v2c_common.vocabulary import Vocabulary
from v2c_translator.features import FEATURE_DIM, FeatureSet
from v2c_translator.hand_crop import hand_boxes
from v2c_translator.inference import ModelLoadError, Translator, load_captioner, save_model
from v2c_translator.models import ARCHS, RNNS, Captioner, ModelConfig, beam_decode, greedy_decode, sequence_loss
from v2c_translator.train import encode_targets, evaluate_loss_and_exact, fit

COMMANDS = [
    "righthand take milk box", "lefthand open cabinet", "righthand pour milk to cup", "bothhand transfer egg to pan",
    "righthand cut bread", "lefthand close fridge", "righthand stir pan", "garbage", "righthand place cup",
    "lefthand take spoon", "righthand reach bowl", "bothhand carry pan", "righthand crack egg", "wait",
    "righthand pour oil to pan", "lefthand hold bowl", "righthand put lid", "righthand scoop butter",
    "bothhand shake bottle", "righthand squeeze orange",
]  # fmt: skip


def synthetic_set(n_clips: int = 20, n_frames: int = 12, dim: int = 24, seed: int = 0) -> FeatureSet:
    """Clips whose features are a per-clip random pattern plus noise; some clips end in padding.
    float16, as the feature cache gives them."""
    rng = np.random.default_rng(seed)
    feats = rng.normal(size=(n_clips, 1, dim)) + 0.1 * rng.normal(size=(n_clips, n_frames, dim))
    masks = np.ones((n_clips, n_frames), dtype=bool)
    masks[::3, n_frames // 2 :] = False
    feats[~masks] = 0.0
    return FeatureSet([f"clip_{i}" for i in range(n_clips)], COMMANDS[:n_clips], feats.astype(np.float16), masks)


VOCAB = Vocabulary.build(COMMANDS)


def grid_of(arch: str) -> dict:
    """``cellattention`` attends over frames × cells: give it a 3-cell grid with a per-cell projection."""
    return {"cells": 3, "proj": 6} if arch == "cellattention" else {}


def small_model(arch: str = "paper", rnn: str = "lstm", seed: int = 0, dim: int = 24, n_frames: int = 12) -> Captioner:
    torch.manual_seed(seed)
    cfg = ModelConfig(
        vocab_size=len(VOCAB), arch=arch, rnn=rnn, feature_dim=dim, hidden=48, embed=32, n_frames=n_frames, max_words=10,
        **grid_of(arch),
    )  # fmt: skip
    return Captioner(cfg).eval()


@pytest.mark.parametrize(
    ("arch", "rnn"),
    [
        ("paper", "lstm"), ("paper", "gru"), ("attention", "lstm"), ("seq2seq", "gru"), ("meanpool", "lstm"),
        ("cellattention", "lstm"),
    ],
)  # fmt: skip
def test_model_overfits_20_clips_to_exact_match(arch: str, rnn: str) -> None:
    data = synthetic_set()
    cfg = ModelConfig(
        vocab_size=len(VOCAB), arch=arch, rnn=rnn, feature_dim=24, hidden=64, embed=32, n_frames=12, max_words=10,
        **grid_of(arch),
    )  # fmt: skip
    torch.set_num_threads(1)
    model, history, best = fit(
        cfg, VOCAB, data, data, lr=1e-2, batch_size=5, max_epochs=80, patience=80, seed=1, progress=False
    )
    f, m = torch.from_numpy(data.features).float(), torch.from_numpy(data.masks)
    pred, _ = greedy_decode(model, f, m)
    texts = [VOCAB.decode(p.tolist()) for p in pred]
    assert texts == data.commands
    assert history[best - 1].val_exact == 1.0
    assert history[-1].train_loss < history[0].train_loss / 10


def test_masked_loss_ignores_padding() -> None:
    model = small_model().train()
    data = synthetic_set(6)
    x, y = encode_targets(VOCAB, data.commands[:6], max_words=10)
    tm = y != 0
    assert (~tm).any(), "the batch must contain padded targets"
    f, m = torch.from_numpy(data.features[:6]).float(), torch.from_numpy(data.masks[:6])
    logits = model(f, m, x)
    loss = sequence_loss(logits, y, tm)
    y2 = torch.where(tm, y, torch.randint_like(y, 3, len(VOCAB)))
    x2 = x.clone()
    x2[~tm] = 5  # inputs after EOC only feed positions that are padding themselves
    logits2 = model(f, m, x2)
    assert torch.equal(sequence_loss(logits2, y2, tm), loss)
    assert torch.equal(sequence_loss(logits + 5.0 * (~tm)[..., None] * torch.randn_like(logits), y, tm), loss)
    # and the mask really matters: counting padding changes the loss
    assert not torch.isclose(sequence_loss(logits, y2, torch.ones_like(tm)), loss)


@pytest.mark.parametrize("arch", ARCHS)
def test_teacher_forcing_equals_stepwise_decoding_over_the_full_encoder(arch: str) -> None:
    """forward() (which may skip encoder states the decoder never reads) = step() over a full encoding."""
    model = small_model(arch, "lstm", seed=2)
    data = synthetic_set(5, seed=6)
    f, m = torch.from_numpy(data.features).float(), torch.from_numpy(data.masks)
    x, _ = encode_targets(VOCAB, data.commands[:5], max_words=10)
    with torch.inference_mode():
        memory = model.encode(f, m)
        state = model.init_state(memory)
        steps = []
        for t in range(x.shape[1]):
            lt, state = model.step(memory, state, x[:, t], t)
            steps.append(lt)
        assert torch.allclose(model(f, m, x), torch.stack(steps, dim=1), atol=1e-6)


@pytest.mark.parametrize("arch", ARCHS)
@pytest.mark.parametrize("rnn", RNNS)
def test_beam_width_1_equals_greedy(arch: str, rnn: str) -> None:
    model = small_model(arch, rnn, seed=3)
    data = synthetic_set(8, seed=4)
    f, m = torch.from_numpy(data.features).float(), torch.from_numpy(data.masks)
    tokens, logprob = greedy_decode(model, f, m)
    for i in range(len(f)):
        seq, score = beam_decode(model, f[i : i + 1], m[i : i + 1], width=1)
        g = tokens[i].tolist()
        g = g[: g.index(2) + 1] if 2 in g else g
        assert seq == g
        assert score == pytest.approx(float(logprob[i]), abs=1e-5)
    wide, _ = beam_decode(model, f[:1], m[:1], width=4)
    assert len(wide) <= model.cfg.max_words


def test_beam_search_finds_a_better_sequence_than_greedy_when_one_exists() -> None:
    """A hand-built decoder where the greedy first word leads to a poor continuation."""

    class Toy(Captioner):
        def step(self, memory, state, prev, t):
            v = self.cfg.vocab_size
            logits = torch.full((prev.shape[0], v), -20.0)
            for r, p in enumerate(prev.tolist()):
                if p == 1:  # BOS: word 4 (0.55) or word 5 (0.45)
                    logits[r, 4], logits[r, 5] = np.log(0.55), np.log(0.45)
                elif p == 4:  # then EOC is unlikely: spread over words 6..9
                    logits[r, 6:10] = np.log(0.25)
                else:
                    logits[r, 2] = 0.0  # EOC
            return logits, state

    toy = Toy(ModelConfig(vocab_size=12, feature_dim=4, hidden=8, embed=8, n_frames=2, max_words=3)).eval()
    f, m = torch.zeros(1, 2, 4), torch.ones(1, 2, dtype=torch.bool)
    greedy, g_lp = greedy_decode(toy, f, m)
    beam, b_lp = beam_decode(toy, f, m, width=3)
    assert greedy[0, 0].item() == 4
    assert beam == [5, 2]
    assert b_lp > float(g_lp[0])


def test_save_load_gives_identical_outputs(tmp_path) -> None:
    model = small_model("attention", "gru", seed=5, dim=FEATURE_DIM, n_frames=30)
    data = synthetic_set(4, n_frames=30, dim=FEATURE_DIM)
    f, m = torch.from_numpy(data.features).float(), torch.from_numpy(data.masks)
    x, _ = encode_targets(VOCAB, data.commands[:4], 10)
    save_model(tmp_path / "fp32", model, VOCAB, "efficientnet-lite0", metrics={"x": 1}, dtype=torch.float32)
    loaded, vocab, config = load_captioner(tmp_path / "fp32")
    assert vocab == VOCAB and config["extractor"] == "efficientnet-lite0"
    with torch.inference_mode():
        assert torch.equal(loaded(f, m, x), model(f, m, x))
    # float16 storage (the default): loading gives exactly the model with float16-rounded weights
    save_model(tmp_path / "fp16", model, VOCAB, "efficientnet-lite0")
    loaded16, _, _ = load_captioner(tmp_path / "fp16")
    rounded = small_model("attention", "gru", dim=FEATURE_DIM, n_frames=30)
    rounded.load_state_dict({k: v.half().float() for k, v in model.state_dict().items()})
    with torch.inference_mode():
        assert torch.equal(loaded16(f, m, x), rounded(f, m, x))
    a, b = Translator.load(tmp_path / "fp16"), Translator.load(tmp_path / "fp16")
    for beam in (1, 3):
        ta = a.translate_features(data.features[1][data.masks[1]], beam=beam)
        tb = b.translate_features(data.features[1][data.masks[1]], beam=beam)
        assert ta == tb
        assert 0.0 <= ta.confidence <= 1.0 and ta.text == " ".join(ta.tokens)


def test_model_folder_errors_are_clear(tmp_path) -> None:
    with pytest.raises(ModelLoadError, match="no such model folder"):
        Translator.load(tmp_path / "nope")
    d = tmp_path / "m"
    save_model(d, small_model(dim=FEATURE_DIM, n_frames=30), VOCAB, "efficientnet-lite0")
    (d / "model.pt").write_bytes(b"not a torch file at all")
    with pytest.raises(ModelLoadError, match="corrupt or incompatible weights"):
        Translator.load(d)
    save_model(d, small_model(dim=FEATURE_DIM, n_frames=30), VOCAB, "efficientnet-lite0")
    Vocabulary(["milk", "egg"]).save(d / "vocab.json")
    with pytest.raises(ModelLoadError, match="vocabulary mismatch"):
        Translator.load(d)
    (d / "vocab.json").unlink()
    with pytest.raises(ModelLoadError, match=r"missing vocab\.json") as err:
        Translator.load(d)
    assert "\n" not in str(err.value)


def test_the_translator_spells_its_commands_as_its_folders_spelling_table_says(tmp_path) -> None:
    """``spellings.json`` respells a decoded command (its probability stays the decoder's own
    spelling's); an ensemble folder keeps its first member's table; a malformed table, or one
    that respells into words the vocabulary lacks, is refused clearly."""
    import json

    from v2c_translator.inference import SPELLINGS, save_ensemble, save_spellings

    d = tmp_path / "u"
    tr = Translator.create_untrained(d, rnn="gru", hidden=32)
    clip = np.random.default_rng(0).random((12, FEATURE_DIM), dtype=np.float32)
    own = tr.translate_features(clip)
    assert tr.spellings == {} and not (d / SPELLINGS).exists()
    (d / SPELLINGS).write_text(json.dumps({"respell": {own.text: "righthand take milk box"}}))
    spelt = Translator.load(d).translate_features(clip)
    assert spelt.text == "righthand take milk box" and spelt.tokens == ["righthand", "take", "milk", "box"]
    assert spelt.confidence == own.confidence
    save_ensemble(tmp_path / "ens", [d])
    assert Translator.load(tmp_path / "ens").translate_features(clip).text == "righthand take milk box"
    milk = ["righthand take milk box", "righthand take milk", "righthand take milk box"]
    coffee = ["righthand take kettle", "righthand take coffee", "righthand take coffee"]  # both the kettle
    oil = ["righthand take oil bottle", "righthand take oil", "righthand take oil"]  # the robot's bottle; nothing
    from v2c_translator.evaluation import spelling_table

    assert spelling_table(oil)["righthand take oil bottle"] == "righthand take oil"  # left out below
    path = save_spellings(d, milk + coffee + oil, "t train")
    assert json.loads(path.read_text()) == {
        "source": "t train",
        "commands": 9,
        "respell": {"righthand take milk": "righthand take milk box", "righthand take kettle": "righthand take coffee"},
    }
    (d / SPELLINGS).write_text("{not json")
    with pytest.raises(ModelLoadError, match="malformed spelling table"):
        Translator.load(d)
    (d / SPELLINGS).write_text(json.dumps({"respell": {own.text: "righthand take unicorn"}}))
    with pytest.raises(ModelLoadError, match="words the vocabulary lacks"):
        Translator.load(d)


def test_translate_features_samples_and_pads_like_training(tmp_path) -> None:
    tr = Translator.create_untrained(tmp_path / "u", rnn="gru", hidden=32)
    assert (tr.n_frames, tr.feature_dim) == (30, FEATURE_DIM)
    rng = np.random.default_rng(0)
    long_clip = rng.random((95, FEATURE_DIM), dtype=np.float32)
    f, m = tr._prepare(long_clip)
    assert m.all() and np.array_equal(f[0], long_clip[0]) and np.array_equal(f[-1], long_clip[-1])
    short = long_clip[:7]
    f, m = tr._prepare(short)
    assert m.sum() == 7 and np.array_equal(f[:7], short)
    assert np.allclose(f[7:], tr.extractor.padding_feature)
    t = tr.translate_features(short, beam=2)
    assert all(w in tr.vocab for w in t.tokens)
    for bad in (
        np.zeros((0, FEATURE_DIM), np.float32),
        np.zeros((5, 7), np.float32),
        np.full((3, FEATURE_DIM), np.nan, np.float32),
    ):
        with pytest.raises(ValueError):
            tr.translate_features(bad)
    with pytest.raises(ValueError, match="beam"):
        tr.translate_features(short, beam=0)
    frames = rng.integers(0, 255, (40, 48, 64, 3), dtype=np.uint8)
    tf = tr.translate_frames(frames)
    assert tf == tr.translate_features(tr.extract(frames[np.round(np.linspace(0, 39, 30)).astype(int)]))


def test_a_hand_model_translates_a_streamed_clip_as_it_translates_the_whole_clip(tmp_path) -> None:
    """The node extracts every frame as it comes (:meth:`Translator.stream`) and samples the
    features at the clip's end; ``translate_frames`` extracts only the sampled frames. Both track
    the hand over every frame, so both give the same command."""
    tr = Translator.create_untrained(tmp_path / "m", extractor="efficientnet-lite0-grid3-hand", arch="cellattention")
    assert tr.model.cfg.cells == 10 and tr.feature_dim == 10 * FEATURE_DIM
    rng = np.random.default_rng(3)
    frames = np.repeat(rng.integers(0, 255, (1, 120, 160, 3), dtype=np.uint8), 36, axis=0)
    for i, f in enumerate(frames):
        f[: 30 + 2 * i, 40 + 2 * i : 50 + 2 * i] = 250  # an arm reaching down to the right
    stream = tr.stream()
    streamed = np.concatenate([stream(frames[i : i + 8]) for i in range(0, len(frames), 8)])
    whole = tr.translate_frames(frames)
    online = tr.translate_features(streamed)
    assert online.text == whole.text and online.confidence == pytest.approx(whole.confidence, rel=1e-4)
    picked = np.round(np.linspace(0, 35, 30)).astype(int)
    np.testing.assert_allclose(streamed[picked], tr.extract(frames[picked], hand_boxes(frames)[picked]), atol=1e-4)


def test_centred_features_ignore_the_static_scene() -> None:
    """With ``center``, adding one vector to every real frame of a clip (a different table, wall,
    lighting offset) does not change the output; without it, it does."""
    data = synthetic_set(4, seed=8)
    f, m = torch.from_numpy(data.features).float(), torch.from_numpy(data.masks)
    x, _ = encode_targets(VOCAB, data.commands[:4], max_words=10)
    shifted = f + torch.randn(4, 1, f.shape[-1]) * m[..., None]
    for center in (True, False):
        torch.manual_seed(0)
        cfg = ModelConfig(
            vocab_size=len(VOCAB), arch="attention", feature_dim=24, hidden=16, embed=8, n_frames=12, center=center
        )
        model = Captioner(cfg).eval()
        with torch.inference_mode():
            same = torch.allclose(model(f, m, x), model(shifted, m, x), atol=1e-5)
        assert same == center


def test_uncentred_cells_keep_what_stays_in_them() -> None:
    """With ``uncentred=1`` a shift of the grid cells is still centred away, one of the last cell
    (the hand window) is not."""
    data = synthetic_set(4, seed=8)
    f, m = torch.from_numpy(data.features).float(), torch.from_numpy(data.masks)  # 24 values: 8 channels x 3 cells
    x, _ = encode_targets(VOCAB, data.commands[:4], max_words=10)
    last = (torch.arange(24) % 3 == 2).float()
    shift = torch.randn(4, 1, 24) * m[..., None]
    torch.manual_seed(0)
    cfg = ModelConfig(
        vocab_size=len(VOCAB), arch="cellattention", feature_dim=24, hidden=16, embed=8, n_frames=12,
        center=True, cells=3, proj=4, uncentred=1,
    )  # fmt: skip
    model = Captioner(cfg).eval()
    with torch.inference_mode():
        out = model(f, m, x)
        assert torch.allclose(out, model(f + shift * (1 - last), m, x), atol=1e-5)
        assert not torch.allclose(out, model(f + shift * last, m, x), atol=1e-3)
    with pytest.raises(ValueError, match="uncentred"):
        ModelConfig(vocab_size=len(VOCAB), feature_dim=24, cells=3, uncentred=4)


def test_hand_dropout_hides_the_hand_cell_in_training_only() -> None:
    """``hand_dropout=1``: in training the hand cell's values do not reach the output, the grid
    cells' do; when decoding (eval mode) the hand cell counts again. ``0.5`` drops some clips'
    hand cells and not others; out-of-range rates, or a rate without a hand cell, are refused."""
    data = synthetic_set(8, seed=9)
    f, m = torch.from_numpy(data.features).float(), torch.from_numpy(data.masks)  # 8 channels x 3 cells
    x, _ = encode_targets(VOCAB, data.commands[:8], max_words=10)
    last = (torch.arange(24) % 3 == 2).float()
    noise = torch.randn(8, 12, 24)
    base = dict(vocab_size=len(VOCAB), arch="cellattention", feature_dim=24, hidden=16, embed=8, n_frames=12)
    torch.manual_seed(0)
    model = Captioner(ModelConfig(**base, cells=3, proj=4, uncentred=1, hand_dropout=1.0)).train()
    with torch.no_grad():
        out = model(f, m, x)
        assert torch.allclose(out, model(f + noise * last, m, x), atol=1e-6)
        assert not torch.allclose(out, model(f + noise * (1 - last), m, x), atol=1e-3)
        model.eval()
        assert not torch.allclose(model(f, m, x), model(f + noise * last, m, x), atol=1e-3)
        half = Captioner(ModelConfig(**base, cells=3, proj=4, uncentred=1, hand_dropout=0.5)).train()
        torch.manual_seed(1)
        a = half(f, m, x)
        torch.manual_seed(1)  # the same clips dropped: only the kept clips' outputs move
        moved = (a - half(f + noise * last, m, x)).abs().flatten(1).amax(1) > 1e-4
        assert 0 < int(moved.sum()) < 8
    for bad in (dict(cells=3, uncentred=1, hand_dropout=1.5), dict(cells=3, uncentred=0, hand_dropout=0.3)):
        with pytest.raises(ValueError, match="hand_dropout"):
            ModelConfig(**base, **bad)


def test_a_duration_model_tells_apart_clips_that_differ_only_in_how_long_they_last(tmp_path) -> None:
    """``duration``: pairs of clips with the same sampled features, one of 50 frames commanded
    ``hold``, one of 20 commanded ``reach``: a model that reads the clips' frame counts learns
    both, one that does not can get at most one of each pair right. Decoding it without the
    counts is a clear error."""
    cmds = ["righthand hold cup", "righthand reach cup"] * 8
    rng = np.random.default_rng(0)
    feats = np.repeat(rng.normal(size=(8, 12, 24)), 2, axis=0).astype(np.float16)  # clips 2k and 2k+1 alike
    data = FeatureSet([f"c{i}" for i in range(16)], cmds, feats, np.ones((16, 12), bool), np.array([50, 20] * 8))
    vocab = Vocabulary.build(cmds)
    exact = {}
    for duration in (False, True):
        cfg = ModelConfig(
            vocab_size=len(vocab), arch="cellattention", feature_dim=24, hidden=32, embed=16, n_frames=12, max_words=6,
            cells=3, proj=6, duration=duration,
        )  # fmt: skip
        model, _, _ = fit(cfg, vocab, data, data, lr=3e-3, batch_size=8, max_epochs=30, patience=30, progress=False)
        exact[duration] = evaluate_loss_and_exact(model, vocab, data)[1]
    assert exact[True] == 1.0 and exact[False] <= 0.5
    f, m = torch.from_numpy(feats[:2]).float(), torch.ones(2, 12, dtype=torch.bool)
    with pytest.raises(ValueError, match="frame count"):
        greedy_decode(model, f, m)
    with pytest.raises(ValueError, match="lengths"):
        greedy_decode(model, f, m, lengths=torch.tensor([0, 5]))


def test_the_translator_gives_a_duration_model_each_clips_frame_count(tmp_path) -> None:
    """All of a clip's frames' features (the node's stream), its sampled frames' features with
    ``length``, and its raw frames give the same command and confidence; another length changes
    what the model reads; a length shorter than the frames given is refused."""
    tr = Translator.create_untrained(tmp_path / "d", arch="cellattention", extractor="efficientnet-lite0-grid3",
                                     hidden=32, duration=True)  # fmt: skip
    rng = np.random.default_rng(5)
    frames = rng.integers(0, 255, (45, 48, 64, 3), dtype=np.uint8)
    every = tr.extract(frames)
    picked = np.round(np.linspace(0, 44, 30)).astype(int)
    whole = tr.translate_features(every)
    assert tr.translate_features(every[picked], length=45) == whole
    assert tr.translate_frames(frames) == whole
    assert tr.translate_features(every[picked]).confidence != whole.confidence  # read as a 30-frame clip
    with pytest.raises(ValueError, match="length 20"):
        tr.translate_features(every, length=20)


def test_a_duration_model_reads_a_clip_recorded_at_another_rate_at_its_corpus_rate(tmp_path) -> None:
    """A 90-frame clip recorded at 30 fps is read as the 45 frames it would have at the corpus's
    15 fps; without the rate it is read as 90; a model whose config records no rate keeps counts."""
    tr = Translator.create_untrained(tmp_path / "d", arch="cellattention", extractor="efficientnet-lite0-grid3",
                                     hidden=32, duration=True, fps=15)  # fmt: skip
    assert tr.fps == 15.0 and Translator.load(tmp_path / "d").fps == 15.0
    assert [tr.duration_frames(90, 30.0), tr.duration_frames(90, None), tr.duration_frames(1, 60.0)] == [45, 90, 1]
    assert tr.duration_frames(44, 7.5) == 88
    for bad in (0.0, -15.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="fps"):
            tr.duration_frames(30, bad)
    rng = np.random.default_rng(6)
    sampled = tr.extract(rng.integers(0, 255, (30, 48, 64, 3), dtype=np.uint8))
    at_15 = tr.translate_features(sampled, length=45)
    assert tr.translate_features(sampled, length=90, fps=30.0) == at_15
    assert tr.translate_features(sampled, length=45, fps=15.0) == at_15
    assert tr.translate_features(sampled, length=90).confidence != at_15.confidence
    frames = rng.integers(0, 255, (40, 48, 64, 3), dtype=np.uint8)
    assert tr.translate_frames(frames, fps=15.0) == tr.translate_frames(frames)
    assert tr.translate_frames(frames, fps=30.0) == tr.translate_features(tr.clip_features(frames), length=40, fps=30.0)
    unknown = Translator.create_untrained(tmp_path / "u", hidden=32, duration=True)
    assert unknown.fps is None and unknown.duration_frames(90, 30.0) == 90


@pytest.mark.parametrize("arch", ["attention", "cellattention"])
def test_cell_projection_model_saves_loads_and_checks_its_extractor(tmp_path, arch: str) -> None:
    """A grid-feature model with the shared per-cell projection: save/load gives identical
    outputs, and a folder whose extractor gives other widths is refused."""
    torch.manual_seed(3)
    cfg = ModelConfig(
        vocab_size=len(VOCAB), arch=arch, feature_dim=9 * FEATURE_DIM, hidden=16, embed=8, cells=9, proj=4
    )
    model = Captioner(cfg).eval()
    assert model.cell_proj.weight.shape == (4, FEATURE_DIM) and model.encoder.input_size == 36
    data = synthetic_set(3, n_frames=30, dim=9 * FEATURE_DIM)
    f, m = torch.from_numpy(data.features).float(), torch.from_numpy(data.masks)
    save_model(tmp_path / "m", model, VOCAB, "efficientnet-lite0-grid3", dtype=torch.float32)
    loaded, _, _ = load_captioner(tmp_path / "m")
    with torch.inference_mode():
        assert torch.equal(greedy_decode(model, f, m)[0], greedy_decode(loaded, f, m)[0])
    with pytest.raises(ValueError, match="gives 1280-d features"):
        save_model(tmp_path / "bad", model, VOCAB, "efficientnet-lite0")
    with pytest.raises(ValueError, match="cells"):
        ModelConfig(vocab_size=len(VOCAB), feature_dim=100, cells=9)


def test_cell_attention_ranges_over_frames_times_cells_and_skips_padding() -> None:
    """``cellattention``'s memory has one slot per (frame, cell), masked on padded frames: noise on
    the padded frames changes nothing; on one cell of a real frame, its slot changes first."""
    torch.manual_seed(4)
    cfg = ModelConfig(vocab_size=len(VOCAB), arch="cellattention", feature_dim=24, hidden=16, embed=8, n_frames=12,
                      cells=3, proj=5)  # fmt: skip
    model = Captioner(cfg).eval()
    data = synthetic_set(6, seed=9)
    f, m = torch.from_numpy(data.features).float(), torch.from_numpy(data.masks)
    assert (~m).any()
    x, _ = encode_targets(VOCAB, data.commands[:6], max_words=10)
    with torch.inference_mode():
        memory = model.encode(f, m)
        assert memory["enc"].shape == (6, 12 * 3, 16) and memory["keys"].shape == (6, 12 * 3, 16)
        assert torch.equal(memory["mask"], m.repeat_interleave(3, dim=1))
        noisy = f + 3.0 * torch.randn_like(f) * (~m)[..., None]
        assert torch.equal(model(noisy, m, x), model(f, m, x))
        # without the mask the padded slots would take part: they differ from the real ones
        assert not torch.allclose(model.encode(noisy, m)["enc"][~memory["mask"]], memory["enc"][~memory["mask"]])
        # channel-major features: channel c of cell k is column c * cells + k; change cell 1 of frame 4
        bumped = f.clone()
        bumped[:, 4, 1::3] += 1.0
        slots = model.encode(bumped, m)["enc"].view(6, 12, 3, 16)
        before = memory["enc"].view(6, 12, 3, 16)
        assert torch.equal(slots[:, :4], before[:, :4])  # the encoder is causal
        # frame 4's encoder state moved every slot of frame 4 alike; only cell 1's own term moved too
        assert torch.allclose(slots[:, 4, 2] - slots[:, 4, 0], before[:, 4, 2] - before[:, 4, 0], atol=1e-6)
        assert not torch.allclose(slots[:, 4, 1] - slots[:, 4, 0], before[:, 4, 1] - before[:, 4, 0], atol=1e-3)
        assert not torch.equal(model(bumped, m, x), model(f, m, x))


def test_an_ensemble_of_one_decodes_as_its_member_and_of_several_as_their_mean(tmp_path) -> None:
    """An ensemble step's log-probabilities are the mean of its members'; one member decodes
    exactly as it does alone, and greedy equals beam width 1 for an ensemble too."""
    from v2c_translator.models import Ensemble

    data = synthetic_set(5, seed=2)
    f, m = torch.from_numpy(data.features).float(), torch.from_numpy(data.masks)
    a, b = small_model("attention", "gru", seed=1), small_model("paper", "lstm", seed=2)
    with torch.inference_mode():
        tok_a, lp_a = greedy_decode(a, f, m)
        tok_1, lp_1 = greedy_decode(Ensemble([a]), f, m)
        assert torch.equal(tok_a, tok_1) and torch.allclose(lp_a, lp_1, atol=1e-5)
        both = Ensemble([a, b])
        memory = both.encode(f, m)
        state = both.init_state(memory)
        assert len(state) == 3  # the GRU's one state tensor, the LSTM's two
        prev = torch.full((5,), 1, dtype=torch.long)
        out, _ = both.step(memory, state, prev, 0)
        la, _ = a.step(a.encode(f, m), a.init_state(a.encode(f, m)), prev, 0)
        lb, _ = b.step(b.encode(f, m), b.init_state(b.encode(f, m)), prev, 0)
        assert torch.allclose(out, (la.log_softmax(-1) + lb.log_softmax(-1)) / 2, atol=1e-6)
        tokens, _ = greedy_decode(both, f, m)
        for i in range(5):
            seq, _ = beam_decode(both, f[i : i + 1], m[i : i + 1], 1)
            assert seq == [t for t in tokens[i].tolist() if t != 0]
    with pytest.raises(ValueError, match="must share"):
        Ensemble([a, small_model(dim=12)])


def test_an_ensemble_folder_saves_loads_and_refuses_members_that_disagree(tmp_path) -> None:
    """``save_ensemble`` joins model folders: the loaded ensemble decodes as the in-memory one;
    members with another vocabulary or extractor, a missing member file, are refused clearly;
    ``v2c-train --config`` of an ensemble needs ``--member``."""
    from v2c_translator.inference import save_ensemble
    from v2c_translator.models import Ensemble
    from v2c_translator.train import main as train_main

    data = synthetic_set(4, n_frames=30, dim=FEATURE_DIM)
    f, m = torch.from_numpy(data.features).float(), torch.from_numpy(data.masks)
    members = [small_model("attention", "lstm", seed=s, dim=FEATURE_DIM, n_frames=30) for s in (3, 4)]
    for i, member in enumerate(members):
        save_model(tmp_path / f"r{i}", member, VOCAB, "efficientnet-lite0", dtype=torch.float32, extra={"seed": i})
    save_ensemble(tmp_path / "ens", [tmp_path / "r0", tmp_path / "r1"], metrics={"x": 1})
    loaded, vocab, config = load_captioner(tmp_path / "ens")
    assert isinstance(loaded, Ensemble) and vocab == VOCAB and [e["seed"] for e in config["members"]] == [0, 1]
    with torch.inference_mode():
        assert torch.equal(greedy_decode(loaded, f, m)[0], greedy_decode(Ensemble(members), f, m)[0])
    tr = Translator.load(tmp_path / "ens")
    assert (
        tr.translate_features(data.features[0]).text
        == Translator(Ensemble(members), VOCAB, config).translate_features(data.features[0]).text
    )
    save_model(
        tmp_path / "other", members[0], Vocabulary.build([*COMMANDS[:-1], "righthand wash plate"]), "efficientnet-lite0"
    )
    with pytest.raises(ModelLoadError, match="another extractor or vocabulary"):
        save_ensemble(tmp_path / "bad", [tmp_path / "r0", tmp_path / "other"])
    with pytest.raises(ModelLoadError, match="already an ensemble"):
        save_ensemble(tmp_path / "bad", [tmp_path / "ens"])
    (tmp_path / "ens" / "model-1.pt").unlink()
    with pytest.raises(ModelLoadError, match=r"missing model-1\.pt"):
        Translator.load(tmp_path / "ens")
    assert train_main(["--config", str(tmp_path / "ens" / "config.json")]) == 1


def test_every_member_of_the_committed_model_can_be_retrained_from_its_config() -> None:
    """``v2c-train --config models/translator/config.json --member K`` reads member K's training
    entry as a TrainConfig: every entry must be one (a run trained with options since removed
    would fail there)."""
    import json
    from pathlib import Path

    from v2c_translator.train import TrainConfig

    config = json.loads((Path(__file__).resolve().parents[1] / "models" / "translator" / "config.json").read_text())
    for entry in config.get("members", [config]):
        cfg = TrainConfig(**(entry["train"] | {"test_splits": tuple(entry["train"]["test_splits"])}))
        assert cfg.extractor == config["extractor"] and cfg.seed == entry["seed"]
