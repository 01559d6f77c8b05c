"""Vision core processing time per 640×480 frame, on one core (target ≤ 50 ms).

Frames: exact synthetic tabletop scenes (v2c_vision.synthetic: 6 boxes and cylinders with
affordance faces, a ground plane) and, with ``--sim N``, N simulator scenes seen from the
robot's head camera (v2c_sim; a table, 5 objects, 2 distractors, the robot's arms).

    .venv/bin/python bench/bench_vision.py [--frames 20] [--sim 10] [--peer PATH]

``--peer PATH`` times another version of the core (a copy of ``v2c_vision/v2c_vision/core.py``,
e.g. ``git show HEAD:v2c_vision/v2c_vision/core.py > /tmp/core_before.py``) on the same frames
in the same run, alternating the two frame by frame (this machine's speed swings from one minute
to the next), prints the ratio of the medians and checks that both report the same detections.

BLAS/OpenMP are limited to one thread before numpy loads, and OpenCV to one thread, so the
figures are single-core (CPU time = wall time, give or take other processes).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import importlib.util  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from types import ModuleType  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from v2c_vision import core  # noqa: E402
from v2c_vision import synthetic as sy  # noqa: E402
from v2c_vision.core import LabelTable  # noqa: E402

W, H = 640, 480
SAME_TOL = 1e-4
"""Positions (m), rotation and extent entries may differ by this much between the core and its
peer for "the same detections" (0.1 mm)."""


def synthetic_frames(n: int, seed: int = 0) -> list[tuple]:
    """``n`` random tabletop frames: (rgb, depth, instance, affordance, K, T, labels)."""
    rng = np.random.default_rng(seed)
    K = sy.intrinsics(W, H, 60.0)
    out = []
    for _ in range(n):
        T = sy.look_at([rng.uniform(-0.2, 0.2), -0.75, 1.4], [0.0, 0.1, 0.78])
        shapes = []
        for i in range(6):
            x, y = -0.3 + 0.12 * i + rng.uniform(-0.02, 0.02), rng.uniform(-0.05, 0.25)
            if i % 2:
                h = rng.uniform(0.08, 0.22)
                shapes.append(sy.Cylinder(i + 1, [x, y, 0.75 + h / 2], sy.rot_z(0), rng.uniform(0.03, 0.05), h, 5, 1))
            else:
                size = rng.uniform([0.05, 0.04, 0.04], [0.1, 0.08, 0.2])
                shapes.append(
                    sy.Box(i + 1, [x, y, 0.75 + size[2] / 2], sy.rot_z(rng.uniform(0, 180)), size, 5, {"+z": 8})
                )
        fr = sy.render(shapes, K, T, W, H, ground_z=0.75)
        labels = LabelTable({s.instance_id: f"object {s.instance_id}" for s in shapes})
        out.append((fr.rgb, fr.depth, fr.instance, fr.affordance, K, T, labels))
    return out


def sim_frames(n: int) -> list[tuple]:
    """``n`` simulator frames from the head camera (seeds 0..n-1)."""
    from robot_description import humanoid
    from v2c_sim.camera import Camera
    from v2c_sim.scene import build_scene

    out = []
    for seed in range(n):
        with build_scene(seed) as scene:
            fr = Camera(scene.world).render(scene.robot.frame_pose(humanoid.HEAD_CAMERA))
            inst = {k: v for k, v in fr.labels["instances"].items() if k > 0}
            labels = LabelTable(inst, dict(fr.labels["affordances"]))
            out.append((fr.rgb, fr.depth, fr.instance, fr.affordance, fr.K, fr.pose, labels))
    return out


def load_peer(path: str) -> ModuleType:
    """The core module in the file ``path`` (any version with ``detect_objects`` and ``LabelTable``)."""
    spec = importlib.util.spec_from_file_location("bench_vision_peer", path)
    if spec is None or spec.loader is None:
        raise SystemExit(f"--peer {path}: not a Python file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def differences(a: list, b: list) -> list[str]:
    """How two detection lists differ beyond :data:`SAME_TOL` (empty when they are the same):
    instance ids, shapes, pixel counts, poses, extents, visibility and part frames."""
    if [o.instance_id for o in a] != [o.instance_id for o in b]:
        return [f"instances {[o.instance_id for o in a]} vs {[o.instance_id for o in b]}"]
    out = []
    for x, y in zip(a, b, strict=True):
        if (x.shape, x.pixel_count) != (y.shape, y.pixel_count):
            out.append(f"{x.instance_id}: {x.shape}/{x.pixel_count} px vs {y.shape}/{y.pixel_count} px")
        pose = max(np.abs(getattr(x, f) - getattr(y, f)).max() for f in ("position", "rotation", "extent"))
        if pose > SAME_TOL or abs(x.visibility - y.visibility) > 1e-9:
            out.append(f"{x.instance_id}: pose differs by {pose:.2g}, visibility {x.visibility:.4f}/{y.visibility:.4f}")
        if [(p.affordance, p.pixel_count) for p in x.parts] != [(p.affordance, p.pixel_count) for p in y.parts]:
            out.append(f"{x.instance_id}: different parts")
            continue
        for p, q in zip(x.parts, y.parts, strict=True):
            d = max(np.abs(getattr(p, f) - getattr(q, f)).max() for f in ("position", "rotation", "extent"))
            if d > SAME_TOL:
                out.append(f"{x.instance_id}: {p.affordance} part differs by {d:.2g}")
    return out


def _ms(x: list[float]) -> str:
    c = 1000 * np.asarray(x)
    return f"median={np.median(c):5.1f} p95={np.percentile(c, 95):5.1f} min={c.min():5.1f} ms"


def bench(name: str, frames: list[tuple], repeats: int = 3, peer: ModuleType | None = None) -> None:
    """Print the per-frame CPU and wall time of :func:`v2c_vision.core.detect_objects` over
    ``frames`` (CPU time is what one core spends, whatever else shares the machine); with a
    ``peer`` core, its times on the same frames (the two alternate), the ratio and whether both
    detect the same."""
    runs = [("core", core.detect_objects, frames)]
    if peer is not None:
        peer_frames = [(*f[:6], peer.LabelTable(dict(f[6].instances), dict(f[6].affordances))) for f in frames]
        runs.append(("peer", peer.detect_objects, peer_frames))
    for _, detect, fr in runs:
        detect(*fr[0])  # warm-up
    cpu: dict[str, list[float]] = {label: [] for label, _, _ in runs}
    wall: dict[str, list[float]] = {label: [] for label, _, _ in runs}
    objects, diffs = [], []
    for r in range(repeats):
        for i in range(len(frames)):
            found = {}
            for label, detect, fr in runs if (r + i) % 2 == 0 else runs[::-1]:
                t0, c0 = time.perf_counter(), time.process_time()
                found[label] = detect(*fr[i])
                wall[label].append(time.perf_counter() - t0)
                cpu[label].append(time.process_time() - c0)
            objects.append(len(found["core"]))
            if peer is not None and r == 0:
                diffs += [f"frame {i}: {d}" for d in differences(found["core"], found["peer"])]
    print(f"{name:<22} frames={len(frames):>3} objects/frame={np.mean(objects):4.1f}")
    for label, _, _ in runs:
        print(f"  {label:<6} CPU {_ms(cpu[label])}   wall {_ms(wall[label])}")
    if peer is not None:
        c, p = np.asarray(cpu["core"]), np.asarray(cpu["peer"])
        print(
            f"  core/peer CPU: ratio of medians {np.median(c) / np.median(p):.3f}, "
            f"median of per-frame ratios {np.median(c / p):.3f}"
        )
        verdict = "same" if not diffs else f"{len(diffs)} differences"
        print(f"  detections core vs peer: {verdict} (tolerance {SAME_TOL * 1000:g} mm)")
        for d in diffs[:10]:
            print(f"    {d}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", type=int, default=20, help="synthetic frames (default 20)")
    p.add_argument("--sim", type=int, default=0, help="simulator frames (default 0: none)")
    p.add_argument("--repeats", type=int, default=3, help="passes over the frames (default 3)")
    p.add_argument("--peer", metavar="PATH", help="another core.py to time against on the same frames")
    a = p.parse_args()
    cv2.setNumThreads(1)
    peer = load_peer(a.peer) if a.peer else None
    print(f"vision core, {W}x{H}, one thread" + (f"; peer {a.peer}" if peer else ""))
    bench("synthetic tabletop", synthetic_frames(a.frames), a.repeats, peer)
    if a.sim:
        bench("v2c_sim head camera", sim_frames(a.sim), a.repeats, peer)


if __name__ == "__main__":
    main()
