"""Render the executor doing take, pour and place as a GIF (``docs/images/executor_demo.gif``).

Physics, as ``v2c-eval primitives`` runs it: a v2c_sim scene with the glass and the bowl on the
right hand's side of the table, perceived once through the head camera (``detect_in_frame``);
the glass is then filled with the pour's 32 spheres; the executor runs the commands on the
simulated humanoid (whole-body QP at 500 Hz, the hand closing physically), and every 0.1 s of
simulated time a side camera renders the scene.

    python -m v2c_executor.demo_video [--out docs/images/executor_demo.gif] [--seed 0]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

COMMANDS = (
    "righthand take glass",
    "righthand pour glass to bowl",
    "righthand place glass",
    "righthand retract glass",
)


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("docs/images/executor_demo.gif"))
    ap.add_argument("--seed", type=int, default=0, help="scene seed")
    ap.add_argument("--fps", type=float, default=10.0, help="frames per second of simulated time")
    ap.add_argument("--size", default="320x240", help="GIF frame size WxH")
    args = ap.parse_args(argv)
    import imageio.v2 as imageio

    from robot_description import humanoid as H
    from v2c_executor.evaluate import POUR_CONTAINERS, POUR_PARTICLES, fraction_inside
    from v2c_executor.executor import Executor
    from v2c_executor.robots import default_spec
    from v2c_executor.sim_plant import SimPlant
    from v2c_executor.wbc.model import KinematicModel
    from v2c_sim.camera import Camera, CameraConfig, look_at
    from v2c_sim.grasp import spawn_particles
    from v2c_sim.scene import HAND_ROOM, HAND_SIDE_Y, SceneConfig, build_scene
    from v2c_vision.core import detect_in_frame

    w, h = (int(v) for v in args.size.split("x"))
    config = SceneConfig(
        num_objects=4,
        required=("glass", "bowl"),
        required_y=HAND_SIDE_Y["right"],
        required_gap=HAND_ROOM,
        num_distractors=1,
    )
    with build_scene(args.seed, config) as scene:
        plant = scene.robot
        seen = detect_in_frame(Camera(scene.world).render(plant.frame_pose(H.HEAD_CAMERA)))
        inner, bottom = POUR_CONTAINERS["glass"]
        s = scene.objects["glass"].scale
        particles = spawn_particles(scene.world, scene.object_pose("glass"), inner * s, bottom * s, POUR_PARTICLES)
        scene.world.step(300)
        robot = KinematicModel(default_spec())
        ex = Executor(robot, SimPlant(plant, robot))
        ex.set_objects(seen)
        for c in COMMANDS:
            status = ex.submit(c)
            print(f"{c!r}: {status.state} {status.reason}", file=sys.stderr)
        view_cam = Camera(scene.world, CameraConfig(width=w, height=h, fov_y_deg=40.0))
        eye_pose = look_at(np.array([1.3, -1.3, 1.65]), np.array([0.5, -0.15, 1.05]))
        frames = [view_cam.render(eye_pose).rgb]
        every = round(ex.config.control_rate / args.fps)
        tick = 0
        while ex.busy and scene.world.time < 90.0:
            ex.tick()
            tick += 1
            if tick % every == 0:
                frames.append(view_cam.render(eye_pose).rgb)
        for record in ex.history:
            print(f"{record.command!r}: {record.result} {record.reason}", file=sys.stderr)
        print(f"{100 * fraction_inside(scene, 'bowl', particles):.0f} % of the spheres in the bowl", file=sys.stderr)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    imageio.mimsave(args.out, frames[::1], duration=1.0 / args.fps, loop=0)
    print(f"{args.out}: {len(frames)} frames, {args.out.stat().st_size / 1e6:.2f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
