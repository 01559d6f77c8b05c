"""Object poses and affordance part frames from depth and rendered label images (pure: numpy + OpenCV).

Conventions
-----------
* Camera: ROS optical frame (z forward, x right, y down). Pixel ``(col, row)`` has its centre at
  integer coordinates (OpenCV convention), so pixel ``(u, v)`` with depth ``z`` (metres, along the
  optical axis, not along the ray) back-projects to ``((u - cx) z / fx, (v - cy) z / fy, z)``.
* World: ``T_world_cam`` (4x4) maps camera-frame points to the world frame; world ``+z`` is up.
* Object pose: ``rotation`` (3x3, right-handed, columns = object axes in the world) and
  ``position`` (metres, world). Columns: ``z`` = the object axis closest to world up, signed up;
  ``x`` = the longer of the other two, signed away from the camera (for a cylinder or sphere
  standing up, whose round axes have no direction of their own: the direction a handle or spout
  sticks out, else the horizontal line of sight from the camera); ``y = z × x``. ``extent``
  (metres) is the object's size along those columns. :attr:`DetectedObject.major_axis` is the
  column with the largest extent.
* What "position" means: the centre of the object's bounding box in its own axes, from the
  fitted ``shape``:

  - ``box``: axes from the face normals (the dominant face direction, then a 4-fold circular
    mean of the faces perpendicular to it; with a single visible face, the minimum-area
    rectangle of the points in its plane). Each outer face (the outermost of parallel faces,
    at the extreme of the points) fixes its side of the box exactly; the opposite side is the
    extreme visible point along that axis. This is the true box centre whenever, along each
    axis, a face or the far silhouette edge is visible (the usual view from a head camera above
    a table: the top and one or two side faces).
  - ``cylinder``: a RANSAC circle on the side points across the candidate axis, then
    Gauss-Newton on axis, axis point and radius; the box spans the circle, whatever sticks out
    of it (handles, spouts) and the visible axial range (a visible cap fixes its end exactly).
  - ``sphere``: a least-squares sphere; the box spans it and whatever sticks out (a stem).
  - ``generic``: axes are the principal axes of the area-weighted visible points; ``position`` is
    the centre of their bounding box in those axes (the visible surface's bounding geometry).

  Hidden parts (occlusion, truncation by the image border) shrink the fitted extent and shift
  the centre toward the visible part; :attr:`DetectedObject.visibility` says how much of the
  outline is occluded.
* Part frames (:class:`PartFrame`): ``rotation`` columns are ``x`` = approach axis (the direction
  in which a hand or tool moves to act on the part), ``y`` = closing axis (the direction in which
  fingers close), ``z = x × y``. Per affordance class:

  - ``grasp``, ``w-grasp``: ``position`` = centre of the grasp region (on the axis for a
    cylinder's side, the centre of the region's box in object axes otherwise). Side grasp:
    approach horizontal, from the camera (the robot's side) toward the part (for a box: along
    the box's horizontal face normal closest to that direction), closing horizontal, ``z`` up.
    Flat objects (extent along ``z`` below :attr:`VisionConfig.flat_height`) get a top grasp:
    approach straight down, closing across the object's major axis.
  - ``contain``: ``position`` = centre of the opening (top rim centre: the top of a cylinder's
    axis, or the top of the region at its horizontal centre); approach = down (into the
    opening), so the opening axis (up) is ``-x``.
  - ``support``: ``position`` = centre of the top of the region; approach = down.
  - any other class (``cut``, ``hit``, ``pound``, ``display``, ``engine``): ``position`` = centre
    of the region's box in object axes; ``rotation`` = the object's rotation.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

IIT_AFF_CLASSES: dict[int, str] = {
    1: "contain",
    2: "cut",
    3: "display",
    4: "engine",
    5: "grasp",
    6: "hit",
    7: "pound",
    8: "support",
    9: "w-grasp",
}
"""IIT-AFF affordance ids → class names (0 is background); used where the label table omits an id."""

SHAPES = ("box", "cylinder", "sphere", "generic")
"""Values of :attr:`DetectedObject.shape`."""

UP = np.array([0.0, 0.0, 1.0])
"""World up (ROS world convention)."""


class VisionInputError(ValueError):
    """Images, intrinsics or pose that cannot be processed; the message says what is wrong."""


class LabelTableError(ValueError):
    """A label table that cannot be parsed; the message says what is wrong."""


@dataclass(frozen=True)
class VisionConfig:
    """Tuning of :func:`detect_objects` (lengths in metres, angles in degrees)."""

    min_pixels: int = 100
    """Objects with fewer valid-depth pixels are not reported."""
    min_part_pixels: int = 30
    """Affordance regions (connected, per class) with fewer pixels get no part frame."""
    max_parts_per_object: int = 8
    """At most this many part frames per object (the largest regions are kept)."""
    min_depth: float = 0.05
    max_depth: float = 20.0
    """Depths outside [min_depth, max_depth] (and NaN, inf, 0) are ignored."""
    depth_jump: float = 0.02
    """Neighbouring pixels whose depths differ by more than this (plus 2% of the depth) are not
    on the same surface: no normal is taken across them."""
    normal_steps: tuple[int, ...] = (1, 3)
    """Pixel baselines of the normals, tried in turn while no shape fits (the wider one copes
    with noisy depth at the cost of more pixels lost near edges)."""
    normal_agreement_deg: float = 15.0
    """A pixel's normal is kept only where its two one-sided estimates agree this well (drops
    pixels on creases and edges)."""
    face_angle_deg: float = 12.0
    """A normal within this angle of an axis belongs to a face (box) or cap (cylinder); within
    this angle of the plane perpendicular to it, to a cylinder's side."""
    shape_fraction: float = 0.85
    """The fraction of surface area whose normals must fit a box (or cylinder) for that shape."""
    cylinder_min_arc_deg: float = 40.0
    """A cylinder's visible side normals must span at least this arc (else it is a flat face)."""
    min_face_pixels: int = 15
    """Faces or caps with fewer pixels are not fitted as planes."""
    outlier_factor: float = 6.0
    """Points farther from the median point than this times their median distance to it (plus
    1 cm) are dropped before fitting (stray pixels, mislabelled specks)."""
    max_fit_points: int = 800
    """Cylinder fits use an evenly strided subset of at most about this many side points."""
    fit_tolerance: float = 0.0015
    """Points within this distance of a fitted surface are its inliers (cylinder consensus)."""
    max_object_points: int = 4000
    """Shape fits use an evenly strided subset of at most about this many of an object's points."""
    flat_height: float = 0.04
    """Objects lower than this along their ``z`` axis get top grasps."""
    occlusion_margin: float = 0.01
    """A neighbouring foreign pixel occludes an object's outline when it is nearer by this much."""
    ignore_names: frozenset[str] = frozenset({"background", "robot"})
    """Instances with these names in the label table are not reported (the robot's own body)."""

    def __post_init__(self) -> None:
        names = ("min_pixels", "min_part_pixels", "max_parts_per_object", "min_face_pixels", "max_fit_points")
        for name in (*names, "max_object_points"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"VisionConfig.{name} must be at least 1, got {getattr(self, name)}")
        if not 0 < self.min_depth < self.max_depth:
            raise ValueError(f"VisionConfig needs 0 < min_depth < max_depth, got {self.min_depth}, {self.max_depth}")
        if not 0 < self.shape_fraction <= 1:
            raise ValueError(f"VisionConfig.shape_fraction must be in (0, 1], got {self.shape_fraction}")


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class PartFrame:
    """A frame on one affordance region of an object (see the module docstring for conventions).

    Attributes:
        affordance: IIT-AFF class, e.g. ``grasp``.
        position: (3,) world position, metres.
        rotation: (3, 3) columns ``x`` = approach, ``y`` = closing, ``z = x × y`` (world).
        extent: (3,) size of the region along the object's axes, metres (for a band of a
            cylinder's side or of a sphere, the full body width across: the far side is hidden).
        pixel_count: pixels in the region.
    """

    affordance: str
    position: np.ndarray
    rotation: np.ndarray
    extent: np.ndarray
    pixel_count: int

    def __post_init__(self) -> None:
        for name in ("position", "rotation", "extent"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))

    @property
    def approach(self) -> np.ndarray:
        """(3,) unit approach axis in the world."""
        return self.rotation[:, 0]

    @property
    def closing(self) -> np.ndarray:
        """(3,) unit closing axis in the world."""
        return self.rotation[:, 1]


@dataclass(frozen=True, eq=False)
class DetectedObject:
    """One visible object instance (see the module docstring for the pose conventions).

    Attributes:
        instance_id: id in the instance label image.
        name: object name from the label table, e.g. ``milk box``.
        shape: fitted primitive, one of :data:`SHAPES`.
        position: (3,) world position of the fitted centre, metres.
        rotation: (3, 3) right-handed, columns = object axes in the world.
        extent: (3,) size along the rotation's columns, metres.
        visibility: fraction (0..1) of the object's image outline that is its own silhouette
            rather than a nearer occluding surface or the image border.
        pixel_count: pixels with valid depth.
        parts: part frames, largest region first within each class.
        color: mean RGB of the object's pixels, 0..1.
    """

    instance_id: int
    name: str
    shape: str
    position: np.ndarray
    rotation: np.ndarray
    extent: np.ndarray
    visibility: float
    pixel_count: int
    parts: tuple[PartFrame, ...] = ()
    color: tuple[float, float, float] = (0.5, 0.5, 0.5)

    def __post_init__(self) -> None:
        for name in ("position", "rotation", "extent"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        object.__setattr__(self, "parts", tuple(self.parts))

    @property
    def major_axis(self) -> np.ndarray:
        """(3,) unit axis of the largest extent (a column of :attr:`rotation`)."""
        return self.rotation[:, int(np.argmax(self.extent))]

    def parts_of(self, affordance: str) -> list[PartFrame]:
        """The part frames of one affordance class, e.g. ``grasp``."""
        return [p for p in self.parts if p.affordance == affordance]


@dataclass(frozen=True)
class LabelTable:
    """What the ids in the instance and affordance images mean.

    Attributes:
        instances: instance id → object name.
        affordances: affordance id → IIT-AFF class.
        stamp: (sec, nanosec) from which the table holds.
    """

    instances: Mapping[int, str]
    affordances: Mapping[int, str] = field(default_factory=lambda: dict(IIT_AFF_CLASSES))
    stamp: tuple[int, int] = (0, 0)

    @classmethod
    def from_json(cls, text: str) -> LabelTable:
        """Parse ``{"stamp": [sec, nanosec], "instances": {"<id>": "<name>"}, "affordances": {"<id>": "<class>"}}``
        (``stamp`` and ``affordances`` optional).

        Raises:
            LabelTableError: not JSON, or a field of the wrong type.
        """
        try:
            d = json.loads(text)
        except json.JSONDecodeError as e:
            raise LabelTableError(f"label table is not JSON: {e}") from None
        if not isinstance(d, dict) or not isinstance(d.get("instances"), dict):
            raise LabelTableError('label table needs an object with an "instances" object')
        try:
            inst = {int(k): str(v) for k, v in d["instances"].items()}
            aff = {int(k): str(v) for k, v in d.get("affordances", IIT_AFF_CLASSES).items()}
            sec, nsec = d.get("stamp", (0, 0))
            stamp = (int(sec), int(nsec))
        except (TypeError, ValueError) as e:
            raise LabelTableError(f"label table has a malformed field: {e}") from None
        return cls(inst, aff, stamp)

    def to_json(self) -> str:
        """The JSON text :meth:`from_json` reads."""
        return json.dumps(
            {
                "stamp": list(self.stamp),
                "instances": {str(k): v for k, v in sorted(self.instances.items())},
                "affordances": {str(k): v for k, v in sorted(self.affordances.items())},
            }
        )

    def affordance_name(self, aff_id: int) -> str:
        """Class of an affordance id (the table first, then IIT-AFF, else ``affordance_<id>``)."""
        return self.affordances.get(aff_id) or IIT_AFF_CLASSES.get(aff_id, f"affordance_{aff_id}")


# ----------------------------------------------------------------------------------------------
# image level


def _check_inputs(rgb, depth, instance, affordance, K, T_world_cam) -> tuple[np.ndarray, ...]:
    depth = np.asarray(depth)
    instance = np.asarray(instance)
    affordance = np.asarray(affordance)
    if depth.ndim != 2:
        raise VisionInputError(f"depth must be (H, W), got shape {depth.shape}")
    h, w = depth.shape
    if instance.shape != (h, w) or affordance.shape != (h, w):
        raise VisionInputError(
            f"image sizes differ: depth {depth.shape}, instance {instance.shape}, affordance {affordance.shape}"
        )
    if rgb is not None and np.asarray(rgb).shape[:2] != (h, w):
        raise VisionInputError(f"image sizes differ: depth {depth.shape}, rgb {np.asarray(rgb).shape}")
    if not np.issubdtype(instance.dtype, np.integer) or not np.issubdtype(affordance.dtype, np.integer):
        raise VisionInputError(f"label images must be integer, got {instance.dtype} and {affordance.dtype}")
    K = np.asarray(K, dtype=float)
    T = np.asarray(T_world_cam, dtype=float)
    if K.shape != (3, 3) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise VisionInputError(f"K must be 3x3 with positive focal lengths, got {K.tolist()}")
    if T.shape != (4, 4) or not np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-4):
        raise VisionInputError("T_world_cam must be a 4x4 rigid transform")
    return depth.astype(np.float32, copy=False), instance, affordance, K, T


@dataclass(frozen=True, eq=False)
class _PointMap:
    """Camera-frame points of the crop around the labelled pixels, back-projected on demand (a
    whole point map would cost more to fill than all the lookups), and the camera pose.

    Points are kept as planes (x, y, z; "planar": (3, N) for N points) rather than rows: a gather
    then gives contiguous coordinate rows, which numpy handles several times faster than the
    columns of an (N, 3) array.
    """

    z: np.ndarray
    """(h, w) float32 depth, metres (0 where invalid)."""
    us: np.ndarray
    """(w,) ``(u - cx) / fx`` of the crop's columns ``u``."""
    vs: np.ndarray
    """(h,) ``(v - cy) / fy`` of the crop's rows ``v``."""
    lab: np.ndarray
    """(h, w) instance id where the depth is valid, else 0."""
    R: np.ndarray
    """(3, 3) camera-to-world rotation."""
    t: np.ndarray
    """(3,) camera position in the world, metres."""

    def points(self, rows: np.ndarray, cols: np.ndarray, lin: np.ndarray) -> np.ndarray:
        """(3, *rows.shape) float32 camera-frame points (m) of the crop's pixels (``rows``, ``cols``;
        flat indices ``lin``)."""
        out = np.empty((3, *rows.shape), np.float32)
        z = self.z.ravel().take(lin)
        np.multiply(self.us.take(cols), z, out=out[0])
        np.multiply(self.vs.take(rows), z, out=out[1])
        out[2] = z
        return out

    def camera(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """(3, N) float64 camera-frame points (m) of the crop's pixels (``rows``, ``cols``)."""
        return self.points(rows, cols, rows * self.z.shape[1] + cols).astype(float)

    def world(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """(3, N) world points (m) of the crop's pixels (``rows``, ``cols``)."""
        return self.R @ self.camera(rows, cols) + self.t[:, None]


def _normals_at(
    pm: _PointMap,
    oid: int,
    rr: np.ndarray,
    cc: np.ndarray,
    box: tuple[int, int, int, int],
    cfg: VisionConfig,
    step: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """(3, N) unit normals (camera frame, toward the camera; 0 where invalid) of instance
    ``oid``'s valid pixels (``rr``, ``cc``; inside ``box`` = first row, last row, first column,
    last column) and (N,) where they are valid.

    A normal is taken from the right/down and from the left/up neighbours ``step`` pixels away
    (same instance, valid depth, no depth jump); it is kept where both exist and agree within
    ``normal_agreement_deg``.
    """
    h, w = pm.lab.shape
    if h <= 2 * step or w <= 2 * step:
        return np.zeros((3, len(rr))), np.zeros(len(rr), bool)
    if box[0] >= step and box[1] < h - step and box[2] >= step and box[3] < w - step:
        good = np.ones(len(rr), bool)
    else:  # pixels near the crop's edge have no neighbours there; any pixel inside stands in
        good = (rr >= step) & (rr < h - step) & (cc >= step) & (cc < w - step)
        rr, cc = np.where(good, rr, step), np.where(good, cc, step)
    lin = rr * w + cc
    pc = pm.points(rr, cc, lin)
    # the four neighbours at once: right, left, down, up
    nb_lin = lin + np.array([step, -step, step * w, -step * w])[:, None]
    nb = pm.points(rr + np.array([0, 0, step, -step])[:, None], cc + np.array([step, -step, 0, 0])[:, None], nb_lin)
    nb -= pc[:, None]  # (3, 4, N)
    good &= np.logical_and.reduce(
        (pm.lab.ravel().take(nb_lin) == oid) & (np.abs(nb[2]) < cfg.depth_jump + 0.02 * pc[2]), axis=0
    )
    # right × down and left × up: both away from the camera
    n = _cross_planes(nb[:, :2], nb[:, 2:])  # (3, 2, N)
    ln = np.sqrt(np.einsum("ikn,ikn->kn", n, n))
    good &= (ln[0] > 0) & (ln[1] > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        agree = np.einsum("in,in->n", n[:, 0], n[:, 1])
        good &= agree > math.cos(math.radians(cfg.normal_agreement_deg)) * ln[0] * ln[1]
        s = (n / ln).sum(axis=1)
        s /= np.sqrt(np.einsum("in,in->n", s, s))
    return np.where(good, -s, 0.0), good


@dataclass(frozen=True, eq=False)
class _Outlines:
    """Outline pixels of the instances in a label image, grouped by instance id.

    An outline pixel of an instance has a 4-neighbour of another label (or the image border); it
    is occluded when that neighbour is the border or a surface nearer by ``occlusion_margin``.
    """

    ids: np.ndarray
    """(M,) the instance ids that have outline pixels (every labelled instance), ascending."""
    total: np.ndarray
    """(M,) outline pixels per instance."""
    occluded: np.ndarray
    """(M,) occluded outline pixels per instance."""
    box: np.ndarray
    """(M, 4) int: first row, last row, first column, last column of each instance's pixels
    (its outline spans them all)."""


def _outlines(inst: np.ndarray, z: np.ndarray, ok: np.ndarray, cfg: VisionConfig) -> _Outlines:
    """:class:`_Outlines` of the labelled (> 0) pixels of ``inst`` (depth ``z`` in metres, valid
    where ``ok``; invalid depth is infinitely far)."""
    h, w = inst.shape
    dh = inst[:, 1:] != inst[:, :-1]
    dv = inst[1:] != inst[:-1]
    edge = np.zeros((h, w), bool)
    edge[:, 1:] = dh
    edge[:, :-1] |= dh
    edge[1:] |= dv
    edge[:-1] |= dv
    edge[[0, -1]] = True
    edge[:, [0, -1]] = True
    edge &= inst > 0
    lin = np.flatnonzero(edge)
    instf, zf, okf = inst.ravel(), z.ravel(), ok.ravel()
    ids = instf.take(lin)
    rows, cols = np.divmod(lin, w)
    occ = (rows == 0) | (rows == h - 1) | (cols == 0) | (cols == w - 1)  # the border occludes
    inner = np.flatnonzero(~occ)  # the others have all four neighbours
    li, idi = lin[inner], ids[inner]
    zmin = np.where(okf.take(li), zf.take(li), np.inf) - cfg.occlusion_margin
    hit = np.zeros(len(li), bool)
    for off in (1, -1, w, -w):
        ln = li + off
        hit |= (instf.take(ln) != idi) & (np.where(okf.take(ln), zf.take(ln), np.inf) < zmin)
    occ[inner] = hit
    order = np.argsort(ids, kind="stable")  # keeps each instance's pixels in raster order
    ids, rows, cols, occ = ids[order], rows[order], cols[order], occ[order]
    uniq, start = np.unique(ids, return_index=True)
    end = np.append(start[1:], len(ids))
    box = np.stack([rows[start], rows[end - 1], np.minimum.reduceat(cols, start), np.maximum.reduceat(cols, start)])
    return _Outlines(uniq, end - start, np.add.reduceat(occ.astype(np.int64), start), box.T)


def detect_objects(
    rgb: np.ndarray | None,
    depth: np.ndarray,
    instance: np.ndarray,
    affordance: np.ndarray,
    K: np.ndarray,
    T_world_cam: np.ndarray,
    labels: LabelTable,
    config: VisionConfig | None = None,
) -> list[DetectedObject]:
    """Detect the labelled objects in one frame.

    Args:
        rgb: (H, W, 3) uint8 or ``None`` (used only for :attr:`DetectedObject.color`).
        depth: (H, W) depth along the optical axis, metres; NaN, inf, 0 and out-of-range ignored.
        instance: (H, W) integer instance ids, 0 = background.
        affordance: (H, W) integer affordance ids (IIT-AFF), 0 = none.
        K: (3, 3) camera intrinsics.
        T_world_cam: (4, 4) pose of the camera optical frame in the world.
        labels: names of the instance and affordance ids; ids missing from it are not reported.
        config: tuning; defaults if ``None``.

    Returns:
        The objects with at least ``min_pixels`` valid pixels, sorted by instance id.

    Raises:
        VisionInputError: mismatched image sizes, non-integer labels, bad K or pose.
    """
    cfg = config or VisionConfig()
    depth, instance, affordance, K, T = _check_inputs(rgb, depth, instance, affordance, K, T_world_cam)
    # int32 (ROS 32SC1) is used as it is; other integer types as int64
    inst = instance if instance.dtype in (np.int32, np.int64) else instance.astype(np.int64)
    if inst.min(initial=0) < 0:
        raise VisionInputError("instance ids must be non-negative")
    labelled = inst > 0
    if not labelled.any():
        return []
    rows = np.flatnonzero(labelled.any(axis=1))
    cols = np.flatnonzero(labelled.any(axis=0))
    r0, r1 = max(rows[0] - 1, 0), min(rows[-1] + 2, depth.shape[0])
    c0, c1 = max(cols[0] - 1, 0), min(cols[-1] + 2, depth.shape[1])
    crop = (slice(r0, r1), slice(c0, c1))
    z = depth[crop]
    ic = np.ascontiguousarray(inst[crop])  # flat views of it in _outlines
    ac = np.asarray(affordance)[crop]
    if ac.min(initial=0) < 0:  # negative affordance ids mean none, as 0 does
        ac = np.maximum(ac, 0)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(z) & (z >= cfg.min_depth) & (z <= cfg.max_depth)
    zs = np.where(ok, z, np.float32(0.0))
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    us = (np.arange(c0, c1, dtype=np.float32) - cx) / fx
    vs = (np.arange(r0, r1, dtype=np.float32) - cy) / fy
    # the crop keeps a margin of unlabelled pixels except where it meets the image border, so the
    # crop's border in _outlines touches labelled pixels only at the real border
    outlines = _outlines(ic, zs, ok, cfg)
    pm = _PointMap(zs, us, vs, np.where(ok, ic, 0), np.ascontiguousarray(T[:3, :3]), T[:3, 3].copy())
    cam = pm.t
    rgb_f = None
    if rgb is not None and np.ndim(rgb) == 3 and np.shape(rgb)[2] >= 3:
        rgb_f = np.asarray(rgb).reshape(-1, np.shape(rgb)[2])  # flat, for one-index gathers
    w_img = depth.shape[1]
    out: list[DetectedObject] = []
    for oid, n_outline, n_occluded, (ra, rb, ca, cb) in zip(
        outlines.ids.tolist(), outlines.total.tolist(), outlines.occluded.tolist(), outlines.box.tolist(), strict=True
    ):
        if oid not in labels.instances or labels.instances[oid] in cfg.ignore_names:
            continue
        mask = pm.lab[ra : rb + 1, ca : cb + 1] == oid
        fl = np.flatnonzero(mask)  # the object's valid pixels in raster order, in its outline's box
        cnt = len(fl)
        if cnt < cfg.min_pixels:
            continue
        bw = cb - ca + 1
        used = np.flatnonzero(mask.any(axis=0))  # the columns with valid pixels
        tr0, tr1, tc0, tc1 = int(fl[0] // bw), int(fl[-1] // bw), int(used[0]), int(used[-1])
        box = (ra + tr0, ra + tr1, ca + tc0, ca + tc1)  # of the valid pixels (crop rows, columns)
        fl = fl[:: max(1, cnt // cfg.max_object_points)]  # geometry from an even subset of large objects
        rr, cc = np.divmod(fl, bw)
        rr += ra
        cc += ca
        pc = pm.camera(rr, cc)  # planar, see _PointMap
        pw = pm.R @ pc + cam[:, None]
        keep = _inliers(pw, cfg)
        if np.count_nonzero(keep) < cfg.min_pixels:
            continue
        p = _cols(pw, keep)
        rng = np.sqrt(np.einsum("in,in->n", pc, pc))
        for step in cfg.normal_steps:  # a wider baseline when noisy depth defeats the shape fits
            nc, hn = _normals_at(pm, oid, rr, cc, box, cfg, step)
            # pixel footprint area: z² cos(alpha) / (fx fy cos(theta))
            cos_t = np.abs(np.einsum("in,in->n", nc, pc)) / rng
            cos_t = np.clip(np.where(hn, cos_t, _median(cos_t[hn]) if hn.any() else 1.0), 0.25, 1.0)
            area = pc[2] ** 2 * (pc[2] / rng) / (fx * fy * cos_t)
            kh = np.flatnonzero(keep & hn)
            fit = _fit_object(p, pw.take(kh, axis=1), pm.R @ nc.take(kh, axis=1), area.take(kh), area[keep], cam, cfg)
            if fit.shape != "generic":
                break
        color = (0.5, 0.5, 0.5)
        if rgb_f is not None:  # the mean of the pixels (their sum is exact in float64, whatever the order)
            total = np.ones(len(rr)) @ rgb_f.take((rr + r0) * w_img + cc + c0, axis=0)[:, :3].astype(float)
            color = tuple((total / len(rr) / 255.0).tolist())
        vis = 1.0 - n_occluded / n_outline
        aff = ac[box[0] : box[1] + 1, box[2] : box[3] + 1]
        parts = _parts(aff, mask[tr0 : tr1 + 1, tc0 : tc1 + 1], (box[0], box[2]), pm, fit, cam, labels, cfg)
        out.append(
            DetectedObject(
                instance_id=int(oid),
                name=labels.instances[oid],
                shape=fit.shape,
                position=fit.centre,
                rotation=fit.R,
                extent=fit.extent,
                visibility=vis,
                pixel_count=int(cnt),
                parts=parts,
                color=color,  # type: ignore[arg-type]
            )
        )
    return out


def detect_in_frame(frame: Any, config: VisionConfig | None = None) -> list[DetectedObject]:
    """:func:`detect_objects` on a rendered camera frame (anything with ``rgb``, ``depth`` (m),
    ``instance``, ``affordance``, ``K``, ``pose`` (4×4 optical frame in the world) and ``labels``
    ``{"instances": {id: name}, "affordances": {id: class}}``, e.g. ``v2c_sim.camera.Frame``).
    Instance id 0 (background) is left out of the table."""
    table = frame.labels
    instances = {int(k): v for k, v in table["instances"].items() if int(k) > 0}
    if "affordances" not in table:
        return detect_objects(
            frame.rgb, frame.depth, frame.instance, frame.affordance, frame.K, frame.pose, LabelTable(instances), config
        )
    labels = LabelTable(instances, {int(k): v for k, v in table["affordances"].items()})
    return detect_objects(frame.rgb, frame.depth, frame.instance, frame.affordance, frame.K, frame.pose, labels, config)


def _inliers(p: np.ndarray, cfg: VisionConfig) -> np.ndarray:
    """Of the planar points ``p`` (3, N), those within ``outlier_factor`` times the median
    distance (plus 1 cm) of the median point."""
    e = p - _median(p)[:, None]
    d = np.sqrt(np.einsum("in,in->n", e, e))
    return d <= cfg.outlier_factor * _median(d) + 0.01


def _median(a: np.ndarray) -> np.ndarray:
    """Median along the last axis of a non-empty, NaN-free float array: :func:`numpy.median`'s
    value without its per-call overhead (a tenth of a millisecond, ~40 calls per frame)."""
    k = a.shape[-1] // 2
    if a.shape[-1] % 2:
        return np.partition(a, k, axis=-1)[..., k]
    part = np.partition(a, (k - 1, k), axis=-1)
    return (part[..., k - 1] + part[..., k]) / 2


# ----------------------------------------------------------------------------------------------
# shape fitting


@dataclass(frozen=True, eq=False)
class _Fit:
    shape: str
    R: np.ndarray  # columns: object axes after the sign/order convention
    centre: np.ndarray
    extent: np.ndarray
    radius: float = 0.0  # cylinder: radius, axis R[:, axis] through axis_point; sphere: radius,
    axis: int = 2  # centre axis_point
    axis_point: np.ndarray | None = None


def _fit_object(
    p: np.ndarray,
    pn: np.ndarray,
    nn: np.ndarray,
    wn: np.ndarray,
    area: np.ndarray,
    cam: np.ndarray,
    cfg: VisionConfig,
) -> _Fit:
    """Fit a box, a cylinder, a sphere or (else) principal axes to an object's planar world
    points ``p`` (3, N) with pixel areas ``area`` (m²); ``pn`` (3, M) those of them with a valid
    normal, ``nn`` (3, M) their normals and ``wn`` their areas."""
    cos_f = math.cos(math.radians(cfg.face_angle_deg))
    sin_f = math.sin(math.radians(cfg.face_angle_deg))
    if nn.shape[1] >= 3 * cfg.min_face_pixels:
        E = np.linalg.eigh((nn * wn) @ nn.T)[1]
        wsum = wn.sum()
        C = np.column_stack([E, UP])  # candidate axes: the principal directions and up
        R0 = _box_axes(nn, wn, C, cfg)
        D = R0.T @ nn
        on_axis = np.abs(D) > cos_f
        if wn[on_axis[0] | on_axis[1] | on_axis[2]].sum() >= cfg.shape_fraction * wsum:
            return _fit_box(p, pn, nn, R0, D, on_axis, cam, cfg)
        al = np.abs(C.T @ nn)
        side, cap = al < sin_f, al > cos_f
        frac = ((side | cap) @ wn) / wsum
        n_side = np.count_nonzero(side, axis=1)
        best = None
        for j in np.argsort(-frac, kind="stable").tolist():  # the candidate with the most area first
            if frac[j] < cfg.shape_fraction:
                break
            if (
                n_side[j] >= 3 * cfg.min_face_pixels
                and _arc_deg(_cols(nn, side[j]), C[:, j]) >= cfg.cylinder_min_arc_deg
            ):
                best = j
                break
        if best is not None:
            icap = np.flatnonzero(cap[best])
            cap_pts, cap_n = pn.take(icap, axis=1), nn.take(icap, axis=1)
            fit = _fit_cylinder(p, _cols(pn, side[best]), C[:, best], cap_pts, cap_n, cam, cfg)
            if fit is not None:
                return fit
    return _fit_sphere(p, cam, cfg) or _fit_generic(p, area, cam)


def _box_axes(nn: np.ndarray, wn: np.ndarray, candidates: np.ndarray, cfg: VisionConfig) -> np.ndarray:
    """Box axes from the planar normals ``nn`` (3, N) with areas ``wn``: the candidate direction
    (a column of ``candidates``) with the most face area (refined to its cluster's mean normal),
    then the in-plane axes from the normals perpendicular to it (4-fold circular mean, so faces
    90° apart agree). Columns: that axis and two perpendiculars (arbitrary when no perpendicular
    face is seen)."""
    cos_f = math.cos(math.radians(cfg.face_angle_deg))
    sin_f = math.sin(math.radians(cfg.face_angle_deg))
    a = candidates[:, int(np.argmax((np.abs(candidates.T @ nn) > cos_f) @ wn))]
    for _ in range(2):
        d = a @ nn
        m = np.abs(d) > cos_f
        if not m.any():
            break
        a = nn @ np.where(m, np.copysign(wn, d), 0.0)  # area-weighted sum of the cluster, signed
        a /= _norm(a)
    B = _basis_rows(a)
    perp = np.abs(a @ nn) < sin_f
    if np.count_nonzero(perp) >= cfg.min_face_pixels:
        # Σ w e^{4iθ} of the in-plane angles θ, from cos 2θ and sin 2θ of the unit in-plane normals
        iperp = np.flatnonzero(perp)
        x, y = B[1:] @ nn.take(iperp, axis=1)
        rho2 = x * x + y * y
        c2, s2 = (x * x - y * y) / rho2, 2 * x * y / rho2
        w = wn.take(iperp)
        phi = math.atan2(float(w @ (2 * c2 * s2)), float(w @ (c2 * c2 - s2 * s2))) / 4
        B[1:] = [[math.cos(phi), math.sin(phi)], [-math.sin(phi), math.cos(phi)]] @ B[1:]
    return B.T


def _fit_sphere(p: np.ndarray, cam: np.ndarray, cfg: VisionConfig) -> _Fit | None:
    """Least-squares sphere through the planar points ``p`` (3, N) (trimming points off it, e.g.
    a stem or a foot); ``None`` unless most points lie on it. The box spans the sphere and the
    points off it."""
    if p.shape[1] < 3 * cfg.min_face_pixels:
        return None
    pts = p
    for _ in range(2):
        # ‖p - c‖² = r²  ⇔  2 p·c + (r² - ‖c‖²) = ‖p‖², linear least squares in c and r² - ‖c‖²; in
        # coordinates about the mean point (well conditioned) through the 4×4 normal equations
        m = pts.mean(axis=1)
        q = pts - m[:, None]
        At = np.vstack([2 * q, np.ones(q.shape[1])])
        try:
            sol = np.linalg.solve(At @ At.T, At @ np.einsum("in,in->n", q, q))
        except np.linalg.LinAlgError:  # coplanar or collinear points: no sphere
            return None
        c = m + sol[:3]
        r = math.sqrt(max(sol[3] + sol[:3] @ sol[:3], 0.0))
        d = pts - c[:, None]
        res = np.abs(np.sqrt(np.einsum("in,in->n", d, d)) - r)
        keep = res <= max(3.0 * 1.4826 * _median(res), 1e-3)
        if np.count_nonzero(keep) < 3 * cfg.min_face_pixels:
            return None
        pts = _cols(pts, keep)
    if not 0 < r < 1.0 or np.count_nonzero(res <= 0.03 * r + 5e-4) < cfg.shape_fraction * len(res):
        return None
    R = _upright_frame(c, cam)
    lo, hi = _bounds(p - c[:, None], R)  # the box spans the sphere and whatever sticks out of it (a stem)
    lo, hi = np.minimum(lo, -r), np.maximum(hi, r)
    return _Fit("sphere", R, c + R @ ((lo + hi) / 2), hi - lo, radius=r, axis_point=c)


def _upright_frame(centre: np.ndarray, cam: np.ndarray) -> np.ndarray:
    """Rotation with z up and x along the horizontal line of sight from the camera to ``centre``."""
    vx, vy, _ = (centre - cam).tolist()
    n = math.hypot(vx, vy)
    x0, x1 = (vx / n, vy / n) if n > 1e-9 else (1.0, 0.0)
    return np.array([[x0, -x1, 0.0], [x1, x0, 0.0], [0.0, 0.0, 1.0]])


def _arc_deg(normals: np.ndarray, axis: np.ndarray) -> float:
    """Angular span (degrees) of the planar ``normals`` (3, N) around ``axis`` (assumes a span
    below 360°): between the 2nd and 98th percentiles of their angles from their circular mean
    direction."""
    B = _basis_rows(axis)
    x, y = B[1:] @ normals
    rho = np.sqrt(x * x + y * y)
    mean = math.atan2(float((y / rho).sum()), float((x / rho).sum()))
    cm, sm = math.cos(mean), math.sin(mean)
    d = np.arctan2(y * cm - x * sm, x * cm + y * sm)  # the angles from the mean, in (-π, π]
    hi, lo = _percentiles(d, (98.0, 2.0))
    return math.degrees(hi - lo)


def _percentiles(a: np.ndarray, q: tuple[float, ...]) -> list[float]:
    """Percentiles ``q`` (0..100) of the 1-D ``a``, linear between the nearest ranks (numpy's
    default method), from one partial sort."""
    n = len(a)
    pos = [p / 100 * (n - 1) for p in q]
    ranks = sorted({min(math.floor(x) + d, n - 1) for x in pos for d in (0, 1)})
    part = np.partition(a, ranks)
    out = []
    for x in pos:
        i = math.floor(x)
        lo, hi = float(part[i]), float(part[min(i + 1, n - 1)])
        out.append(lo + (hi - lo) * (x - i))
    return out


def _bounds(p: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(3,) minima and maxima of the planar points ``p`` (3, N) along the columns of ``R``."""
    q = R.T @ p
    return q.min(axis=1), q.max(axis=1)


def _cols(a: np.ndarray, m: np.ndarray) -> np.ndarray:
    """The columns of ``a`` (k, N) where the boolean ``m`` (N,): ``a[:, m]``, several times faster."""
    return a.take(np.flatnonzero(m), axis=1)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (``np.cross`` spends ~20 µs per call on axis handling)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _cross_planes(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross products along the first axis (of length 3) of two planar arrays of the same shape."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), np.result_type(a, b))
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


def _row_norms(d: np.ndarray) -> np.ndarray:
    """Euclidean lengths of the rows of ``d`` (N, k): ``np.linalg.norm(d, axis=1)``, a few times faster."""
    return np.sqrt(np.einsum("ij,ij->i", d, d))


def _norm(v: np.ndarray) -> float:
    """Euclidean length of a 1-D vector."""
    return math.sqrt(float(v @ v))


def _perp_basis(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing the unit ``a`` to a right-handed orthonormal basis."""
    B = _basis_rows(a)
    return B[1], B[2]


def _basis_rows(a: np.ndarray) -> np.ndarray:
    """(3, 3) rows ``a``, ``b1``, ``b2``: the unit ``a`` completed to a right-handed orthonormal
    basis (``b1 = a × x̂`` normalised, or ``a × ŷ`` when ``a`` is near x̂; ``b2 = a × b1``), in
    plain floats (numpy spends microseconds on each operation on a 3-vector)."""
    a0, a1, a2 = a.tolist()
    if abs(a0) < 0.9:
        n = math.sqrt(a2 * a2 + a1 * a1)
        c0, c1, c2 = 0.0, a2 / n, -a1 / n
    else:
        n = math.sqrt(a2 * a2 + a0 * a0)
        c0, c1, c2 = -a2 / n, 0.0, a0 / n
    return np.array([[a0, a1, a2], [c0, c1, c2], [a1 * c2 - a2 * c1, a2 * c0 - a0 * c2, a0 * c1 - a1 * c0]])


def _fit_box(
    p: np.ndarray,
    pn: np.ndarray,
    nn: np.ndarray,
    E: np.ndarray,
    D: np.ndarray,
    on_axis: np.ndarray,
    cam: np.ndarray,
    cfg: VisionConfig,
) -> _Fit:
    """Box from its faces: axes from the mean face normals (several parallel faces, as in a tray,
    pool), each outer face (the outermost plane along its axis, at the extreme of the points)
    fixing one side exactly; other sides from the extreme points. All points planar: ``p``
    (3, N) the object's, ``pn`` (3, M) those with normals ``nn`` (3, M); ``D`` (3, M): the
    normals' components along the candidate axes ``E``, ``on_axis`` where they are within
    ``face_angle_deg`` of them."""
    masks, keys = [], []  # the faces: (axis, sign), pixels
    for k in range(3):
        for sign, m in ((-1, on_axis[k] & (D[k] < 0)), (1, on_axis[k] & (D[k] > 0))):
            if np.count_nonzero(m) >= cfg.min_face_pixels:
                masks.append(m)
                keys.append((k, sign))
    if not masks:
        return _fit_generic(p, np.ones(p.shape[1]), cam)
    F = np.array(masks)
    sums = F.astype(float) @ nn.T  # (faces, 3): sums of each face's normals
    counts = np.count_nonzero(F, axis=1).tolist()
    if len({k for k, _ in keys}) >= 2:
        M = np.zeros((3, 3))
        for (k, sign), s, cnt in zip(keys, sums, counts, strict=True):
            M[:, k] += cnt * sign * (s / _norm(s))
        U, _, Vt = np.linalg.svd(M)
        R = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    else:
        (k, sign), s = keys[0], sums[0]
        R = _single_face_axes(p, sign * (s / _norm(s)), k)
    lo, hi = _bounds(p, R)
    Q = R.T @ pn
    for (k, sign), m in zip(keys, masks, strict=True):
        off_all = sign * Q[k][m]
        outer = off_all[off_all >= off_all.max() - 2e-3]  # the outermost of parallel faces
        off = sign * float(_median(outer))
        tol = max(3e-3, 0.03 * (hi[k] - lo[k]))
        if sign > 0 and hi[k] - off <= tol:
            hi[k] = off
        elif sign < 0 and off - lo[k] <= tol:
            lo[k] = off
    centre = R @ ((lo + hi) / 2)
    R2, ext = _convention(R, hi - lo, centre, cam)
    return _Fit("box", R2, centre, ext)


def _single_face_axes(p: np.ndarray, a: np.ndarray, k: int) -> np.ndarray:
    """Axes of a box of which one face (normal ``a``, box axis ``k``) is visible: the in-plane
    axes are the sides of the minimum-area rectangle around the planar points ``p`` (3, N) in
    that plane."""
    b1, b2 = _perp_basis(a)
    scale = 1000.0  # minAreaRect works in float32; millimetres keep the precision
    uv = np.ascontiguousarray((np.vstack([b1, b2]) @ p * scale).T, dtype=np.float32)
    (_, _), (_, _), ang = cv2.minAreaRect(uv)
    t = math.radians(ang)
    e1 = math.cos(t) * b1 + math.sin(t) * b2
    e2 = _cross(a, e1)
    R = np.zeros((3, 3))
    R[:, k] = a
    R[:, (k + 1) % 3] = e1
    R[:, (k + 2) % 3] = e2
    return R


@functools.lru_cache(maxsize=1024)
def _ransac_samples(n: int, iterations: int) -> np.ndarray:
    """(3, iterations) indices of the point triples :func:`_ransac_circle` tries among ``n``
    points: fixed (seed 0) for each ``n``, drawn once (seeding a generator costs tens of µs)."""
    rng = np.random.default_rng(0)
    idx = np.stack([rng.integers(0, n, iterations) for _ in range(3)])
    idx.flags.writeable = False
    return idx


def _ransac_circle(
    uv: np.ndarray, tol: float, iterations: int = 100, max_radius: float = 0.5, votes: int = 300
) -> np.ndarray:
    """Inlier mask of the circle (through 3 of the 2-D points ``uv``) that most points lie on
    within ``tol`` (counted on an even subset of ``votes`` points): the body of a bottle rather
    than its neck, a mug rather than its handle. Deterministic (fixed seed)."""
    A, B, C = uv.take(_ransac_samples(len(uv), iterations), axis=0)
    sub = uv[:: max(1, len(uv) // votes)]
    d = 2 * (A[:, 0] * (B[:, 1] - C[:, 1]) + B[:, 0] * (C[:, 1] - A[:, 1]) + C[:, 0] * (A[:, 1] - B[:, 1]))
    a2, b2, c2 = (A**2).sum(1), (B**2).sum(1), (C**2).sum(1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ux = (a2 * (B[:, 1] - C[:, 1]) + b2 * (C[:, 1] - A[:, 1]) + c2 * (A[:, 1] - B[:, 1])) / d
        uy = (a2 * (C[:, 0] - B[:, 0]) + b2 * (A[:, 0] - C[:, 0]) + c2 * (B[:, 0] - A[:, 0])) / d
    centre = np.stack([ux, uy], axis=1)
    r = np.linalg.norm(A - centre, axis=1)
    ok = np.isfinite(r) & (r < max_radius) & (r > 0)
    if not ok.any():
        return np.zeros(len(uv), bool)
    centre, r = centre[ok], r[ok]
    # |‖s - c‖ - r| < tol  ⇔  lo < ‖s - c‖² < hi, lo = max(r - tol, 0)², hi = (r + tol)²  ⇔
    # |‖s - c‖² - m| / h < 1, m = (lo + hi) / 2, h = (hi - lo) / 2; with ‖s - c‖² = ‖c‖² - 2 c·s + ‖s‖²,
    # all of it from one matrix product
    lo, hi = np.maximum(r - tol, 0.0) ** 2, (r + tol) ** 2
    k = 2.0 / (hi - lo)
    lhs = np.column_stack([centre * k[:, None], ((centre**2).sum(axis=1) - (lo + hi) / 2) * k, k])
    e = lhs @ np.vstack([-2.0 * sub.T, np.ones(len(sub)), (sub**2).sum(axis=1)])
    np.abs(e, out=e)  # in place: a second array this size would cost more than the product
    best = int(np.argmax(np.count_nonzero(e < 1.0, axis=1)))
    return np.abs(_row_norms(uv - centre[best]) - r[best]) < tol


def _circle_fit(uv: np.ndarray) -> tuple[np.ndarray, float] | None:
    """Algebraic (Kåsa) least-squares circle through the 2-D points ``uv`` (N, 2): centre (2,),
    radius; ``None`` for collinear points. Like :func:`_fit_sphere`'s, about the mean point
    through the normal equations."""
    m = np.ones(len(uv)) @ uv / len(uv)
    q = uv - m
    A = np.column_stack([2 * q, np.ones(len(q))])
    try:
        sol = np.linalg.solve(A.T @ A, A.T @ np.einsum("ij,ij->i", q, q))
    except np.linalg.LinAlgError:
        return None
    return m + sol[:2], float(math.sqrt(max(sol[2] + sol[0] ** 2 + sol[1] ** 2, 0.0)))


def _axial_radial(pts: np.ndarray, a: np.ndarray, o: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Coordinates of the planar points ``pts`` (3, N) about the axis through ``o`` along the unit
    ``a``: (3, N) rows = along ``a`` and along the two :func:`_perp_basis` vectors of ``a``; the
    radial distances (N,); and that basis (3, 3), rows ``a``, ``b1``, ``b2``."""
    B = _basis_rows(a)
    q = B @ pts
    q -= (B @ o)[:, None]
    return q, np.sqrt(q[1] * q[1] + q[2] * q[2]), B


def _gauss_newton_cylinder(
    pts: np.ndarray, a: np.ndarray, o: np.ndarray, r: float, iterations: int = 8
) -> tuple[np.ndarray, np.ndarray, float]:
    """Refine a cylinder (axis direction ``a``, axis point ``o``, radius ``r``) to the planar
    points ``pts`` (3, N) by Gauss-Newton on the radial residuals ``|d - (d·a) a| - r``,
    ``d = p - o`` (analytic Jacobian in the tilt of ``a``, the shift of ``o`` across the axis,
    and ``r``)."""
    K = np.empty((5, pts.shape[1]))  # minus the Jacobian's transpose
    K[4] = 1.0
    for _ in range(iterations):
        q, lw, B = _axial_radial(pts, a, o)
        np.multiply(q[1:], 1.0 / np.maximum(lw, 1e-12), out=K[2:4])  # the unit radial direction along b1, b2
        np.multiply(q[0], K[2:4], out=K[0:2])
        # normal equations (5×5, a hair of damping for a short cylinder's weak tilt): ~4x cheaper than lstsq
        JtJ = K @ K.T
        JtJ.flat[::6] += 1e-12 * JtJ.trace() + 1e-18
        s0, s1, s2, s3, s4 = np.linalg.solve(JtJ, K @ (lw - r)).tolist()
        (a0, a1, a2), (o0, o1, o2), (c0, c1, c2), (d0, d1, d2) = a.tolist(), o.tolist(), *B[1:].tolist()
        a0, a1, a2 = a0 + s0 * c0 + s1 * d0, a1 + s0 * c1 + s1 * d1, a2 + s0 * c2 + s1 * d2
        n = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        a = np.array([a0 / n, a1 / n, a2 / n])
        o = np.array([o0 + s2 * c0 + s3 * d0, o1 + s2 * c1 + s3 * d1, o2 + s2 * c2 + s3 * d2])
        r = r + s4
        if max(abs(s0), abs(s1), abs(s2), abs(s3), abs(s4)) < 1e-8:
            break
    return a, o, r


def _fit_cylinder(p, side_pts, a0, cap_pts, cap_n, cam, cfg) -> _Fit | None:
    """Cylinder from its side points: RANSAC circle in the plane across ``a0``, then two rounds of
    Gauss-Newton (axis, radius) and trimming of points off the surface (handles, spouts).
    ``None`` when the result is not a cylinder. All points planar (3, N): ``p`` the object's,
    ``side_pts`` on its side, ``cap_pts`` on its caps with normals ``cap_n``."""
    a = a0 / _norm(a0)
    B = _basis_rows(a)
    pts = np.ascontiguousarray(side_pts[:, :: max(1, side_pts.shape[1] // cfg.max_fit_points)])
    uv = (B[1:] @ pts).T
    inl = np.flatnonzero(_ransac_circle(uv, cfg.fit_tolerance))
    if len(inl) < 3 * cfg.min_face_pixels:
        return None
    pts = pts.take(inl, axis=1)
    circle = _circle_fit(uv.take(inl, axis=0))
    if circle is None:
        return None
    (c0, c1), r = circle[0].tolist(), circle[1]
    o = c0 * B[1] + c1 * B[2]
    for _ in range(2):
        a, o, r = _gauss_newton_cylinder(pts, a, o, r)
        res = np.abs(_axial_radial(pts, a, o)[1] - r)
        pts = _cols(pts, res <= max(3.0 * 1.4826 * _median(res), 1e-3))
        if pts.shape[1] < 3 * cfg.min_face_pixels:
            return None
    a, o, r = _gauss_newton_cylinder(pts, a, o, r)
    if not (r > 0 and np.isfinite(r)) or _median(np.abs(_axial_radial(pts, a, o)[1] - r)) > 0.05 * r + 1e-3:
        return None
    if a[2] < 0:  # signed up
        a = -a
    q, dist, B = _axial_radial(p, a, o)
    spread = np.ptp(B[1:] @ side_pts, axis=1).max()
    if r > spread:  # a flat or nearly flat surface fitted by a huge circle
        return None
    t = q[0]
    lo, hi = float(t.min()), float(t.max())
    tol = max(3e-3, 0.03 * (hi - lo))
    s = a @ cap_n
    for sign, m in ((-1, s < 0), (1, s > 0)):  # a cap at the end of the visible points fixes that end
        if np.count_nonzero(m) >= cfg.min_face_pixels:
            tc = float(np.mean(a @ (_cols(cap_pts, m) - o[:, None])))
            if sign > 0 and hi - tc <= tol:
                hi = tc
            elif sign < 0 and tc - lo <= tol:
                lo = tc
    # the round axes: toward what sticks out of the cylinder (a handle, a spout), else toward
    # world up (axis lying) or along the camera's horizontal line of sight (axis standing)
    x, y = q[1], q[2]  # radial offsets along b1, b2
    out = np.flatnonzero(dist > r + max(5e-3, 0.1 * r))
    if len(out) >= cfg.min_face_pixels:
        xo, yo, wo = x.take(out), y.take(out), dist.take(out) - r
        M = np.array([[wo @ (xo * xo), wo @ (xo * yo)], [wo @ (xo * yo), wo @ (yo * yo)]])
        e = np.linalg.eigh(M)[1][:, 1]
        e = e if e[0] * xo.sum() + e[1] * yo.sum() >= 0 else -e
        u = e[0] * B[1] + e[1] * B[2]
    else:
        u = (o + a * (lo + hi) / 2 - cam) if abs(a[2]) > math.sqrt(0.5) else UP.copy()
        u = u - (u @ a) * a
    u /= _norm(u)
    v = _cross(a, u)
    alpha, beta = float(u @ B[1]), float(u @ B[2])  # u = α b1 + β b2, v = a × u = α b2 - β b1
    qu, qv = alpha * x + beta * y, alpha * y - beta * x
    lo_u, hi_u = min(float(qu.min()), -r), max(float(qu.max()), r)
    lo_v, hi_v = min(float(qv.min()), -r), max(float(qv.max()), r)
    centre = o + a * (lo + hi) / 2 + u * (lo_u + hi_u) / 2 + v * (lo_v + hi_v) / 2
    R = np.column_stack([a, u, v])
    R2, ext2 = _convention(R, np.array([hi - lo, hi_u - lo_u, hi_v - lo_v]), centre, cam)
    axis = int(np.argmax(np.abs(R2.T @ a)))
    return _Fit("cylinder", R2, centre, ext2, radius=r, axis=axis, axis_point=o)


def _fit_generic(p: np.ndarray, area: np.ndarray, cam: np.ndarray) -> _Fit:
    """Principal axes of the area-weighted planar points ``p`` (3, N); centre of their bounding
    box in those axes."""
    w = area / area.sum()
    d = p - (p @ w)[:, None]
    E = np.linalg.eigh((d * w) @ d.T)[1]
    lo, hi = _bounds(p, E)
    centre = E @ ((lo + hi) / 2)
    R, ext = _convention(E, hi - lo, centre, cam)
    return _Fit("generic", R, centre, ext)


def _convention(R: np.ndarray, ext: np.ndarray, centre: np.ndarray, cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reorder and sign axes: z = the axis closest to up (signed up), x = the longer of the other
    two (signed away from the camera), y = z × x. Returns (rotation, extent in the new order)."""
    kz = int(np.argmax(np.abs(R[2])))  # R.T @ UP
    z = R[:, kz] * (1.0 if R[2, kz] >= 0 else -1.0)
    others = [k for k in range(3) if k != kz]
    others.sort(key=lambda k: -ext[k])
    kx, ky = others
    x = R[:, kx]
    view = centre - cam
    x = x if x @ view >= 0 else -x
    y = _cross(z, x)
    return np.column_stack([x, y, z]), np.array([ext[kx], ext[ky], ext[kz]])


# ----------------------------------------------------------------------------------------------
# part frames


def _parts(
    aff: np.ndarray,
    mask: np.ndarray,
    origin: tuple[int, int],
    pm: _PointMap,
    fit: _Fit,
    cam: np.ndarray,
    labels: LabelTable,
    cfg: VisionConfig,
) -> tuple[PartFrame, ...]:
    """Part frames for the connected affordance regions of one object: ``mask`` its valid pixels
    in its bounding box (whose first pixel is the crop's (row, column) ``origin``), ``aff`` the
    affordance ids there (non-negative)."""
    found: list[PartFrame] = []
    bw = aff.shape[1]
    aff_counts = np.bincount(aff[mask])
    for aid in np.flatnonzero(aff_counts[1:] >= cfg.min_part_pixels).tolist():
        aid += 1
        img = (aff == aid) & mask
        # (connectedComponentsWithStats spends several times as long on its centroids)
        ncomp, comp = cv2.connectedComponents(img.view(np.uint8), connectivity=8)
        # one component: all of the class's pixels
        sizes = [0, int(aff_counts[aid])] if ncomp == 2 else np.bincount(comp.ravel()).tolist()
        name = labels.affordance_name(int(aid))
        for j in range(1, ncomp):
            n = sizes[j]
            if n >= cfg.min_part_pixels:
                loc = np.flatnonzero(img if ncomp == 2 else comp == j)  # raster order
                loc = loc[:: max(1, n // cfg.max_object_points)]  # an even subset of large regions
                r, c = np.divmod(loc, bw)
                g = pm.world(r + origin[0], c + origin[1])
                found.append(_part_frame(name, g, n, fit, cam, cfg))
    found.sort(key=lambda f: -f.pixel_count)
    kept = found[: cfg.max_parts_per_object]
    kept.sort(key=lambda f: (f.affordance, -f.pixel_count))
    return tuple(kept)


def _part_frame(name: str, g: np.ndarray, pixels: int, fit: _Fit, cam: np.ndarray, cfg: VisionConfig) -> PartFrame:
    """Frame of one affordance region of an object: ``g`` (3, N) its planar world points,
    ``pixels`` its size."""
    R = fit.R
    lo, hi = _bounds(g, R)
    centre = R @ ((lo + hi) / 2)
    ext = hi - lo
    if fit.shape == "cylinder":
        a, o = R[:, fit.axis], fit.axis_point
        q, radial, _ = _axial_radial(g, a, o)
        on_side = np.abs(radial - fit.radius) < 0.1 * fit.radius + 1e-3
        if 2 * np.count_nonzero(on_side) > g.shape[1] or (name == "contain" and a[2] > 0.7):
            # a band of the round body: on the axis, as wide as the body (its far side is hidden)
            t0, t1 = float(q[0].min()), float(q[0].max())
            centre = o + a * (t0 + t1) / 2
            ext = np.full(3, 2 * fit.radius)
            ext[fit.axis] = t1 - t0
    elif fit.shape == "sphere":
        d = g - fit.axis_point[:, None]
        on_body = np.abs(np.sqrt(np.einsum("in,in->n", d, d)) - fit.radius) < 0.1 * fit.radius + 1e-3
        if 2 * np.count_nonzero(on_body) > g.shape[1]:
            centre, ext = fit.axis_point, np.full(3, 2 * fit.radius)  # the round body itself
    if name in ("contain", "support"):
        centre = centre.copy()
        centre[2] = float(g[2].max())  # up to the rim / surface
        rot = _frame_from(-UP, R[:, 0])
    elif name in ("grasp", "w-grasp"):
        flat = fit.extent[2] < cfg.flat_height
        rot = _frame_from(-UP, R[:, 1]) if flat else _side_grasp(centre, fit, cam)
    else:
        rot = R.copy()
    return PartFrame(affordance=name, position=centre, rotation=rot, extent=ext, pixel_count=pixels)


def _side_grasp(centre: np.ndarray, fit: _Fit, cam: np.ndarray) -> np.ndarray:
    """Side-grasp frame: approach horizontal from the camera toward ``centre`` (snapped to a box's
    horizontal face normal), closing horizontal, z up. In plain floats (see :func:`_basis_rows`)."""
    vx, vy, _ = (centre - cam).tolist()
    if math.hypot(vx, vy) < 1e-6:
        vx, vy = float(fit.R[0, 0]), float(fit.R[1, 0])
    n = math.hypot(vx, vy)
    ax, ay = vx / n, vy / n
    if fit.shape == "box":
        (r00, r01, _), (r10, r11, _) = fit.R[:2].tolist()
        bx, by = (r00, r10) if abs(r00 * ax + r10 * ay) >= abs(r01 * ax + r11 * ay) else (r01, r11)
        nb = math.hypot(bx, by)  # the horizontal part of the face normal closest to the approach
        if nb > 0.5:
            sign = math.copysign(1.0, bx * ax + by * ay)
            ax, ay = bx / nb * sign, by / nb * sign
    return _frame_from(np.array([ax, ay, 0.0]), np.array([-ay, ax, 0.0]))


def _frame_from(x: np.ndarray, y_hint: np.ndarray) -> np.ndarray:
    """Right-handed rotation with x along ``x`` and y along ``y_hint`` made perpendicular to it
    (in plain floats, see :func:`_basis_rows`)."""
    x0, x1, x2 = x.tolist()
    n = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    x0, x1, x2 = x0 / n, x1 / n, x2 / n
    h0, h1, h2 = y_hint.tolist()
    d = h0 * x0 + h1 * x1 + h2 * x2
    y0, y1, y2 = h0 - d * x0, h1 - d * x1, h2 - d * x2
    n = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    if n < 1e-6:
        (y0, y1, y2), n = _basis_rows(np.array([x0, x1, x2]))[1].tolist(), 1.0
    y0, y1, y2 = y0 / n, y1 / n, y2 / n
    z0, z1, z2 = x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0
    return np.array([[x0, y0, z0], [x1, y1, z1], [x2, y2, z2]])
