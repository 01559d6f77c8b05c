"""The one loader for IIT-V2C-format datasets (the real IIT-V2C and SIM-V2C).

Layout (as IIT-V2C ships it)::

    <root>/train.txt, val.txt, test.txt     4-line records (v2c_common.annotations)
    <root>/videos/<video_id>.avi            one source video per video id (SIM-V2C's name)
    <root>/avi_video/<video_id>.avi         the same, under the real IIT-V2C's folder name
    <root>/videos/<video_id>/000000.jpg ... or extracted frames, one image per frame, in name order

A clip's video id is its clip id without the trailing ``_<index>``; its frames are the source
video's frames ``start..end`` (inclusive, first frame of a video is 0). From each clip
``n_frames`` frames (default 30, as in the paper) are sampled uniformly; shorter clips are padded
with the ImageNet mean frame and a mask tells real frames from padding.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from v2c_common.annotations import Annotation, read_annotations

IMAGENET_MEAN_RGB: np.ndarray = np.round(np.array([0.485, 0.456, 0.406]) * 255.0).astype(np.uint8)
"""The ImageNet mean colour as uint8 RGB (124, 116, 104): the padding frame's colour."""

VIDEO_SUFFIXES: tuple[str, ...] = (".avi", ".mp4", ".mkv", ".mov")
"""Video file suffixes looked for, in this order, before a frames folder."""

FRAME_SUFFIXES: frozenset[str] = frozenset({".jpg", ".jpeg", ".png", ".bmp"})
"""Image suffixes counted as frames inside a frames folder."""

VIDEOS_DIR_NAMES: tuple[str, ...] = ("videos", "avi_video")
"""Folder names under the root searched for videos when ``videos_dir`` is not given."""


class ClipError(ValueError):
    """A clip cannot be loaded; the message names the clip (and the video or range at fault)."""


@dataclass(frozen=True)
class ClipSample:
    """One loaded clip.

    Attributes:
        clip_id: the clip's id, e.g. ``P28_cam02_P28_sandwich_12``.
        command: its ground-truth command text.
        frames: ``(n, H, W, 3)`` uint8 RGB, the sampled frames then mean-frame padding.
        mask: ``(n,)`` bool, True where ``frames`` holds a real frame.
    """

    clip_id: str
    command: str
    frames: np.ndarray
    mask: np.ndarray


def sample_uniform(num_frames: int, n: int) -> np.ndarray:
    """Indices (int64, strictly increasing) of ``n`` frames spread uniformly over ``num_frames``.

    The first and last frames are always included; a clip of ``num_frames <= n`` frames gives
    all its indices ``0..num_frames-1``.

    Raises:
        ValueError: ``num_frames < 1`` or ``n < 1``.
    """
    if num_frames < 1:
        raise ValueError(f"num_frames must be >= 1, got {num_frames}")
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    if num_frames <= n:
        return np.arange(num_frames, dtype=np.int64)
    return np.round(np.linspace(0, num_frames - 1, n)).astype(np.int64)


def sample_clip(frames: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All of a clip's ``(T, H, W, 3)`` uint8 frames → the model's input: ``n`` uniformly sampled
    frames mean-padded to ``n`` (:func:`sample_uniform`, :func:`pad_with_mean_frame`), their
    ``(n,)`` mask, and the sampled indices into ``frames``."""
    picked = sample_uniform(len(frames), n)
    padded, mask = pad_with_mean_frame(frames[picked], n)
    return padded, mask, picked


def pad_with_mean_frame(frames: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Pad ``(T, H, W, 3)`` uint8 frames (``1 <= T <= n``) to ``n`` frames with the ImageNet mean frame.

    Returns:
        ``(frames, mask)``: ``(n, H, W, 3)`` uint8 and ``(n,)`` bool, True for the ``T`` real frames
        (which come first, in order).

    Raises:
        ValueError: wrong shape or dtype, no frames, or more than ``n`` frames.
    """
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise ValueError(f"frames must be (T, H, W, 3) uint8, got {frames.shape} {frames.dtype}")
    t = frames.shape[0]
    if not 1 <= t <= n:
        raise ValueError(f"need 1..{n} frames to pad to {n}, got {t}")
    out = np.empty((n, *frames.shape[1:]), dtype=np.uint8)
    out[:t] = frames
    out[t:] = IMAGENET_MEAN_RGB
    mask = np.zeros(n, dtype=bool)
    mask[:t] = True
    return out, mask


def _read_video_frames(video_path: Path, start: int, end: int) -> np.ndarray:
    cap = cv2.VideoCapture(str(video_path))
    try:
        if not cap.isOpened():
            raise ClipError(f"{video_path}: cannot open video")
        count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        if count > 0 and end >= count:
            raise ClipError(f"{video_path}: frame range {start}..{end} past the end of the video ({count} frames)")
        if start > 0 and not cap.set(cv2.CAP_PROP_POS_FRAMES, start):
            raise ClipError(f"{video_path}: cannot seek to frame {start}")
        frames = []
        for index in range(start, end + 1):
            ok, bgr = cap.read()
            if not ok:
                raise ClipError(
                    f"{video_path}: frame range {start}..{end} past the end of the video (no frame {index})"
                )
            frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    finally:
        cap.release()
    return np.stack(frames)


def _read_folder_frames(folder: Path, start: int, end: int) -> np.ndarray:
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in FRAME_SUFFIXES)
    if end >= len(files):
        raise ClipError(f"{folder}: frame range {start}..{end} past the end of the frames ({len(files)} frames)")
    frames = []
    for path in files[start : end + 1]:
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise ClipError(f"{path}: cannot read frame image")
        frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    if len({f.shape for f in frames}) != 1:
        raise ClipError(f"{folder}: frames {start}..{end} differ in size")
    return np.stack(frames)


def read_clip_frames(video_path: str | Path, start: int, end: int) -> np.ndarray:
    """Frames ``start..end`` (inclusive, 0-based) of a video file or frames folder.

    Args:
        video_path: a video file OpenCV can read (IIT-V2C: AVI), or a folder of frame images taken
            in file-name order.
        start: first frame index (0-based).
        end: last frame index (inclusive).

    Returns:
        ``(end - start + 1, H, W, 3)`` uint8 RGB.

    Raises:
        ClipError: the range is invalid or past the end, or the video cannot be opened or read.
        FileNotFoundError: ``video_path`` does not exist.
    """
    path = Path(video_path)
    if start < 0 or end < start:
        raise ClipError(f"{path}: bad frame range {start}..{end}")
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such video or frames folder")
    if path.is_dir():
        return _read_folder_frames(path, start, end)
    return _read_video_frames(path, start, end)


class IITV2CDataset:
    """One split of an IIT-V2C-format dataset.

    Args:
        root: dataset folder holding ``<split>.txt``.
        split: annotation file stem, e.g. ``train``, ``val``, ``test``.
        n_frames: frames per sample (paper: 30).
        videos_dir: where the source videos (or frames folders) are; default ``<root>/videos``,
            or ``<root>/avi_video`` when only that exists.

    Attributes:
        annotations: the split's records, in file order (usable without any videos present).

    Raises:
        FileNotFoundError: ``<root>/<split>.txt`` is missing.
        v2c_common.annotations.AnnotationError: a malformed record (empty command ...), naming the clip.
    """

    def __init__(self, root: str | Path, split: str, n_frames: int = 30, videos_dir: str | Path | None = None):
        if n_frames < 1:
            raise ValueError(f"n_frames must be >= 1, got {n_frames}")
        self.root = Path(root)
        self.split = split
        self.n_frames = n_frames
        path = self.root / f"{split}.txt"
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no annotation file for split {split!r}")
        self.annotations: list[Annotation] = read_annotations(path)
        if videos_dir is not None:
            self.videos_dir = Path(videos_dir)
        else:
            found = [self.root / d for d in VIDEOS_DIR_NAMES if (self.root / d).is_dir()]
            self.videos_dir = found[0] if found else self.root / VIDEOS_DIR_NAMES[0]

    def __len__(self) -> int:
        return len(self.annotations)

    def video_path(self, annotation: Annotation) -> Path:
        """The video file (or frames folder) holding ``annotation``'s clip.

        Raises:
            ClipError: none exists; the message names the clip and the places looked in.
        """
        base = self.videos_dir / annotation.video_id
        for candidate in (*(base.with_name(base.name + s) for s in VIDEO_SUFFIXES), base):
            if candidate.exists():
                return candidate
        raise ClipError(
            f"clip {annotation.clip_id!r}: video {annotation.video_id!r} not found "
            f"(looked for {base}{{{','.join(VIDEO_SUFFIXES)}}} and the frames folder {base}/)"
        )

    def __getitem__(self, index: int) -> ClipSample:
        """The clip at ``index``: ``n_frames`` uniformly sampled frames, mean-padded, with its mask.

        Raises:
            IndexError: ``index`` out of range.
            ClipError: missing video, range past the video's end or unreadable video, naming the clip.
        """
        a = self.annotations[index]
        frames = self.clip_frames(index)
        frames, mask, _ = sample_clip(frames, self.n_frames)
        return ClipSample(clip_id=a.clip_id, command=a.command, frames=frames, mask=mask)

    def clip_frames(self, index: int) -> np.ndarray:
        """Every frame of the clip at ``index``, ``(T, H, W, 3)`` uint8 RGB, before sampling.

        Raises:
            IndexError: ``index`` out of range.
            ClipError: missing video, range past the video's end or unreadable video, naming the clip.
        """
        if not -len(self) <= index < len(self):
            raise IndexError(f"index {index} out of range for {len(self)} clips")
        a = self.annotations[index]
        try:
            return read_clip_frames(self.video_path(a), a.start, a.end)
        except ClipError as e:
            if a.clip_id in str(e):
                raise
            raise ClipError(f"clip {a.clip_id!r}: {e}") from e
