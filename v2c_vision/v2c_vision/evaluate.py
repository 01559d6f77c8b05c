"""``v2c-eval vision``: the vision core against the simulator's ground truth over random scenes.

For each scene (``v2c_sim.scene.build_scene(seed + i)``, robot at its home posture) the head
camera (``head_camera_optical``) renders RGB, depth, instance and affordance images, and
:func:`v2c_vision.core.detect_objects` sees them with the frame's label table. Every catalog
object and distractor block is scored against the simulator's poses (which the vision core
never reads):

* visible fraction: its pixels in the frame / its pixels rendered alone (everything else
  moved away) on a canvas wide enough to hold it whole (so occlusion and the image border both
  count). Only objects whose outline meets a nearer surface or the border are re-rendered; the
  others are whole (an occluder or the border would show in their outline).
* detection recall among objects at least ``--min-visible`` visible; phantoms: reported ids that
  are not a visible object of the scene (the table, with its own label, is not scored).
* position error: distance from the reported position to the centre of the object's model
  bounding box (catalog bounds × spawn scale, in the object's frame) in the world.
* principal axis error (elongated objects: longest model side ≥ 1.5 × the next): angle between
  the reported major axis and the model's longest side, sign ignored.
* grasp frames: the share of detected objects with a ``grasp``/``w-grasp`` part in the catalog
  that got at least one grasp frame.
* time: CPU time of :func:`~v2c_vision.core.detect_objects` per frame, OpenCV on one thread (run
  with ``OMP_NUM_THREADS=1`` for single-core figures).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from v2c_vision.core import DetectedObject, VisionConfig, detect_in_frame

ELONGATED = 1.5
"""An object is elongated when its longest model side is at least this times the next."""
CANVAS_MARGIN = 200
"""Pixels added on each side of the alone-renders so that the whole object fits."""


@dataclass(frozen=True)
class ObjectResult:
    """One scored object of one scene (lengths in metres, angles in degrees)."""

    scene: int
    name: str
    visible: float
    detected: bool
    position_error: float | None
    axis_error: float | None
    has_grasp_part: bool
    grasp_frames: int


def _quantile(values: list[float], q: float) -> float | None:
    return float(np.quantile(values, q)) if values else None


def _hide(world, bodies, far: float = 50.0) -> dict[int, np.ndarray]:
    """Teleport ``bodies`` far away; returns their poses for :func:`_restore`."""
    saved = {}
    for k, b in enumerate(bodies):
        saved[b] = world.body_pose(b)
        pose = np.eye(4)
        pose[:3, 3] = (far + 3.0 * k, far, -far)
        world.set_body_pose(b, pose)
    return saved


def _restore(world, saved: dict[int, np.ndarray]) -> None:
    for b, pose in saved.items():
        world.set_body_pose(b, pose)


def _outline_touches_occluder(inst: np.ndarray, depth: np.ndarray, iid: int, margin: float = 0.01) -> bool:
    """True when the mask of ``iid`` meets the image border or a nearer pixel of another label."""
    m = inst == iid
    if m[0].any() or m[-1].any() or m[:, 0].any() or m[:, -1].any():
        return True
    z = np.where(np.isfinite(depth), depth, np.inf)
    for ax, sh in ((0, 1), (0, -1), (1, 1), (1, -1)):
        nm = np.roll(m, sh, axis=ax)
        nz = np.roll(z, sh, axis=ax)
        border = m & ~nm
        if np.any(border & (nz < z - margin) & (np.roll(inst, sh, axis=ax) != iid)):
            return True
    return False


def evaluate_scene(index: int, seed: int, config: VisionConfig, timings: list[float]) -> list[ObjectResult]:
    """Score one scene (see the module docstring); appends the core's CPU time (s) to ``timings``."""
    from robot_description import humanoid
    from v2c_sim.camera import Camera, CameraConfig
    from v2c_sim.scene import build_scene

    with build_scene(seed) as scene:
        world = scene.world
        cam_cfg = CameraConfig()
        camera = Camera(world, cam_cfg)
        pose = scene.robot.frame_pose(humanoid.HEAD_CAMERA)
        frame = camera.render(pose)
        t0 = time.process_time()
        detections = detect_in_frame(frame, config)
        timings.append(time.process_time() - t0)
        found: dict[int, DetectedObject] = {d.instance_id: d for d in detections}

        scored = [*scene.objects.values(), *scene.distractors]
        counts = np.bincount(frame.instance.ravel(), minlength=1 + max(o.instance_id for o in scored))
        # wider canvas with the same focal length: the central window is the original image
        big_h = cam_cfg.height + 2 * CANVAS_MARGIN
        f = frame.K[1, 1]
        wide = CameraConfig(
            width=cam_cfg.width + 2 * CANVAS_MARGIN,
            height=big_h,
            fov_y_deg=math.degrees(2 * math.atan(big_h / 2 / f)),
            near=cam_cfg.near,
            far=cam_cfg.far,
        )
        wide_camera = Camera(world, wide)
        others = [o.body for o in scored] + ([scene.robot.body] if scene.robot is not None else [])
        results = []
        for obj in scored:
            visible_px = int(counts[obj.instance_id])
            if visible_px == 0:
                visible = 0.0
            elif _outline_touches_occluder(frame.instance, frame.depth, obj.instance_id):
                saved = _hide(world, [b for b in others if b != obj.body])
                try:
                    alone = wide_camera.render(pose).instance == obj.instance_id
                finally:
                    _restore(world, saved)
                visible = visible_px / max(int(alone.sum()), 1)
            else:
                visible = 1.0
            det = found.get(obj.instance_id)
            obj_pose = world.body_pose(obj.body)
            if obj.spec is not None:
                lo, hi = (np.asarray(b, float) * obj.scale for b in obj.spec.bounds)
                parts = set(obj.spec.parts.values())
            else:  # distractor: a box centred on its frame
                half = np.asarray(_distractor_size(world, obj.body)) / 2
                lo, hi = -half, half
                parts = set()
            centre = obj_pose[:3, :3] @ ((lo + hi) / 2) + obj_pose[:3, 3]
            size = hi - lo
            order = np.argsort(size)[::-1]
            elongated = size[order[0]] >= ELONGATED * size[order[1]]
            pos_err = axis_err = None
            grasp_frames = 0
            if det is not None:
                pos_err = float(np.linalg.norm(det.position - centre))
                if elongated:
                    true_axis = obj_pose[:3, :3][:, order[0]]
                    c = abs(float(det.major_axis @ true_axis))
                    axis_err = math.degrees(math.acos(min(1.0, c)))
                grasp_frames = len(det.parts_of("grasp")) + len(det.parts_of("w-grasp"))
            results.append(
                ObjectResult(
                    scene=index,
                    name=obj.name,
                    visible=visible,
                    detected=det is not None,
                    position_error=pos_err,
                    axis_error=axis_err,
                    has_grasp_part=bool(parts & {"grasp", "w-grasp"}),
                    grasp_frames=grasp_frames,
                )
            )
        scored_ids = {o.instance_id for o in scored if counts[o.instance_id] > 0}
        phantoms = [d for d in detections if d.instance_id not in scored_ids and d.name != "table"]
        for d in phantoms:
            results.append(ObjectResult(index, f"phantom:{d.name}", 0.0, True, None, None, False, 0))
        return results


def _distractor_size(world, body: int) -> tuple[float, float, float]:
    """Full side lengths (m) of a distractor block (a single box collision shape)."""
    import pybullet as pb

    shape = pb.getCollisionShapeData(body, -1, physicsClientId=world.client)[0]
    return tuple(float(v) for v in shape[3])  # type: ignore[return-value]


def summarise(results: list[ObjectResult], timings: list[float], min_visible: float) -> dict:
    """The figures of the evaluation (see the module docstring)."""
    real = [r for r in results if not r.name.startswith("phantom:")]
    eligible = [r for r in real if r.visible >= min_visible]
    detected = [r for r in eligible if r.detected]
    pos = [r.position_error for r in detected if r.position_error is not None]
    axes = [r.axis_error for r in detected if r.axis_error is not None]
    graspable = [r for r in detected if r.has_grasp_part]
    per_class: dict[str, dict] = {}
    for name in sorted({r.name for r in eligible}):
        rs = [r for r in eligible if r.name == name]
        pe = [r.position_error for r in rs if r.position_error is not None]
        ae = [r.axis_error for r in rs if r.axis_error is not None]
        per_class[name] = {
            "objects": len(rs),
            "recall": sum(r.detected for r in rs) / len(rs),
            "position_error_median_m": _quantile(pe, 0.5),
            "position_error_p95_m": _quantile(pe, 0.95),
            "axis_error_median_deg": _quantile(ae, 0.5),
        }
    return {
        "scenes": len({r.scene for r in results}),
        "min_visible": min_visible,
        "objects_scored": len(real),
        "objects_eligible": len(eligible),
        "recall": len(detected) / len(eligible) if eligible else None,
        "phantoms": len(results) - len(real),
        "position_error_median_m": _quantile(pos, 0.5),
        "position_error_p95_m": _quantile(pos, 0.95),
        "axis_error_median_deg": _quantile(axes, 0.5),
        "axis_error_p95_deg": _quantile(axes, 0.95),
        "elongated_detected": len(axes),
        "grasp_frame_rate": (sum(r.grasp_frames > 0 for r in graspable) / len(graspable)) if graspable else None,
        "frame_time_median_ms": 1000 * float(np.median(timings)) if timings else None,
        "frame_time_p95_ms": 1000 * float(np.quantile(timings, 0.95)) if timings else None,
        "per_class": per_class,
    }


def _fmt(v: float | None, scale: float = 1.0, digits: int = 1) -> str:
    return "—" if v is None else f"{v * scale:.{digits}f}"


def markdown(s: dict) -> str:
    """The summary as Markdown tables."""
    lines = [
        f"# Vision evaluation: {s['scenes']} scenes, head camera 640×480",
        "",
        "| figure | value | target |",
        "|---|---|---|",
        f"| detection recall (objects ≥ {s['min_visible']:.0%} visible) | {_fmt(s['recall'], 100)} % "
        f"({s['objects_eligible']} objects) | ≥ 98 % |",
        f"| phantom objects | {s['phantoms']} | 0 |",
        f"| position error median | {_fmt(s['position_error_median_m'], 1000)} mm | ≤ 10 mm |",
        f"| position error p95 | {_fmt(s['position_error_p95_m'], 1000)} mm | ≤ 20 mm |",
        f"| principal axis error median (elongated, n={s['elongated_detected']}) | "
        f"{_fmt(s['axis_error_median_deg'])}° | ≤ 5° |",
        f"| principal axis error p95 | {_fmt(s['axis_error_p95_deg'])}° | |",
        f"| detected graspable objects with a grasp frame | {_fmt(s['grasp_frame_rate'], 100)} % | |",
        f"| core CPU time per frame median / p95 | {_fmt(s['frame_time_median_ms'])} / "
        f"{_fmt(s['frame_time_p95_ms'])} ms | ≤ 50 ms |",
        "",
        "| object | n | recall % | position median mm | position p95 mm | axis median ° |",
        "|---|---|---|---|---|---|",
    ]
    for name, c in s["per_class"].items():
        lines.append(
            f"| {name} | {c['objects']} | {_fmt(c['recall'], 100)} | {_fmt(c['position_error_median_m'], 1000)} | "
            f"{_fmt(c['position_error_p95_m'], 1000)} | {_fmt(c['axis_error_median_deg'])} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """``v2c-eval vision [--scenes N] [--seed S] [--min-visible F] [--json PATH] [--markdown PATH]``."""
    p = argparse.ArgumentParser(
        prog="v2c-eval vision",
        description="Score the vision core against the simulator's ground truth over random scenes "
        "(head camera, 640x480): recall, phantoms, position and principal-axis errors, grasp frames.",
    )
    p.add_argument("--scenes", type=int, default=200, help="number of random scenes (default 200)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first scene; scene i uses seed + i")
    p.add_argument("--min-visible", type=float, default=0.6, help="visible fraction for the recall (default 0.6)")
    p.add_argument("--json", type=Path, help="write every figure here")
    p.add_argument("--markdown", type=Path, help="write the tables here")
    a = p.parse_args(argv)
    if a.scenes < 1:
        p.error("--scenes must be at least 1")
    if not 0.0 < a.min_visible <= 1.0:
        p.error("--min-visible must be in (0, 1]")
    import cv2

    cv2.setNumThreads(1)  # the time per frame is one core's (OpenCV's pool would add other cores' time)
    config = VisionConfig()
    results: list[ObjectResult] = []
    timings: list[float] = []
    t0 = time.monotonic()
    for i in range(a.scenes):
        results.extend(evaluate_scene(i, a.seed + i, config, timings))
        if (i + 1) % 10 == 0 or i + 1 == a.scenes:
            print(f"scene {i + 1}/{a.scenes} ({time.monotonic() - t0:.0f} s)", file=sys.stderr, flush=True)
    summary = summarise(results, timings, a.min_visible)
    text = markdown(summary)
    print(text, end="")
    if a.markdown:
        a.markdown.parent.mkdir(parents=True, exist_ok=True)
        a.markdown.write_text(text)
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps({**summary, "objects": [r.__dict__ for r in results]}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
