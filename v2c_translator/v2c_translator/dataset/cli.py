"""``v2c-dataset``: generate SIM-V2C, print statistics of an IIT-V2C-format dataset, draw contact sheets.

    v2c-dataset generate --clips 5400 --seed 0 --workers 2 --preset standard [--out DIR]
        [--val-fraction F] [--test-fraction F]
    v2c-dataset stats DIR [--json PATH]
    v2c-dataset sheet DIR [--out-dir DIR] [--clips 24] [--hands]

``generate`` resumes an interrupted run in the same ``--out`` (finished videos are kept).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

import cv2
import numpy as np

from v2c_common.annotations import AnnotationError, read_annotations
from v2c_common.language import CommandParseError, parse
from v2c_translator.dataset.generate import (
    DEFAULT_ANNOTATIONS,
    PRESETS,
    SPLITS,
    GeneratorConfig,
    data_root,
    generate_corpus,
)
from v2c_translator.dataset.loader import ClipError, IITV2CDataset, sample_uniform
from v2c_translator.hand_crop import crop, hand_boxes


def dataset_stats(root: Path) -> dict:
    """Statistics of the IIT-V2C-format dataset at ``root``: clips per split, distinct commands,
    vocabulary size, frames per clip, verbs and hands; plus SIM-V2C's generation summary if any.

    Raises:
        FileNotFoundError: no split file in ``root``.
    """
    splits = {s: read_annotations(root / f"{s}.txt") for s in SPLITS if (root / f"{s}.txt").is_file()}
    if not splits:
        raise FileNotFoundError(f"{root}: no train.txt, val.txt or test.txt")
    records = [a for recs in splits.values() for a in recs]
    commands = Counter(a.command for a in records)
    verbs: Counter[str] = Counter()
    hands: Counter[str] = Counter()
    for text, n in commands.items():
        c = parse(text)
        verbs[c.verb or "-"] += n
        hands[c.hand or "-"] += n
    frames = np.array([a.num_frames for a in records]) if records else np.zeros(1)
    stats = {
        "root": str(root),
        "clips": {s: len(r) for s, r in splits.items()},
        "clips_total": len(records),
        "videos": len({a.video_id for a in records}),
        "distinct_commands": len(commands),
        "vocabulary_size": len({w for t in commands for w in t.split()}),
        "frames_per_clip": {
            "mean": round(float(frames.mean()), 2),
            "min": int(frames.min()),
            "median": float(np.median(frames)),
            "max": int(frames.max()),
        },
        "verbs": dict(verbs.most_common()),
        "hands": dict(hands.most_common()),
        "top_commands": dict(commands.most_common(15)),
    }
    gen = root / "generation.json"
    if gen.is_file():
        g = json.loads(gen.read_text())
        stats["generation"] = {
            k: g[k]
            for k in ("seed", "failed_attempts", "failed_attempts_total", "given_up_commands", "rendered_frames")
            if k in g
        }
    return stats


def _print_stats(stats: dict) -> None:
    print(f"dataset {stats['root']}: {stats['clips_total']} clips in {stats['videos']} videos")
    print("  clips per split: " + ", ".join(f"{s} {n}" for s, n in stats["clips"].items()))
    print(f"  distinct commands: {stats['distinct_commands']}   vocabulary: {stats['vocabulary_size']} words")
    f = stats["frames_per_clip"]
    print(f"  frames per clip: mean {f['mean']}, min {f['min']}, median {f['median']}, max {f['max']}")
    print("  verbs: " + ", ".join(f"{v} {n}" for v, n in stats["verbs"].items()))
    print("  hands: " + ", ".join(f"{h} {n}" for h, n in stats["hands"].items()))
    if "generation" in stats:
        g = stats["generation"]
        print(
            f"  failed attempts (clips dropped and performed again): {g.get('failed_attempts_total', 0)} {g.get('failed_attempts', {})}; commands given up (replaced by others): {g.get('given_up_commands', 0)}"
        )


def _sheet(
    root: Path, split: str, clips: int, columns: int, cell: tuple[int, int]
) -> tuple[IITV2CDataset, np.ndarray, np.ndarray]:
    """The split, the indices of ``clips`` clips spread over it, and a blank sheet of ``columns``
    cells of ``cell`` (w, h) px per row for them.

    Raises:
        ClipError: the split has no clips.
    """
    ds = IITV2CDataset(root, split)
    if not len(ds):
        raise ClipError(f"{root}/{split}.txt has no clips")
    picks = np.unique(np.linspace(0, len(ds) - 1, min(clips, len(ds))).round().astype(int))
    rows = (len(picks) + columns - 1) // columns
    return ds, picks, np.full((rows * cell[1] + 4, columns * cell[0] + 4, 3), 245, np.uint8)


def contact_sheet(
    root: Path, split: str, clips: int = 24, columns: int = 3, thumb: tuple[int, int] = (160, 120)
) -> np.ndarray:
    """A grid of ``clips`` clips of ``split`` spread over the split (RGB uint8): per clip its first,
    middle and last frame side by side, the clip id and command below.

    Raises:
        ClipError: a clip's video is missing or too short (naming the clip).
    """
    tw, th = thumb
    cell_w, cell_h = 3 * tw + 8, th + 34
    ds, picks, sheet = _sheet(root, split, clips, columns, (cell_w, cell_h))
    for n, i in enumerate(picks):
        a = ds.annotations[int(i)]
        frames = ds.clip_frames(int(i))
        r, c = divmod(n, columns)
        x0, y0 = 4 + c * cell_w, 4 + r * cell_h
        for k, j in enumerate((0, len(frames) // 2, len(frames) - 1)):
            sheet[y0 : y0 + th, x0 + k * (tw + 2) : x0 + k * (tw + 2) + tw] = cv2.resize(
                frames[j], (tw, th), interpolation=cv2.INTER_AREA
            )
        cv2.putText(sheet, a.command, (x0, y0 + th + 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (10, 10, 10), 1, cv2.LINE_AA)
        cv2.putText(
            sheet,
            f"{a.clip_id} [{a.start}-{a.end}]",
            (x0, y0 + th + 28),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.33,
            (90, 90, 90),
            1,
            cv2.LINE_AA,
        )
    return sheet


def hand_sheet(
    root: Path, split: str, clips: int = 12, columns: int = 2, thumb: tuple[int, int] = (160, 120)
) -> np.ndarray:
    """What the ``-hand`` feature extractors see (RGB uint8): per clip its last frame with the hand
    windows of four frames spread over the clip drawn on it (blue to red in time), then those four
    windows as the CNN gets them, the command below.

    Raises:
        ClipError: a clip's video is missing or too short (naming the clip).
    """
    tw, th = thumb
    cell_w, cell_h = tw + 4 * (th + 2) + 10, th + 22
    ds, picks, sheet = _sheet(root, split, clips, columns, (cell_w, cell_h))
    colours = [(40, 80, 255), (40, 200, 255), (255, 200, 40), (255, 40, 40)]
    for n, i in enumerate(picks):
        frames = ds.clip_frames(int(i))
        boxes = hand_boxes(frames)
        when = sample_uniform(len(frames), 4)
        last = frames[-1].copy()
        for (x0, y0, side), colour in zip(boxes[when], colours, strict=False):
            cv2.rectangle(last, (int(x0), int(y0)), (int(x0 + side - 1), int(y0 + side - 1)), colour, 2)
        r, c = divmod(n, columns)
        x, y = 4 + c * cell_w, 4 + r * cell_h
        sheet[y : y + th, x : x + tw] = cv2.resize(last, (tw, th), interpolation=cv2.INTER_AREA)
        for k, window in enumerate(crop(frames[when], boxes[when], th)):
            x1 = x + tw + 4 + k * (th + 2)
            sheet[y : y + th, x1 : x1 + th] = window
        cv2.putText(
            sheet, ds.annotations[int(i)].command, (x, y + th + 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (10, 10, 10), 1,
            cv2.LINE_AA,
        )  # fmt: skip
    return sheet


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="v2c-dataset", description="SIM-V2C generation, statistics and contact sheets")
    sub = p.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser("generate", help="generate (or resume) a SIM-V2C corpus in IIT-V2C layout")
    g.add_argument(
        "--clips",
        type=int,
        default=GeneratorConfig.clips,
        help=f"clips in the corpus (default {GeneratorConfig.clips}); more than a corpus in --out holds grows it",
    )
    g.add_argument("--seed", type=int, default=0, help="corpus seed (same seed, same files)")
    g.add_argument("--workers", type=int, default=2, help="rendering processes (default 2)")
    g.add_argument("--out", type=Path, default=None, help="output folder (default $V2C_DATA/sim_v2c_<preset>_s<seed>)")
    g.add_argument("--preset", choices=sorted(PRESETS), default="standard", help="difficulty preset")
    g.add_argument("--clips-per-video", type=int, default=None, help="clips per source video (default: the preset's)")
    g.add_argument("--val-fraction", type=float, default=None, help="share of scenes in val (default: the preset's)")
    g.add_argument(
        "--test-fraction",
        type=float,
        default=None,
        help="share of scenes in test (default: the preset's); --val-fraction 0 --test-fraction 1 makes a test-only corpus",
    )
    g.add_argument(
        "--annotations", type=Path, default=DEFAULT_ANNOTATIONS, help="real IIT-V2C annotations for command frequencies"
    )
    g.add_argument("--json", type=Path, default=None, help="also write the statistics to this JSON file")
    s = sub.add_parser("stats", help="statistics of an IIT-V2C-format dataset")
    s.add_argument("root", type=Path)
    s.add_argument("--json", type=Path, default=None, help="write the statistics to this JSON file")
    c = sub.add_parser("sheet", help="contact sheet PNG per split (first/middle/last frame and command per clip)")
    c.add_argument("root", type=Path)
    c.add_argument(
        "--out-dir", type=Path, default=None, help="where to write sheet_<split>.png (default: the dataset folder)"
    )
    c.add_argument("--clips", type=int, default=24, help="clips per sheet (default 24)")
    c.add_argument(
        "--hands", action="store_true", help="also hands_<split>.png: the hand windows the -hand extractors crop"
    )
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``v2c-dataset``; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        if args.cmd == "generate":
            from dataclasses import replace

            from tqdm import tqdm

            config = replace(PRESETS[args.preset], clips=args.clips)
            if args.clips_per_video:
                config = replace(config, clips_per_video=args.clips_per_video)
            for knob in ("val_fraction", "test_fraction"):
                if getattr(args, knob) is not None:
                    config = replace(config, **{knob: getattr(args, knob)})
            out = args.out or data_root() / f"sim_v2c_{args.preset}_s{args.seed}"
            if not args.annotations.is_file():
                raise FileNotFoundError(f"{args.annotations}: IIT-V2C annotations (command frequencies) not found")
            with tqdm(total=config.clips, unit="clip", desc=f"SIM-V2C -> {out}") as bar:
                generate_corpus(
                    config, args.seed, out, workers=args.workers, annotation_path=args.annotations, progress=bar.update
                )
            root = out
        else:
            root = args.root
        if args.cmd in ("generate", "stats"):
            stats = dataset_stats(root)
            _print_stats(stats)
            if args.json:
                args.json.write_text(json.dumps(stats, indent=1) + "\n")
                print(f"  statistics written to {args.json}")
        else:
            out_dir = args.out_dir or root
            out_dir.mkdir(parents=True, exist_ok=True)
            for split in SPLITS:
                if not (root / f"{split}.txt").is_file() or not read_annotations(root / f"{split}.txt"):
                    continue
                path = out_dir / f"sheet_{split}.png"
                cv2.imwrite(str(path), cv2.cvtColor(contact_sheet(root, split, args.clips), cv2.COLOR_RGB2BGR))
                print(f"{path}")
                if args.hands:
                    path = out_dir / f"hands_{split}.png"
                    cv2.imwrite(str(path), cv2.cvtColor(hand_sheet(root, split, args.clips), cv2.COLOR_RGB2BGR))
                    print(f"{path}")
    except (FileNotFoundError, ValueError, ClipError, AnnotationError, CommandParseError, RuntimeError) as e:
        print(f"v2c-dataset: error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
