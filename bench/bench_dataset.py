"""SIM-V2C generation throughput: rendered frames per second with 2 worker processes (target >= 40
on 2 cores), and the projected time of the default 5,400-clip corpus.

    .venv/bin/python bench/bench_dataset.py [--clips 24] [--workers 2] [--preset standard]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from v2c_translator.dataset.generate import PRESETS, generate_corpus


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--clips", type=int, default=24)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--preset", default="standard", choices=sorted(PRESETS))
    p.add_argument("--seed", type=int, default=2024)
    args = p.parse_args()
    config = replace(PRESETS[args.preset], clips=args.clips)
    with tempfile.TemporaryDirectory(prefix="v2c-bench-") as tmp:
        t0 = time.perf_counter()
        summary = generate_corpus(config, args.seed, Path(tmp), workers=args.workers)
        wall = time.perf_counter() - t0
    clips = sum(summary["clips"].values())
    rendered = summary["rendered_frames"]
    fps = rendered / wall
    per_clip = wall / max(1, clips)
    full = PRESETS["standard"].clips
    print(
        f"SIM-V2C generation, preset {args.preset}, {config.width}x{config.height}, {args.workers} workers, {os.cpu_count()} CPUs"
    )
    print(
        f"  clips kept {clips}, failed attempts {summary['failed_attempts_total']} {summary['failed_attempts']}, given up {summary['given_up_commands']}"
    )
    print(
        f"  rendered frames {rendered} (kept {summary['frames']}) in {wall:.1f} s: {fps:.1f} rendered frames/s (target >= 40)"
    )
    print(f"  {per_clip:.2f} s per clip -> projected {full} clips: {full * per_clip / 60:.0f} min")


if __name__ == "__main__":
    main()
