"""Translator benchmark: CNN features per second for each extractor in each runtime (ONNX Runtime,
the default, and PyTorch, its peer in the same run), decode latency (greedy, beam 3, greedy with
a grounded re-decode), and one 30-frame clip end to end (features + decode) in each runtime, on the
CPU threads given (default 2).

Usage: ``python bench/bench_translator.py [--threads 2] [--model DIR ...] [--repeats 5] [--models-only]``.
Without ``--model`` the committed model is timed (an untrained paper-sized model when that folder is
missing: decode time depends on the architecture's size and on the sentence length, not on
training, except that an untrained model may run to the 30-word limit, the worst case). Several
``--model`` folders are timed one after the other in the same run, so their figures compare;
``--models-only`` skips the extractor table.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from v2c_translator.features import EXTRACTORS, RUNTIMES, FeatureExtractor, load_backbone
from v2c_translator.hand_tune import write_untuned
from v2c_translator.inference import Translator
from v2c_translator.translate_cli import default_model_dir


def _median_s(fn, repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _time_extractors(clip: np.ndarray, repeats: int) -> None:
    """Print every extractor's frames per second on ``clip`` in each runtime (the runtimes alternate
    per extractor, so both see the same machine noise)."""
    print(
        "\n| extractor | input px | onnxruntime frames/s | torch frames/s | onnxruntime / torch |\n|---|---|---|---|---|"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for name, spec in EXTRACTORS.items():
            net = load_backbone(name)
            # a -handtuned extractor runs a second network on the hand window; an untuned one costs the same
            hand_net = write_untuned(Path(tmp) / f"{spec.backbone}.pt", spec.backbone) if spec.tuned else None
            rate = {}
            for runtime in RUNTIMES:
                ext = FeatureExtractor(name, batch_size=len(clip), net=net, runtime=runtime, hand_net=hand_net)
                rate[runtime] = len(clip) / _median_s(lambda e=ext: e(clip), repeats)
            size = f"{spec.image_size}" + (f" + {spec.hand} (hand)" if spec.hand else "")
            ort, pt = rate["onnxruntime"], rate["torch"]
            print(f"| {name} | {size} | {ort:.1f} | {pt:.1f} | {ort / pt:.2f} |")


GROUND_SCENE = frozenset({"milk box", "cup", "bowl", "pan", "orange", "table"})
"""The objects the grounded-decode row's robot sees, less the one its greedy command names."""


def _time_grounding(tr: Translator, feats: np.ndarray, repeats: int) -> None:
    """Print the median of a greedy decode whose command names an object the robot does not see,
    re-decoded among those it sees (:mod:`v2c_translator.grounding`; the node's worst case)."""
    from robot_description.catalog import objects_named
    from v2c_translator.grounding import GroundingConfig, unseen

    plain = tr.translate_features(feats)
    where = unseen(plain.text, ())
    if where is None:
        print(f"| decode, greedy + grounded | - | its command {plain.text!r} names no object |")
        return
    seen = GROUND_SCENE - set(objects_named(tuple(where[1].split())))
    cfg = GroundingConfig(min_ratio=1e-9)
    s = _median_s(lambda: tr.translate_features(feats, seen=seen, grounding=cfg), repeats)
    t = tr.translate_features(feats, seen=seen, grounding=cfg)
    print(f"| decode, greedy + grounded (beam {cfg.beam}; {where[1]!r} not seen) | {1000 * s:.1f} | {t.text!r} |")


def _time_model(model_dir: Path, clip: np.ndarray, repeats: int) -> None:
    """Print the decode (greedy, beam 3) and end-to-end (each runtime) medians of one model folder on ``clip``."""
    from v2c_translator.evaluation import model_label

    with tempfile.TemporaryDirectory() as tmp:
        untrained = not (model_dir / "config.json").is_file()
        if untrained:
            model_dir = Path(tmp) / "untrained"
            Translator.create_untrained(model_dir)
        what = "untrained paper LSTM-512 (no model folder)" if untrained else str(model_dir)
        tr = Translator.load(model_dir)
        feats = tr.extract(clip)
        print(f"\nmodel: {what} ({model_label(tr.config)}, {tr.extractor_name})")
        print("\n| step | median ms | output |\n|---|---|---|")
        for beam in (1, 3):
            s = _median_s(lambda b=beam: tr.translate_features(feats, beam=b), repeats)
            t = tr.translate_features(feats, beam=beam)
            print(f"| decode, {'greedy' if beam == 1 else f'beam {beam}'} | {1000 * s:.1f} | {len(t.tokens)} words |")
        _time_grounding(tr, feats, repeats)
        for runtime in RUNTIMES:
            rt = Translator.load(model_dir, runtime=runtime)
            s = _median_s(lambda t=rt: t.translate_frames(clip), repeats)
            verdict = "meets" if s <= 1.0 else "misses"
            print(
                f"| end to end ({runtime}): 30 frames -> features -> greedy command | {1000 * s:.0f} | {verdict} the 1 s target |"
            )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--threads", type=int, default=2, help="torch CPU threads (try 1 on a busy machine)")
    p.add_argument(
        "--model", type=Path, action="append", help="model folder, repeatable (default: the committed model if present)"
    )
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--models-only", action="store_true", help="time the models only, not every extractor")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(0)
    clip = rng.integers(0, 256, (30, 240, 320, 3), dtype=np.uint8)  # SIM-V2C frame size
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads; clip of 30 frames 320x240 RGB")

    if not args.models_only:
        _time_extractors(clip, args.repeats)
    for model_dir in args.model or [default_model_dir()]:
        _time_model(model_dir, clip, args.repeats)


if __name__ == "__main__":
    main()
