"""``v2c-translate``: print the command of each video file, frames folder or IIT-V2C clip list.

Each argument is one of

- a video file (``.avi``, ``.mp4``, ...): the whole video is one clip, named by its file stem;
- a folder of frame images (``.jpg``/``.png``, taken in name order): one clip, named by the folder;
- an IIT-V2C-format annotation file (``<root>/<split>.txt`` with videos under ``<root>/videos``):
  every clip in it; the ground truth is printed beside each prediction, and the exact match at the end.

Only the ``n`` (30) uniformly sampled frames of a clip go through the CNN. The hand window of a
``-hand`` model is tracked over every frame of the clip, as ``v2c-features`` and the translator node
track it: a whole video or frames folder is decoded one frame at a time and only the sampled frames
are kept (without a hand window only those are decoded); a clip of a clip list is read whole.
A model that reads each clip's duration is given it in frames at its corpus's rate: a video file's
clips are converted from the rate the file records, a frames folder's are taken to be at the
corpus's rate unless ``--fps`` says otherwise (``--fps`` overrides both).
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
from v2c_translator.features import EXTRACTORS, default_threads
from v2c_translator.grounding import DEFAULT_GROUNDING, GroundingConfig
from v2c_translator.hand_crop import HandTracker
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


def _frame_files(path: Path) -> list[Path]:
    files = sorted(p for p in path.iterdir() if p.suffix.lower() in FRAME_SUFFIXES)
    if not files:
        raise ClipError(f"{path}: no frame images ({', '.join(sorted(FRAME_SUFFIXES))})")
    return files


def _count_video_frames(path: Path) -> int:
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
    return count


def _decoded(
    path: Path, files: list[Path] | None, count: int, only: frozenset[int] | None
) -> Iterator[tuple[int, np.ndarray]]:
    """``(index, (H, W, 3) uint8 RGB)`` of a video's ``count`` frames or a frames folder's ``files``
    (listed once by the caller; ``None`` for a video) in order, one at a time: every frame, or only
    the indices in ``only``."""
    if files is not None:
        for i, f in enumerate(files):
            if only is None or i in only:
                bgr = cv2.imread(str(f), cv2.IMREAD_COLOR)
                if bgr is None:
                    raise ClipError(f"{f}: cannot read frame image")
                yield i, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        return
    cap = cv2.VideoCapture(str(path))
    try:
        for i in range(count):
            if not cap.grab():
                break
            if only is None or i in only:
                ok, bgr = cap.retrieve()
                if not ok:
                    raise ClipError(f"{path}: cannot decode frame {i}")
                yield i, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    finally:
        cap.release()


def read_sampled_frames(path: Path, n: int, track: bool = False) -> tuple[np.ndarray, int, np.ndarray | None]:
    """The ``n`` uniformly sampled frames of a whole video file or frames folder, ``(<=n, H, W, 3)``
    uint8 RGB, how many frames it has, and with ``track`` the hand windows ``(<=n, 3)`` (x0, y0,
    side; px) of the sampled frames, tracked over every frame as for a clip held whole
    (:func:`~v2c_translator.hand_crop.hand_boxes`), else ``None``.

    Only the sampled frames are kept: tracking decodes every frame, one at a time; without it only
    the sampled ones are decoded.

    Raises:
        ClipError: unreadable video or image, no frames, or frames of different sizes.
    """
    files = _frame_files(path) if path.is_dir() else None
    count = len(files) if files is not None else _count_video_frames(path)
    wanted = frozenset(sample_uniform(count, n).tolist())
    tracker = HandTracker() if track else None
    frames, boxes, shape = [], [], None
    for i, frame in _decoded(path, files, count, None if track else wanted):
        if shape is None:
            shape = frame.shape
        elif frame.shape != shape:
            raise ClipError(f"{path}: frames differ in size (frame {i} is {frame.shape[1]}×{frame.shape[0]})")
        box = tracker.update(frame) if tracker else None
        if i in wanted:
            frames.append(frame)
            boxes.append(box)
    return np.stack(frames), count, np.array(boxes, dtype=np.int64) if tracker else None


def video_fps(path: Path) -> float | None:
    """The frame rate a video file says it was recorded at (frames/s); ``None`` for a frames folder
    or a video that does not say."""
    if path.is_dir():
        return None
    cap = cv2.VideoCapture(str(path))
    try:
        fps = cap.get(cv2.CAP_PROP_FPS) if cap.isOpened() else 0.0
    finally:
        cap.release()
    return float(fps) if fps > 0 and np.isfinite(fps) else None


Clip = tuple[str, np.ndarray, int, float | None, str | None]
"""What :func:`iter_clips` yields for each clip: its id, the features of its sampled frames, its frame
count, the frame rate it was recorded at (frames/s, ``None``: unknown) and its ground truth (or ``None``)."""


def iter_clips(arg: Path, tr: Translator) -> Iterator[Clip]:
    """Each clip (:data:`Clip`) of one command-line argument: every clip of a clip list, or the
    whole video or frames folder. Either way the hand window of a ``-hand`` model is tracked over
    every frame of the clip."""
    if not arg.exists():
        raise FileNotFoundError(f"{arg}: no such video, frames folder or clip list")
    if arg.is_file() and arg.suffix == ".txt":
        ds = IITV2CDataset(arg.parent, arg.stem, n_frames=tr.n_frames)
        rates: dict[Path, float | None] = {}
        for i, a in enumerate(ds.annotations):
            frames = ds.clip_frames(i)
            video = ds.video_path(a)
            if video not in rates:
                rates[video] = video_fps(video)
            yield a.clip_id, tr.clip_features(frames), len(frames), rates[video], a.command
    elif arg.is_dir() or arg.suffix.lower() in VIDEO_SUFFIXES:
        frames, count, boxes = read_sampled_frames(arg, tr.n_frames, track=EXTRACTORS[tr.extractor_name].hand)
        yield (arg.name if arg.is_dir() else arg.stem), tr.extract(frames, boxes), count, video_fps(arg), None
    else:
        raise ValueError(f"{arg}: not a video ({', '.join(VIDEO_SUFFIXES)}), frames folder or .txt clip list")


def main(argv: Sequence[str] | None = None) -> int:
    """Translate every input; one line per clip: ``clip<TAB>command<TAB>confidence[<TAB>truth]``."""
    p = argparse.ArgumentParser(prog="v2c-translate", description=__doc__.splitlines()[0])
    p.add_argument("inputs", nargs="+", type=Path, metavar="VIDEO_OR_FOLDER_OR_CLIPLIST")
    p.add_argument("--model", type=Path, default=None, help="model folder (default $V2C_MODEL or models/translator)")
    p.add_argument("--beam", type=int, default=1, help="beam width (1: greedy)")
    p.add_argument("--json", type=Path, help='write [{"clip": id, "command": text, "confidence": p}, ...] here')
    p.add_argument(
        "--fps",
        type=float,
        help="frames/s the inputs were recorded at (default: a video file's own rate; for frames folders "
        "the rate of the model's corpus): a model that reads durations converts each clip's length to its corpus's rate",
    )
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
    if args.fps is not None and not (np.isfinite(args.fps) and args.fps > 0):
        p.error("--fps must be a positive frame rate (frames/s)")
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
            for clip, feats, count, fps, truth in iter_clips(arg, tr):
                t = tr.translate_features(feats, args.beam, seen, grounding, count, args.fps or fps)
                line = f"{clip}\t{t.text}\t{t.confidence:.3f}"
                if truth is not None:
                    scored += 1
                    hits += t.text == truth
                    line += f"\t{truth}"
                print(line, flush=True)
                if t.ungrounded:
                    print(f"  grounded in {sorted(seen or ())}: the decoder said '{t.ungrounded}'", flush=True)
                records.append(
                    {"clip": clip, "command": t.text, "confidence": t.confidence}
                    | ({"ungrounded": t.ungrounded} if t.ungrounded else {})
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
