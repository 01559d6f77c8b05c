"""How often the motion-tracked hand window (``v2c_translator.hand_crop``) holds the commanded hand,
on a SIM-V2C split: each sampled frame of the second half of a clip (where the hand is at the
object) counts a hit when the commanded hand's position, from the clip's JSON
(``hand_trajectories``, projected with its ``camera``), falls inside the window. The other hand of
one-hand clips is the control (the window is 104 px of 240, so it often holds both).

    .venv/bin/python bench/bench_hand_window.py ~/.cache/v2c/sim_v2c_standard_s0 [--split test]
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np
from tqdm import tqdm

from v2c_common.language import parse
from v2c_translator.dataset.loader import IITV2CDataset, sample_uniform
from v2c_translator.hand_crop import hand_boxes


def project(camera: dict, point: list[float]) -> tuple[float, float]:
    """World point (m) → pixel (u right, v down) of the clip's pinhole camera (z up, as PyBullet's
    ``computeViewMatrix(eye, target, (0, 0, 1))`` with a vertical field of view)."""
    eye = np.asarray(camera["eye"], float)
    forward = np.asarray(camera["target"], float) - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    d = np.asarray(point, float) - eye
    depth, half = d @ forward, np.tan(np.radians(camera["fov_deg"]) / 2)
    w, h = camera["width"], camera["height"]
    return (0.5 + (d @ right) / (depth * half * w / h) / 2) * w, (0.5 - (d @ up) / (depth * half) / 2) * h


def in_window(meta: dict, side: str, frame: int, box: np.ndarray) -> bool:
    """Whether hand ``side`` (``left``/``right``) at rendered ``frame`` projects inside ``box`` (x0, y0, side; px)."""
    track = meta["hand_trajectories"][side]
    u, v = project(meta["camera"], track[min(frame, len(track) - 1)])
    x0, y0, s = box
    return bool(x0 <= u < x0 + s and y0 <= v < y0 + s)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("root", type=Path, help="a SIM-V2C corpus (with meta/<clip>.json)")
    p.add_argument("--split", default="test")
    p.add_argument("--n-frames", type=int, default=30)
    args = p.parse_args()
    ds = IITV2CDataset(args.root, args.split)
    hits: dict[str, list[bool]] = defaultdict(list)
    for i, a in enumerate(tqdm(ds.annotations, desc=f"hand windows {args.split}", unit="clip")):
        meta = json.loads((args.root / "meta" / f"{a.clip_id}.json").read_text())
        command = parse(a.command)
        frames = ds.clip_frames(i)
        boxes = hand_boxes(frames)
        offset = meta["start"] - meta["video_offset"]  # clip frame 0 is this rendered frame
        sides = ["left", "right"] if command.hand == "bothhand" else [command.hand.removesuffix("hand")]
        others = [] if command.hand == "bothhand" else [{"left": "right", "right": "left"}[sides[0]]]
        picked = sample_uniform(len(frames), args.n_frames)
        for j in picked[len(picked) // 2 :]:
            hit = any(in_window(meta, side, offset + j, boxes[j]) for side in sides)
            hits[command.verb].append(hit)
            hits["all"].append(hit)
            for side in others:
                hits["control: the other hand"].append(in_window(meta, side, offset + j, boxes[j]))
    print(f"\n| {args.split} frames | hand in the window | frames |\n|---|---|---|")
    for key, values in sorted(hits.items(), key=lambda kv: (kv[0] != "all", kv[0].startswith("control"), -len(kv[1]))):
        print(f"| {key} | {100 * np.mean(values):.1f} % | {len(values)} |")


if __name__ == "__main__":
    main()
