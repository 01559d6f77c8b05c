"""Object permanence for a moving head camera (pure: numpy).

A frame shows what is in sight, not what is there: a hand that has just reached an orange covers
it from the head camera, and the next command ("take orange") would find no orange.
:class:`ObjectMemory` keeps an object that the camera saw before and does not see now while its
last pose is **hidden** in the new frame: most of a few points inside its last bounding box
project behind a nearer surface (depth at least ``margin`` nearer), onto pixels without depth, or
outside the image. Where the camera sees past the last pose (the table or floor behind it), the
object has gone (taken, moved) and is forgotten. A remembered object keeps its last pose and part
frames, with ``visibility`` 0 and ``pixel_count`` 0, so a consumer can tell it from a seen one
(and prefers a seen object of the same name).

An object seen again only in part, where it was (:meth:`ObjectMemory.partial_view`: little of its
outline its own, far fewer pixels than the view remembered, its fitted centre over the remembered
footprint), is remembered as it was seen before, not as the part: a bowl at the edge of the image,
past an arm, was fitted as a 7.8 × 6 cm object 6 cm off its centre, and a hand ran into the bowl
(watch-and-act seed 7,000,111).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from v2c_vision.core import DetectedObject

SAMPLE_SPREAD = 0.35
"""The points tested per object: its centre and the 8 corners of its bounding box shrunk to this
fraction of the half extent (inside the object, whatever its shape)."""


@dataclass(frozen=True)
class MemoryConfig:
    """Attributes:
    margin: a surface at least this much nearer than a remembered point hides it (m).
    hidden_fraction: share of an object's points that must be hidden to keep it (0..1).
    partial_visibility: a detection of a remembered object is a part of it (see
        :meth:`ObjectMemory.partial_view`) only with less than this ``visibility`` (0..1),
    visibility_drop: at least this much less than the remembered view's (0..1),
    partial_pixels: fewer pixels than this share of the remembered view's (0..1),
    partial_rise: and its centre within this height (m) of the remembered one (a taken object
        is lifted 10 cm).
    """

    margin: float = 0.03
    hidden_fraction: float = 0.5
    partial_visibility: float = 0.6
    visibility_drop: float = 0.2
    partial_pixels: float = 0.5
    partial_rise: float = 0.03

    def __post_init__(self) -> None:
        if self.margin <= 0 or not 0 < self.hidden_fraction <= 1:
            raise ValueError("margin must be > 0 and hidden_fraction in (0, 1]")
        if not (0 < self.partial_visibility <= 1 and 0 <= self.visibility_drop <= 1 and 0 < self.partial_pixels <= 1):
            raise ValueError("partial_visibility and partial_pixels must be in (0, 1], visibility_drop in [0, 1]")
        if self.partial_rise < 0:
            raise ValueError("partial_rise must be >= 0")


def sample_points(obj: DetectedObject) -> np.ndarray:
    """(9, 3) world points inside ``obj``'s bounding box: its centre and its shrunk corners (m)."""
    signs = np.array([[0, 0, 0]] + [[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    local = signs * (SAMPLE_SPREAD * 0.5 * obj.extent)
    return obj.position + local @ obj.rotation.T


def hidden_fraction(
    points: np.ndarray, depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, margin: float
) -> float:
    """Share of ``points`` (N, 3; world, m) that the camera cannot see in a frame: behind a
    surface at least ``margin`` (m) nearer than the point, on a pixel without depth (NaN or 0;
    ``inf``, nothing hit, counts as seen past), behind the camera or outside the image.
    ``depth`` (H, W) along the optical axis (m), ``K`` 3×3, ``T_world_cam`` 4×4."""
    cam = (points - T_world_cam[:3, 3]) @ T_world_cam[:3, :3]  # world → optical frame
    z = cam[:, 2]
    h, w = depth.shape
    hidden = np.ones(len(points), bool)
    ahead = z > 1e-6
    u = np.full(len(points), -1)
    v = np.full(len(points), -1)
    u[ahead] = np.rint(K[0, 0] * cam[ahead, 0] / z[ahead] + K[0, 2]).astype(int)
    v[ahead] = np.rint(K[1, 1] * cam[ahead, 1] / z[ahead] + K[1, 2]).astype(int)
    inside = ahead & (u >= 0) & (u < w) & (v >= 0) & (v < h)
    d = depth[v[inside], u[inside]].astype(float)
    known = np.isposinf(d) | (np.isfinite(d) & (d > 0))
    hidden[inside] = ~known | (d < z[inside] - margin)
    return float(hidden.mean())


class ObjectMemory:
    """The objects seen in the latest frame, plus those seen before and hidden now (see the
    module docstring). Keyed by instance id (stable across one scene's frames)."""

    def __init__(self, config: MemoryConfig | None = None) -> None:
        self.config = config or MemoryConfig()
        self.known: dict[int, DetectedObject] = {}

    def update(
        self, seen: list[DetectedObject], depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray
    ) -> list[DetectedObject]:
        """``seen`` (this frame's detections) followed by the remembered objects still hidden in
        this frame (``depth``, ``K``, ``T_world_cam`` as for :func:`hidden_fraction`) and those
        seen only in part where they stood (:meth:`partial_view`), as last seen whole."""
        partial = {o.instance_id for o in seen if o.instance_id in self.known and self.partial_view(o)}
        seen = [o for o in seen if o.instance_id not in partial]
        ids = {o.instance_id for o in seen}
        kept = [self.known[i] for i in partial] + [
            o
            for i, o in self.known.items()
            if i not in ids
            and i not in partial
            and hidden_fraction(sample_points(o), depth, K, T_world_cam, self.config.margin)
            >= self.config.hidden_fraction
        ]
        self.known = {o.instance_id: o for o in (*seen, *kept)}
        return [*seen, *(replace(o, visibility=0.0, pixel_count=0) for o in kept)]

    def partial_view(self, obj: DetectedObject) -> bool:
        """Whether ``obj`` (this frame's detection of a remembered instance) is a part of the
        remembered view where it was: less than ``partial_visibility`` of its outline its own,
        ``visibility_drop`` less than the remembered view's, fewer than ``partial_pixels`` of its
        pixels, and its centre over the remembered footprint (inside the remembered box along its
        axes that lie across the table) and within ``partial_rise`` (m) of its height."""
        c, old = self.config, self.known[obj.instance_id]
        if obj.visibility >= min(c.partial_visibility, old.visibility - c.visibility_drop):
            return False
        if obj.pixel_count >= c.partial_pixels * old.pixel_count:
            return False
        d = np.asarray(obj.position, float) - np.asarray(old.position, float)
        rot = np.asarray(old.rotation, float)
        flat = np.array([d[0], d[1], 0.0]) @ rot  # the horizontal offset along the remembered axes
        level = np.abs(rot[2]) < 0.5  # the remembered axes that lie across the table
        inside = bool(np.all(np.abs(flat[level]) <= 0.5 * np.asarray(old.extent, float)[level]))
        return inside and abs(float(d[2])) <= c.partial_rise

    def update_from_frame(self, seen: list[DetectedObject], frame: Any) -> list[DetectedObject]:
        """:meth:`update` with a rendered frame's ``depth``, ``K`` and ``pose`` (e.g. ``v2c_sim.camera.Frame``)."""
        return self.update(seen, frame.depth, frame.K, frame.pose)

    def clear(self) -> None:
        """Forget every object."""
        self.known.clear()
