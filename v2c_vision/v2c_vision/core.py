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


def _normals_at(
    P: np.ndarray, ok: np.ndarray, inst: np.ndarray, rr: np.ndarray, cc: np.ndarray, cfg: VisionConfig, step: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (camera frame, toward the camera) of the point map ``P`` (H, W, 3) at pixels
    (``rr``, ``cc``), and where they are valid.

    A normal is taken from the right/down and from the left/up neighbours ``step`` pixels away
    (same instance, no depth jump); it is kept where both exist and agree within
    ``normal_agreement_deg``.
    """
    h, w = ok.shape
    inside = (rr >= step) & (rr < h - step) & (cc >= step) & (cc < w - step)
    if h <= 2 * step or w <= 2 * step:
        return np.zeros((len(rr), 3)), np.zeros(len(rr), bool)
    # gathers through flat indices: one index array is much cheaper than a (row, column) pair
    Pf, okf, instf = P.reshape(-1, 3), ok.ravel(), inst.ravel()
    lin = np.clip(rr, step, h - 1 - step) * w + np.clip(cc, step, w - 1 - step)
    pc = Pf.take(lin, axis=0)
    zc, ic = pc[:, 2], instf.take(lin)
    tol = cfg.depth_jump + 0.02 * zc
    good = inside & okf.take(lin)
    nb = []
    for off in (step, step * w, -step, -step * w):  # right, down, left, up
        ln = lin + off
        q = Pf.take(ln, axis=0)
        good &= okf.take(ln) & (instf.take(ln) == ic) & (np.abs(q[:, 2] - zc) < tol)
        nb.append(q - pc)
    n1 = _cross_rows(nb[0], nb[1])  # right × down: away from the camera
    n2 = _cross_rows(nb[2], nb[3])  # left × up: the same orientation
    l1 = np.sqrt(np.einsum("ij,ij->i", n1, n1))
    l2 = np.sqrt(np.einsum("ij,ij->i", n2, n2))
    good &= (l1 > 0) & (l2 > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        good &= np.einsum("ij,ij->i", n1, n2) > math.cos(math.radians(cfg.normal_agreement_deg)) * l1 * l2
        s = n1 / l1[:, None] + n2 / l2[:, None]
        s /= np.sqrt(np.einsum("ij,ij->i", s, s))[:, None]
    return np.where(good[:, None], -s, 0.0), good


def _outline_visibility(
    inst: np.ndarray, z: np.ndarray, ok: np.ndarray, cfg: VisionConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Per instance id: (outline pixel count, occluded outline pixel count), as bincount arrays.

    An outline pixel of an instance has a 4-neighbour of another label (or the image border); it
    is occluded when that neighbour is the border or a surface nearer by ``occlusion_margin``.
    """
    h, w = inst.shape
    zz = np.where(ok, z, np.inf)
    n_ids = int(inst.max()) + 1
    outline = np.zeros((h, w), bool)
    occluded = np.zeros((h, w), bool)
    pad_i = np.pad(inst, 1, constant_values=-1)
    pad_z = np.pad(zz, 1, constant_values=-np.inf)
    for dr, dc in ((0, 1), (0, -1), (1, 0), (-1, 0)):
        ni = pad_i[1 + dr : 1 + dr + h, 1 + dc : 1 + dc + w]
        nz = pad_z[1 + dr : 1 + dr + h, 1 + dc : 1 + dc + w]
        diff = ni != inst
        outline |= diff
        occluded |= diff & (nz < zz - cfg.occlusion_margin)
    sel = inst > 0
    lab = inst[sel]
    total = np.bincount(lab, weights=outline[sel], minlength=n_ids)
    occ = np.bincount(lab, weights=occluded[sel], minlength=n_ids)
    return total, occ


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
    inst = instance.astype(np.int64, copy=False)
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
    ic = np.ascontiguousarray(inst[crop])  # flat views of it in _normals_at
    ac = np.asarray(affordance)[crop]
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(z) & (z >= cfg.min_depth) & (z <= cfg.max_depth)
    zs = np.where(ok, z, 0.0).astype(np.float32)
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    us = ((np.arange(c0, c1, dtype=np.float32) - cx) / fx)[None, :]
    vs = ((np.arange(r0, r1, dtype=np.float32) - cy) / fy)[:, None]
    P = np.empty((*z.shape, 3), np.float32)
    P[..., 0] = us * zs
    P[..., 1] = vs * zs
    P[..., 2] = zs
    # the crop keeps a margin of unlabelled pixels except where it meets the image border, so the
    # border padding in _outline_visibility touches labelled pixels only at the real border
    outline_total, outline_occ = _outline_visibility(ic, zs, ok, cfg)

    lab = np.where(ok, ic, 0).ravel()
    counts = np.bincount(lab)
    R_wc, t_wc = T[:3, :3], T[:3, 3]
    Rt_wc = np.ascontiguousarray(R_wc.T)  # (N,3) @ a transposed view is slow with threaded BLAS
    cam = t_wc
    rgb_c = None if rgb is None else np.asarray(rgb)[crop]
    w_crop = z.shape[1]
    out: list[DetectedObject] = []
    for oid in np.flatnonzero(counts[1:] >= cfg.min_pixels).tolist():
        oid += 1
        cnt = int(counts[oid])
        if oid not in labels.instances or labels.instances[oid] in cfg.ignore_names:
            continue
        fi = np.flatnonzero(lab == oid)
        rr_all, cc_all = fi // w_crop, fi % w_crop
        fi = fi[:: max(1, cnt // cfg.max_object_points)]  # geometry from an even subset of large objects
        rr, cc = fi // w_crop, fi % w_crop
        pc = P.reshape(-1, 3).take(fi, axis=0).astype(float)
        pw = pc @ Rt_wc + t_wc
        keep = _inliers(pw, cfg)
        if keep.sum() < cfg.min_pixels:
            continue
        rng = np.linalg.norm(pc, axis=1)
        for step in cfg.normal_steps:  # a wider baseline when noisy depth defeats the shape fits
            nc, hn = _normals_at(P, ok, ic, rr, cc, cfg, step)
            # pixel footprint area: z² cos(alpha) / (fx fy cos(theta))
            cos_t = np.where(hn, np.abs(np.einsum("ij,ij->i", nc, pc)) / rng, np.nan)
            fill = np.nanmedian(cos_t) if hn.any() else 1.0
            cos_t = np.clip(np.where(hn, cos_t, fill), 0.25, 1.0)
            area = pc[:, 2] ** 2 * (pc[:, 2] / rng) / (fx * fy * cos_t)
            fit = _fit_object(pw[keep], (nc @ Rt_wc)[keep], hn[keep], area[keep], cam, cfg)
            if fit.shape != "generic":
                break
        color = (0.5, 0.5, 0.5)
        if rgb_c is not None and rgb_c.ndim == 3 and rgb_c.shape[2] >= 3:
            color = tuple(float(x) for x in rgb_c[rr, cc, :3].mean(axis=0) / 255.0)
        tot = outline_total[oid]
        vis = 1.0 - float(outline_occ[oid] / tot) if tot > 0 else 1.0
        points = _PointLookup(P, rr_all, cc_all, Rt_wc, t_wc)
        parts = _parts(ac[rr_all, cc_all], points, fit, cam, labels, cfg)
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
    """Points within ``outlier_factor`` times the median distance (plus 1 cm) of the median point."""
    e = p - np.median(np.ascontiguousarray(p.T), axis=1)  # the median along rows of p.T: much faster
    d = np.sqrt(np.einsum("ij,ij->i", e, e))
    return d <= cfg.outlier_factor * np.median(d) + 0.01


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
    p: np.ndarray, n: np.ndarray, hn: np.ndarray, area: np.ndarray, cam: np.ndarray, cfg: VisionConfig
) -> _Fit:
    """Fit a box, a cylinder, a sphere or (else) principal axes to an object's world points ``p``
    with normals ``n`` (valid where ``hn``) and pixel areas ``area``."""
    nn, pn, wn = n[hn], p[hn], area[hn]
    cos_f = math.cos(math.radians(cfg.face_angle_deg))
    sin_f = math.sin(math.radians(cfg.face_angle_deg))
    if len(nn) >= 3 * cfg.min_face_pixels:
        S = np.einsum("ij,ik->jk", nn * wn[:, None], nn)
        E = np.linalg.eigh(S)[1]
        wsum = wn.sum()
        R0 = _box_axes(nn, wn, [*E.T, UP], cfg)
        align = np.abs(nn @ R0)
        if wn[align.max(axis=1) > cos_f].sum() >= cfg.shape_fraction * wsum:
            return _fit_box(p, pn, nn, R0, align > cos_f, cam, cfg)
        best = None
        for a in (*E.T, UP):
            al = np.abs(nn @ a)
            side, cap = al < sin_f, al > cos_f
            frac = wn[side | cap].sum() / wsum
            if frac < cfg.shape_fraction or side.sum() < 3 * cfg.min_face_pixels:
                continue
            arc = _arc_deg(nn[side], a)
            if arc >= cfg.cylinder_min_arc_deg and (best is None or frac > best[0]):
                best = (frac, a, side, cap)
        if best is not None:
            fit = _fit_cylinder(p, pn[best[2]], best[1], pn[best[3]], nn[best[3]], cam, cfg)
            if fit is not None:
                return fit
    return _fit_sphere(p, cam, cfg) or _fit_generic(p, area, cam)


def _box_axes(nn: np.ndarray, wn: np.ndarray, candidates: list[np.ndarray], cfg: VisionConfig) -> np.ndarray:
    """Box axes from normals: the candidate direction with the most face area (refined to its
    cluster's mean normal), then the in-plane axes from the normals perpendicular to it
    (4-fold circular mean, so faces 90° apart agree). Columns: that axis and two perpendiculars
    (arbitrary when no perpendicular face is seen)."""
    cos_f = math.cos(math.radians(cfg.face_angle_deg))
    sin_f = math.sin(math.radians(cfg.face_angle_deg))
    a = max(candidates, key=lambda c: wn[np.abs(nn @ c) > cos_f].sum())
    for _ in range(2):
        d = nn @ a
        m = np.abs(d) > cos_f
        if not m.any():
            break
        a = (np.sign(d[m]) * wn[m]) @ nn[m]
        a /= _norm(a)
    b1, b2 = _perp_basis(a)
    perp = np.abs(nn @ a) < sin_f
    if perp.sum() >= cfg.min_face_pixels:
        theta = np.arctan2(nn[perp] @ b2, nn[perp] @ b1)
        phi = np.angle(np.sum(wn[perp] * np.exp(4j * theta))) / 4
        b1, b2 = math.cos(phi) * b1 + math.sin(phi) * b2, -math.sin(phi) * b1 + math.cos(phi) * b2
    return np.column_stack([a, b1, b2])


def _fit_sphere(p: np.ndarray, cam: np.ndarray, cfg: VisionConfig) -> _Fit | None:
    """Least-squares sphere through the points (trimming points off it, e.g. a stem or a foot);
    ``None`` unless most points lie on it. The box spans the sphere and the points off it."""
    if len(p) < 3 * cfg.min_face_pixels:
        return None
    pts = p
    for _ in range(2):
        A = np.column_stack([2 * pts, np.ones(len(pts))])
        sol = np.linalg.lstsq(A, (pts**2).sum(axis=1), rcond=None)[0]
        c = sol[:3]
        r = math.sqrt(max(sol[3] + c @ c, 0.0))
        res = np.abs(np.linalg.norm(pts - c, axis=1) - r)
        keep = res <= max(3.0 * 1.4826 * np.median(res), 1e-3)
        if keep.sum() < 3 * cfg.min_face_pixels:
            return None
        pts = pts[keep]
    if not 0 < r < 1.0 or np.mean(res <= 0.03 * r + 5e-4) < cfg.shape_fraction:
        return None
    R = _upright_frame(c, cam)
    lo, hi = _bounds(p - c, R)  # the box spans the sphere and whatever sticks out of it (a stem)
    lo, hi = np.minimum(lo, -r), np.maximum(hi, r)
    return _Fit("sphere", R, c + R @ ((lo + hi) / 2), hi - lo, radius=r, axis_point=c)


def _upright_frame(centre: np.ndarray, cam: np.ndarray) -> np.ndarray:
    """Rotation with z up and x along the horizontal line of sight from the camera to ``centre``."""
    view = centre - cam
    x = view - (view @ UP) * UP
    x = x / _norm(x) if _norm(x) > 1e-9 else np.array([1.0, 0.0, 0.0])
    return np.column_stack([x, _cross(UP, x), UP])


def _arc_deg(normals: np.ndarray, axis: np.ndarray) -> float:
    """Angular span (degrees) of ``normals`` around ``axis`` (assumes a span below 360°)."""
    b1, b2 = _perp_basis(axis)
    ang = np.arctan2(normals @ b2, normals @ b1)
    mean = math.atan2(np.sin(ang).mean(), np.cos(ang).mean())
    d = np.remainder(ang - mean + math.pi, 2 * math.pi) - math.pi
    return float(np.degrees(np.subtract(*np.percentile(d, [98, 2]))))


def _bounds(p: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(3,) minima and maxima of the points ``p`` (N, 3) along the columns of ``R``."""
    q = R.T @ p.T  # (3, N): reducing along rows is several times faster than down the columns of p @ R
    return q.min(axis=1), q.max(axis=1)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (``np.cross`` spends ~20 µs per call on axis handling)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products of two ``(N, 3)`` arrays."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), np.result_type(a, b))
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _norm(v: np.ndarray) -> float:
    """Euclidean length of a 1-D vector."""
    return math.sqrt(float(v @ v))


def _perp_basis(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing ``a`` to a right-handed orthonormal basis."""
    t = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    b1 = _cross(a, t)
    b1 /= _norm(b1)
    return b1, _cross(a, b1)


def _fit_box(p, pn, nn, E, on_axis, cam, cfg) -> _Fit:
    """Box from its faces: axes from the mean face normals (several parallel faces, as in a tray,
    pool), each outer face (the outermost plane along its axis, at the extreme of the points)
    fixing one side exactly; other sides from the extreme points."""
    faces: list[tuple[int, int, np.ndarray, np.ndarray, int]] = []  # axis, sign, points, normal, count
    for k in range(3):
        s = np.sign(nn @ E[:, k])
        for sign in (-1, 1):
            m = on_axis[:, k] & (s == sign)
            if m.sum() >= cfg.min_face_pixels:
                nrm = nn[m].sum(axis=0)
                faces.append((k, sign, pn[m], nrm / _norm(nrm), int(m.sum())))
    axes_seen = {f[0] for f in faces}
    if len(axes_seen) >= 2:
        M = np.zeros((3, 3))
        for k, sign, _pts, nrm, cnt in faces:
            M[:, k] += cnt * sign * nrm
        U, _, Vt = np.linalg.svd(M)
        R = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    elif faces:
        k = faces[0][0]
        a = faces[0][1] * faces[0][3]
        R = _single_face_axes(p, a, k)
    else:
        return _fit_generic(p, np.ones(len(p)), cam)
    lo, hi = _bounds(p, R)
    for k, sign, pts, _nrm, _cnt in faces:
        off_all = sign * (pts @ R[:, k])
        outer = off_all[off_all >= off_all.max() - 2e-3]  # the outermost of parallel faces
        off = sign * float(np.median(outer))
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
    axes are the sides of the minimum-area rectangle around the points in that plane."""
    b1, b2 = _perp_basis(a)
    uv = np.stack([p @ b1, p @ b2], axis=1)
    scale = 1000.0  # minAreaRect works in float32; millimetres keep the precision
    (_, _), (_, _), ang = cv2.minAreaRect((uv * scale).astype(np.float32))
    t = math.radians(ang)
    e1 = math.cos(t) * b1 + math.sin(t) * b2
    e2 = _cross(a, e1)
    R = np.zeros((3, 3))
    R[:, k] = a
    R[:, (k + 1) % 3] = e1
    R[:, (k + 2) % 3] = e2
    return R


def _ransac_circle(
    uv: np.ndarray, tol: float, iterations: int = 100, max_radius: float = 0.5, votes: int = 300
) -> np.ndarray:
    """Inlier mask of the circle (through 3 of the 2-D points ``uv``) that most points lie on
    within ``tol`` (counted on an even subset of ``votes`` points): the body of a bottle rather
    than its neck, a mug rather than its handle. Deterministic (fixed seed)."""
    rng = np.random.default_rng(0)
    A, B, C = (uv[rng.integers(0, len(uv), iterations)] for _ in range(3))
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
    # |‖s - c‖ - r| < tol  ⇔  (r - tol)² < ‖s - c‖² < (r + tol)², with ‖s - c‖² from one product
    d2 = (centre**2).sum(axis=1)[:, None] - 2.0 * centre @ sub.T + (sub**2).sum(axis=1)[None, :]
    near = (d2 > (np.maximum(r - tol, 0.0) ** 2)[:, None]) & (d2 < ((r + tol) ** 2)[:, None])
    best = int(np.argmax(near.sum(axis=1)))
    return np.abs(np.linalg.norm(uv - centre[best], axis=1) - r[best]) < tol


def _circle_fit(uv: np.ndarray) -> tuple[np.ndarray, float]:
    """Algebraic (Kåsa) least-squares circle: centre (2,), radius."""
    A = np.column_stack([2 * uv, np.ones(len(uv))])
    b = (uv**2).sum(axis=1)
    sol = np.linalg.lstsq(A, b, rcond=None)[0]
    return sol[:2], float(math.sqrt(max(sol[2] + sol[0] ** 2 + sol[1] ** 2, 0.0)))


def _cyl_residual(pts: np.ndarray, a: np.ndarray, o: np.ndarray, r: float) -> np.ndarray:
    d = pts - o
    return np.linalg.norm(d - np.outer(d @ a, a), axis=1) - r


def _gauss_newton_cylinder(
    pts: np.ndarray, a: np.ndarray, o: np.ndarray, r: float, iterations: int = 8
) -> tuple[np.ndarray, np.ndarray, float]:
    """Refine a cylinder (axis direction ``a``, axis point ``o``, radius ``r``) to the points by
    Gauss-Newton on the radial residuals ``|d - (d·a) a| - r``, ``d = p - o`` (analytic Jacobian
    in the tilt of ``a``, the shift of ``o`` across the axis, and ``r``)."""
    for _ in range(iterations):
        b1, b2 = _perp_basis(a)
        d = pts - o
        t = d @ a
        w = d - t[:, None] * a
        lw = np.sqrt(np.einsum("ij,ij->i", w, w))
        nh = w / np.maximum(lw, 1e-12)[:, None]
        n1, n2 = nh @ b1, nh @ b2
        J = np.column_stack([-t * n1, -t * n2, -n1, -n2, -np.ones(len(pts))])
        # normal equations (5×5, a hair of damping for a short cylinder's weak tilt): ~4x cheaper than lstsq
        JtJ = J.T @ J
        step = np.linalg.solve(JtJ + (1e-12 * np.trace(JtJ) + 1e-18) * np.eye(5), J.T @ (r - lw))
        a = a + step[0] * b1 + step[1] * b2
        a /= _norm(a)
        o = o + step[2] * b1 + step[3] * b2
        r = r + float(step[4])
        if np.abs(step).max() < 1e-8:
            break
    return a, o, r


def _fit_cylinder(p, side_pts, a0, cap_pts, cap_n, cam, cfg) -> _Fit | None:
    """Cylinder from its side points: RANSAC circle in the plane across ``a0``, then two rounds of
    Gauss-Newton (axis, radius) and trimming of points off the surface (handles, spouts).
    ``None`` when the result is not a cylinder."""
    a = a0 / _norm(a0)
    b1, b2 = _perp_basis(a)
    pts = side_pts[:: max(1, len(side_pts) // cfg.max_fit_points)]
    uv = np.stack([pts @ b1, pts @ b2], axis=1)
    inl = _ransac_circle(uv, cfg.fit_tolerance)
    if inl.sum() < 3 * cfg.min_face_pixels:
        return None
    pts = pts[inl]
    c2, r = _circle_fit(uv[inl])
    o = c2[0] * b1 + c2[1] * b2
    for _ in range(2):
        a, o, r = _gauss_newton_cylinder(pts, a, o, r)
        res = np.abs(_cyl_residual(pts, a, o, r))
        pts = pts[res <= max(3.0 * 1.4826 * np.median(res), 1e-3)]
        if len(pts) < 3 * cfg.min_face_pixels:
            return None
    a, o, r = _gauss_newton_cylinder(pts, a, o, r)
    if not (r > 0 and np.isfinite(r)) or np.median(np.abs(_cyl_residual(pts, a, o, r))) > 0.05 * r + 1e-3:
        return None
    b1, b2 = _perp_basis(a)
    spread = max(np.ptp(side_pts @ b1), np.ptp(side_pts @ b2))
    if r > spread:  # a flat or nearly flat surface fitted by a huge circle
        return None
    if a @ UP < 0:
        a = -a
    t = (p - o) @ a
    lo, hi = float(t.min()), float(t.max())
    tol = max(3e-3, 0.03 * (hi - lo))
    s = np.sign(cap_n @ a)
    for sign in (-1, 1):  # a cap at the end of the visible points fixes that end
        m = s == sign
        if m.sum() >= cfg.min_face_pixels:
            tc = float(np.mean((cap_pts[m] - o) @ a))
            if sign > 0 and hi - tc <= tol:
                hi = tc
            elif sign < 0 and tc - lo <= tol:
                lo = tc
    # the round axes: toward what sticks out of the cylinder (a handle, a spout), else toward
    # world up (axis lying) or along the camera's horizontal line of sight (axis standing)
    d = p - o
    radial = d - np.outer(d @ a, a)
    dist = np.linalg.norm(radial, axis=1)
    out = dist > r + max(5e-3, 0.1 * r)
    if out.sum() >= cfg.min_face_pixels:
        wr = radial[out] * (dist[out] - r)[:, None]
        u = np.linalg.eigh(np.einsum("ij,ik->jk", wr, radial[out]))[1][:, 2]
        u = u if (radial[out] @ u).sum() >= 0 else -u
    else:
        u = (o + a * (lo + hi) / 2 - cam) if abs(a @ UP) > math.sqrt(0.5) else UP.copy()
    u = u - (u @ a) * a
    u /= _norm(u)
    v = _cross(a, u)
    qu, qv = radial @ u, radial @ v
    lo_u, hi_u = min(float(qu.min()), -r), max(float(qu.max()), r)
    lo_v, hi_v = min(float(qv.min()), -r), max(float(qv.max()), r)
    centre = o + a * (lo + hi) / 2 + u * (lo_u + hi_u) / 2 + v * (lo_v + hi_v) / 2
    R = np.column_stack([a, u, v])
    R2, ext2 = _convention(R, np.array([hi - lo, hi_u - lo_u, hi_v - lo_v]), centre, cam)
    axis = int(np.argmax(np.abs(R2.T @ a)))
    return _Fit("cylinder", R2, centre, ext2, radius=r, axis=axis, axis_point=o)


def _fit_generic(p: np.ndarray, area: np.ndarray, cam: np.ndarray) -> _Fit:
    """Principal axes of the area-weighted points; centre of their bounding box in those axes."""
    w = area / area.sum()
    mu = w @ p
    d = p - mu
    E = np.linalg.eigh(np.einsum("ij,ik->jk", d * w[:, None], d))[1]
    lo, hi = _bounds(p, E)
    centre = E @ ((lo + hi) / 2)
    R, ext = _convention(E, hi - lo, centre, cam)
    return _Fit("generic", R, centre, ext)


def _convention(R: np.ndarray, ext: np.ndarray, centre: np.ndarray, cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reorder and sign axes: z = the axis closest to up (signed up), x = the longer of the other
    two (signed away from the camera), y = z × x. Returns (rotation, extent in the new order)."""
    kz = int(np.argmax(np.abs(R.T @ UP)))
    z = R[:, kz] * (1.0 if R[:, kz] @ UP >= 0 else -1.0)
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


@dataclass(frozen=True, eq=False)
class _PointLookup:
    """World points of an object's pixels (``rr``, ``cc`` into the crop's point map ``P``), on demand."""

    P: np.ndarray
    rr: np.ndarray
    cc: np.ndarray
    Rt: np.ndarray
    t: np.ndarray

    def world(self, idx: np.ndarray, max_points: int) -> np.ndarray:
        """World points (m) of pixels ``idx`` (an even subset of at most about ``max_points``)."""
        idx = idx[:: max(1, len(idx) // max_points)]
        w = self.P.shape[1]
        return self.P.reshape(-1, 3).take(self.rr[idx] * w + self.cc[idx], axis=0).astype(float) @ self.Rt + self.t


def _parts(
    aff: np.ndarray, pts: _PointLookup, fit: _Fit, cam, labels: LabelTable, cfg: VisionConfig
) -> tuple[PartFrame, ...]:
    """Part frames for the connected affordance regions (affordance ids ``aff``) of one object's pixels."""
    found: list[PartFrame] = []
    rr, cc = pts.rr, pts.cc
    r0, c0 = rr.min(), cc.min()
    shape = (int(rr.max() - r0 + 1), int(cc.max() - c0 + 1))
    aff_counts = np.bincount(np.maximum(aff, 0))
    for aid in np.flatnonzero(aff_counts[1:] >= cfg.min_part_pixels).tolist():
        aid += 1
        idx = np.flatnonzero(aff == aid)
        img = np.zeros(shape, np.uint8)
        img[rr[idx] - r0, cc[idx] - c0] = 1
        ncomp, comp = cv2.connectedComponents(img, connectivity=8)
        comp_of = comp[rr[idx] - r0, cc[idx] - c0]
        name = labels.affordance_name(int(aid))
        for j in range(1, ncomp):
            region = idx[comp_of == j]
            if len(region) >= cfg.min_part_pixels:
                g = pts.world(region, cfg.max_object_points)
                found.append(_part_frame(name, g, len(region), fit, cam, cfg))
    found.sort(key=lambda f: -f.pixel_count)
    kept = found[: cfg.max_parts_per_object]
    kept.sort(key=lambda f: (f.affordance, -f.pixel_count))
    return tuple(kept)


def _part_frame(name: str, g: np.ndarray, pixels: int, fit: _Fit, cam: np.ndarray, cfg: VisionConfig) -> PartFrame:
    """Frame of one affordance region of an object: ``g`` its world points, ``pixels`` its size."""
    R = fit.R
    lo, hi = _bounds(g, R)
    centre = R @ ((lo + hi) / 2)
    ext = hi - lo
    if fit.shape == "cylinder":
        a, o = R[:, fit.axis], fit.axis_point
        t = (g - o) @ a
        radial = np.linalg.norm((g - o) - np.outer(t, a), axis=1)
        on_side = np.abs(radial - fit.radius) < 0.1 * fit.radius + 1e-3
        if on_side.mean() > 0.5 or (name == "contain" and a @ UP > 0.7):
            # a band of the round body: on the axis, as wide as the body (its far side is hidden)
            centre = o + a * (float(t.min()) + float(t.max())) / 2
            ext = np.where(np.arange(3) == fit.axis, float(t.max() - t.min()), 2 * fit.radius)
    elif (
        fit.shape == "sphere"
        and np.mean(np.abs(np.linalg.norm(g - fit.axis_point, axis=1) - fit.radius) < 0.1 * fit.radius + 1e-3) > 0.5
    ):
        centre, ext = fit.axis_point, np.full(3, 2 * fit.radius)  # the round body itself
    if name in ("contain", "support"):
        centre = centre + (float((g @ UP).max()) - centre @ UP) * UP  # up to the rim / surface
        rot = _frame_from(-UP, R[:, 0])
    elif name in ("grasp", "w-grasp"):
        flat = fit.extent[2] < cfg.flat_height
        rot = _frame_from(-UP, R[:, 1]) if flat else _side_grasp(centre, fit, cam)
    else:
        rot = R.copy()
    return PartFrame(affordance=name, position=centre, rotation=rot, extent=ext, pixel_count=pixels)


def _side_grasp(centre: np.ndarray, fit: _Fit, cam: np.ndarray) -> np.ndarray:
    """Side-grasp frame: approach horizontal from the camera toward ``centre`` (snapped to a box's
    horizontal face normal), closing horizontal, z up."""
    view = centre - cam
    app = view - (view @ UP) * UP
    if _norm(app) < 1e-6:
        app = fit.R[:, 0] - (fit.R[:, 0] @ UP) * UP
    app /= _norm(app)
    if fit.shape == "box":
        best = max((fit.R[:, 0], fit.R[:, 1]), key=lambda v: abs(v @ app))
        best_h = best - (best @ UP) * UP
        if _norm(best_h) > 0.5:
            app = best_h / _norm(best_h) * np.sign(best @ app)
    return _frame_from(app, _cross(UP, app))


def _frame_from(x: np.ndarray, y_hint: np.ndarray) -> np.ndarray:
    """Right-handed rotation with x along ``x`` and y along ``y_hint`` made perpendicular to it."""
    x = x / _norm(x)
    y = y_hint - (y_hint @ x) * x
    if _norm(y) < 1e-6:
        y = _perp_basis(x)[0]
    y /= _norm(y)
    return np.column_stack([x, y, _cross(x, y)])
