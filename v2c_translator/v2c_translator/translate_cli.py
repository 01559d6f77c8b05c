"""``v2c-translate``: print the command of each video file, frames folder or IIT-V2C clip list.

Each argument is one of

- a video file (``.avi``, ``.mp4``, ...): the whole video is one clip, named by its file stem;
- a folder of frame images (``.jpg``/``.png``, taken in name order): one clip, named by the folder;
- an IIT-V2C-format annotation file (``<root>/<split>.txt`` with videos under ``<root>/videos``):
  every clip in it; the ground truth is printed beside each prediction, and the exact match at the end.

Only the ``n`` (30) uniformly sampled frames of a clip go through the CNN. Of a whole video or frames
folder only those are decoded into images (the hand window of a ``-hand`` model is tracked over them
alone); a clip of a clip list is read whole, so its hand window is tracked over every frame, as
``v2c-features`` and the translator node track it.
``--objects`` grounds the commands in the objects a robot would see (:mod:`v2c_translator.grounding`):
a command naming none of them is re-decoded among them; the decoder's own command is then printed
after the line (and written as ``ungrounded`` to ``--json``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path

import cv2
import numpy as np
import torch

from robot_description.catalog import OBJECTS_BY_COMMAND_NAME
from v2c_translator.dataset.loader import FRAME_SUFFIXES, VIDEO_SUFFIXES, ClipError, IITV2CDataset, sample_uniform
from v2c_translator.features import default_threads
from v2c_translator.grounding import DEFAULT_GROUNDING, GroundingConfig
from v2c_translator.inference import ModelLoadError, Translator

KNOWN_OBJECTS = frozenset(n for names in OBJECTS_BY_COMMAND_NAME.values() for n in names)
"""The catalog names ``--objects`` takes (the robot world's objects and the table)."""
REPO_MODELS = Path(__file__).resolve().parents[2] / "models"
DEFAULT_MODEL = "translator"
"""The committed model's folder name under the repository's ``models/``."""


def default_model_dir() -> Path:
    """``$V2C_MODEL`` if set; else ``<repo>/models/translator`` (the committed best model) in a source
    checkout or editable install; else the copy an installed package carries in
    ``share/v2c_translator/models/translator`` (colcon or pip install, found through the ament index)."""
    if "V2C_MODEL" in os.environ:
        return Path(os.environ["V2C_MODEL"])
    repo = REPO_MODELS / DEFAULT_MODEL
    if repo.is_dir():
        return repo
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        return Path(get_package_share_directory("v2c_translator")) / "models" / DEFAULT_MODEL
    except PackageNotFoundError:
        return repo


def read_sampled_frames(path: Path, n: int) -> tuple[np.ndarray, int]:
    """The ``n`` uniformly sampled frames of a whole video file or frames folder, ``(<=n, H, W, 3)``
    uint8 RGB, and how many frames it has.

    Raises:
        ClipError: unreadable video or image, or no frames.
    """
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() in FRAME_SUFFIXES)
        if not files:
            raise ClipError(f"{path}: no frame images ({', '.join(sorted(FRAME_SUFFIXES))})")
        frames = []
        for f in (files[i] for i in sample_uniform(len(files), n)):
            bgr = cv2.imread(str(f), cv2.IMREAD_COLOR)
            if bgr is None:
                raise ClipError(f"{f}: cannot read frame image")
            frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
        if len({f.shape for f in frames}) != 1:
            raise ClipError(f"{path}: frames differ in size")
        return np.stack(frames), len(files)
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise ClipError(f"{path}: cannot open video")
        count = 0
        while cap.grab():
            count += 1
    finally:
        cap.release()
    if count == 0:
        raise ClipError(f"{path}: video has no frames")
    wanted = set(sample_uniform(count, n).tolist())
    cap = cv2.VideoCapture(str(path))
    frames = []
    try:
        for i in range(count):
            if not cap.grab():
                break
            if i in wanted:
                ok, bgr = cap.retrieve()
                if not ok:
                    raise ClipError(f"{path}: cannot decode frame {i}")
                frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    finally:
        cap.release()
    return np.stack(frames), count


def iter_clips(arg: Path, n: int) -> Iterator[tuple[str, np.ndarray, int, str | None]]:
    """``(clip id, frames, the clip's frame count, ground truth or None)`` for one command-line
    argument: a clip list's clips with all their frames, a video's or folder's ``n`` sampled frames."""
    if not arg.exists():
        raise FileNotFoundError(f"{arg}: no such video, frames folder or clip list")
    if arg.is_file() and arg.suffix == ".txt":
        ds = IITV2CDataset(arg.parent, arg.stem, n_frames=n)
        for i, a in enumerate(ds.annotations):
            frames = ds.clip_frames(i)
            yield a.clip_id, frames, len(frames), a.command
    elif arg.is_dir() or arg.suffix.lower() in VIDEO_SUFFIXES:
        frames, count = read_sampled_frames(arg, n)
        yield (arg.name if arg.is_dir() else arg.stem), frames, count, None
    else:
        raise ValueError(f"{arg}: not a video ({', '.join(VIDEO_SUFFIXES)}), frames folder or .txt clip list")


def main(argv: Sequence[str] | None = None) -> int:
    """Translate every input; one line per clip: ``clip<TAB>command<TAB>confidence[<TAB>truth]``."""
    p = argparse.ArgumentParser(prog="v2c-translate", description=__doc__.splitlines()[0])
    p.add_argument("inputs", nargs="+", type=Path, metavar="VIDEO_OR_FOLDER_OR_CLIPLIST")
    p.add_argument("--model", type=Path, default=None, help="model folder (default $V2C_MODEL or models/translator)")
    p.add_argument("--beam", type=int, default=1, help="beam width (1: greedy)")
    p.add_argument("--json", type=Path, help='write [{"clip": id, "command": text}, ...] here')
    p.add_argument("--threads", type=int, default=default_threads(), help="torch CPU threads")
    p.add_argument(
        "--objects",
        help="comma-separated catalog names of the objects the robot sees (e.g. 'milk box,cup,table'): "
        "ground each command in them, as the translator node does with /v2c/objects",
    )
    p.add_argument("--min-ratio", type=float, default=DEFAULT_GROUNDING.min_ratio, help="grounding's min_ratio")
    args = p.parse_args(argv)
    if args.beam < 1:
        p.error("--beam must be >= 1")
    try:
        grounding = GroundingConfig(min_ratio=args.min_ratio)
    except ValueError as e:
        p.error(str(e))
    seen = None if args.objects is None else frozenset(n.strip() for n in args.objects.split(",") if n.strip())
    unknown = sorted((seen or set()) - KNOWN_OBJECTS)
    if unknown:
        p.error(
            f"--objects: no catalog object is called {', '.join(map(repr, unknown))}; known: {sorted(KNOWN_OBJECTS)}"
        )
    torch.set_num_threads(args.threads)
    records, hits, scored = [], 0, 0
    try:
        tr = Translator.load(args.model or default_model_dir())
        for arg in args.inputs:
            for clip, frames, count, truth in iter_clips(arg, tr.n_frames):
                t = tr.translate_features(tr.clip_features(frames), args.beam, seen, grounding, count)
                line = f"{clip}\t{t.text}\t{t.confidence:.3f}"
                if truth is not None:
                    scored += 1
                    hits += t.text == truth
                    line += f"\t{truth}"
                print(line, flush=True)
                if t.ungrounded:
                    print(f"  grounded in {sorted(seen or ())}: the decoder said '{t.ungrounded}'", flush=True)
                records.append(
                    {"clip": clip, "command": t.text, **({"ungrounded": t.ungrounded} if t.ungrounded else {})}
                )
    except (ModelLoadError, OSError, ValueError) as e:
        print(f"v2c-translate: {e}", file=sys.stderr)
        return 1
    if scored:
        print(f"exact match {hits}/{scored} ({100 * hits / scored:.1f}%)")
    if args.json:
        args.json.write_text(json.dumps(records, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
