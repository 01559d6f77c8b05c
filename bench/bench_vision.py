"""Vision core processing time per 640×480 frame, on one core (target ≤ 50 ms).

Frames: exact synthetic tabletop scenes (v2c_vision.synthetic: 6 boxes and cylinders with
affordance faces, a ground plane) and, with ``--sim N``, N simulator scenes seen from the
robot's head camera (v2c_sim; a table, 5 objects, 2 distractors, the robot's arms).

    .venv/bin/python bench/bench_vision.py [--frames 20] [--sim 10]

BLAS/OpenMP are limited to one thread before numpy loads, and OpenCV to one thread, so the
figures are single-core (CPU time = wall time, give or take other processes).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import time  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from v2c_vision import synthetic as sy  # noqa: E402
from v2c_vision.core import LabelTable, detect_objects  # noqa: E402

W, H = 640, 480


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


def bench(name: str, frames: list[tuple], repeats: int = 3) -> None:
    """Print the per-frame wall and CPU time of :func:`detect_objects` over ``frames`` (CPU time
    is what one core spends, whatever else shares the machine)."""
    detect_objects(*frames[0])  # warm-up
    wall, cpu, objects = [], [], []
    for _ in range(repeats):
        for f in frames:
            t0, c0 = time.perf_counter(), time.process_time()
            objs = detect_objects(*f)
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            objects.append(len(objs))
    w, c = 1000 * np.asarray(wall), 1000 * np.asarray(cpu)
    print(
        f"{name:<22} frames={len(frames):>3} objects/frame={np.mean(objects):4.1f}  "
        f"CPU median={np.median(c):5.1f} p95={np.percentile(c, 95):5.1f} ms  "
        f"wall median={np.median(w):5.1f} p95={np.percentile(w, 95):5.1f} min={w.min():5.1f} ms"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", type=int, default=20, help="synthetic frames (default 20)")
    p.add_argument("--sim", type=int, default=0, help="simulator frames (default 0: none)")
    a = p.parse_args()
    cv2.setNumThreads(1)
    print(f"vision core, {W}x{H}, one thread")
    bench("synthetic tabletop", synthetic_frames(a.frames))
    if a.sim:
        bench("v2c_sim head camera", sim_frames(a.sim))


if __name__ == "__main__":
    main()
