"""``v2c-eval primitives``: success rates of the primitives on the simulated humanoid over
randomised scenes, judged by the simulator.

For every verb and hand, ``--scenes`` scenes are built from consecutive seeds (printed), the
verb's object and target on the acting hand's side of the table (``v2c_sim.scene.HAND_SIDE_Y``)
with a hand's width of room around them (``HAND_ROOM``), as a person sets a table for a task,
among other objects anywhere; the executor sees the scene only through its head camera (rendered, then the vision core's
``detect_objects``), runs the verb's commands on the physical plant at 500 Hz, and the simulator
judges the outcome:

* reach: the hand's grasp frame within 3 cm of a catalog grasp frame of the object;
* take: the object held ≥ 5 cm above the table for 2 s after the take;
* place: the object resting on the table, upright (tilt < 15°), out of the hand;
* transfer: the object inside the target's footprint;
* pour: at least 60 % of the ``POUR_PARTICLES`` spheres that filled the taken container inside
  the target's footprint, below its rim, once the commands are over;
* stir / cut: the commands complete, the tool is still held (≥ 5 cm above the table), and in
  at least ``TIP_FRACTION`` of the stir (saw) phase the tool's tip was inside the container
  (on the cut object's top, :func:`tip_works`). The tool stands in a utensil holder
  (``TOOL_VERBS``).

Every episode also requires the robot to stay on its feet: pelvis tilt < 5°, sole slip < 1 cm,
no body joint measured beyond its limits by more than 5 mrad (finger joints, which contacts can
bend back, are not counted). The table is printed as Markdown (``--markdown`` writes it to a
file) and ``--json`` writes every episode.

``bothhand`` (take and place) draws the objects both hands hold (:data:`BOTHHAND_OBJECTS`).

    v2c-eval primitives [--scenes N] [--seed S] [--verbs reach,take] [--hands righthand,lefthand,bothhand]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from robot_description.catalog import CATALOG, TABLE_SIZE

VERBS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "reach": (("cup", "glass", "bottle", "milk box", "orange", "apple"), ()),
    "take": (("cup", "glass", "bottle", "milk box", "orange", "apple"), ()),
    "place": (("cup", "glass", "milk box", "orange"), ()),
    "pour": (("cup", "glass"), ("bowl", "pan")),
    "transfer": (("orange", "apple", "lemon", "egg"), ("bowl", "pan")),
    "stir": (("spoon",), ("bowl", "pan")),
    "cut": (("knife",), ("orange", "apple", "lemon")),
}
"""Verb → (objects drawn for it, targets drawn for it)."""
BOTHHAND_VERBS = ("take", "place")
"""Verbs evaluated with both hands (``bothhand``), on the objects the catalog lets both hands hold."""
BOTHHAND_OBJECTS: tuple[str, ...] = tuple(n for n, s in CATALOG.items() if "bothhand" in s.hands)
"""Catalog objects held with both hands (bowl, plate, tray)."""
POUR_CONTAINERS = {"cup": (0.035, 0.006), "glass": (0.029, 0.008)}
"""Containers poured from → (inside radius, inner bottom height) at scale 1 (m), as modelled in
robot_description.catalog."""
TOOL_VERBS = ("stir", "cut")
"""Verbs whose tool stands head down in a utensil holder (``SceneConfig.tool_holder``), as tools
stand in a kitchen: lying flat, 8–18 mm high, it is below what a hand can close on from the side."""
TIP_FRACTION = 0.9
"""Share of the stir or saw phase's samples in which the tool's tip must work the target."""
POUR_PARTICLES, POUR_FRACTION = 32, 0.6
TILT_LIMIT, SLIP_LIMIT = 5.0, 0.01
LIMIT_SLACK = 0.005
"""Measured excess over a body joint limit tolerated (rad): PyBullet's limits are soft and servos
overshoot by a few mrad; the commanded targets never cross (the QP clamps them)."""
TABLE_TOP = TABLE_SIZE[2]
"""Height of the table top (m), from the catalog's table."""


def commands_for(verb: str, hand: str, obj: str, target: str | None) -> list[str]:
    """The command list an episode runs."""
    o = obj
    return {
        "reach": [f"{hand} reach {o}"],
        "take": [f"{hand} take {o}"],
        "place": [f"{hand} take {o}", f"{hand} place {o}"],
        "pour": [f"{hand} take {o}", f"{hand} pour {o} to {target}"],
        "transfer": [f"{hand} transfer {o} to {target}"],
        "stir": [f"{hand} take {o}", f"{hand} stir {target}"],
        "cut": [f"{hand} take {o}", f"{hand} cut {target}"],
    }[verb]


@dataclass
class Episode:
    """One evaluated scene."""

    verb: str
    hand: str
    seed: int
    commands: list[str]
    success: bool = False
    stable: bool = True
    result: str = ""
    reason: str = ""
    tilt_deg: float = 0.0
    slip_m: float = 0.0
    sim_time: float = 0.0
    judge: dict = field(default_factory=dict)


def run_episode(verb: str, hand: str, seed: int, max_time: float) -> Episode:
    """Build the scene of ``seed``, perceive it, execute the verb, judge it."""
    from robot_description import humanoid as H
    from robot_description.catalog import CATALOG
    from v2c_executor.executor import Executor
    from v2c_executor.robots import default_spec
    from v2c_executor.sim_plant import SimPlant
    from v2c_executor.wbc.model import KinematicModel
    from v2c_sim.camera import Camera
    from v2c_sim.grasp import spawn_particles
    from v2c_sim.plant import PlantConfig
    from v2c_sim.scene import HAND_ROOM, HAND_SIDE_Y, SceneConfig, build_scene
    from v2c_vision.core import detect_in_frame

    rng = np.random.default_rng(seed)
    objects, targets = VERBS[verb]
    if hand == "bothhand":
        objects = BOTHHAND_OBJECTS
    obj = str(rng.choice(objects))
    target = str(rng.choice(targets)) if targets else None
    side = "left" if hand == "lefthand" else "right"
    commands = commands_for(verb, hand, obj, target)
    ep = Episode(verb, hand, seed, commands)
    required = (obj,) if target is None else (obj, target)
    config = SceneConfig(
        num_objects=len(required) + 2,
        required=required,
        required_y=HAND_SIDE_Y["both" if hand == "bothhand" else side],
        required_gap=HAND_ROOM,
        num_distractors=1,
        plant=PlantConfig(),
        tool_holder=obj if verb in TOOL_VERBS else None,
    )
    try:
        scene = build_scene(seed, config)
    except RuntimeError as e:
        ep.result, ep.reason = "scene", str(e)
        return ep
    with scene:
        plant = scene.robot
        frame = Camera(scene.world).render(plant.frame_pose(H.HEAD_CAMERA))
        seen = detect_in_frame(frame)
        particles: list[int] = []
        if verb == "pour":  # filled after the robot looked: perception sees the empty scene
            inner, bottom = POUR_CONTAINERS[obj]
            s = scene.objects[obj].scale
            particles = spawn_particles(scene.world, scene.object_pose(obj), inner * s, bottom * s, POUR_PARTICLES)
            scene.world.step(300)
        robot = KinematicModel(default_spec())
        ex = Executor(robot, SimPlant(plant, robot))
        ex.set_objects(seen)
        # a command refused as it is submitted (e.g. a target out of reach) never reaches the history
        refused = [st for st in (ex.submit(c) for c in commands) if st.result == "refused"]
        soles0 = {s: plant.frame_pose(s)[:2, 3].copy() for s in (H.LEFT_SOLE, H.RIGHT_SOLE)}
        body = np.array([n in robot.joint_names for n in plant.joint_names])
        lo, hi = plant.lower[body], plant.upper[body]
        crossed = 0.0
        t_end = scene.world.time + max_time

        def monitor() -> None:
            nonlocal crossed
            R = plant.base_pose()[:3, :3]
            ep.tilt_deg = max(ep.tilt_deg, float(np.degrees(np.arccos(np.clip(R[2, 2], -1.0, 1.0)))))
            ep.slip_m = max(
                ep.slip_m, max(float(np.linalg.norm(plant.frame_pose(s)[:2, 3] - p)) for s, p in soles0.items())
            )
            q = plant.joint_state().positions[body]
            crossed = max(crossed, float(np.max(np.maximum(lo - q, q - hi))))

        ticks, worked = 0, []
        while ex.busy and scene.world.time < t_end:
            ex.tick()
            ticks += 1
            if ticks % 10 == 0:
                monitor()
                if ex.status.primitive in ("stir/stir", "cut/saw"):
                    worked.append(tip_works(scene, verb, obj, target))
        last = refused[0] if refused else ex.history[-1] if ex.history else ex.status
        ep.result, ep.reason = last.result or last.state, last.reason
        heights = []
        if verb == "take" and ep.result == "ok":
            for _ in range(200):  # 2 s at 100 checks per second, the robot holding still
                plant.step(10)
                heights.append(float(scene.object_pose(obj)[2, 3]) - TABLE_TOP)
            monitor()
        ep.sim_time = scene.world.time
        ep.stable = ep.tilt_deg < TILT_LIMIT and ep.slip_m < SLIP_LIMIT and crossed <= LIMIT_SLACK
        pose = scene.object_pose(obj)
        ep.judge = {"object_xyz": pose[:3, 3].round(3).tolist(), "joint_limit_excess": crossed}
        if ep.result != "ok":
            ep.success = False
        elif verb == "reach":
            hand_at = plant.frame_pose(f"{side}_grasp")[:3, 3]
            dist = grasp_distance(CATALOG[obj], scene.objects[obj].scale, pose, hand_at)
            ep.judge["grasp_distance"] = dist
            ep.success = dist <= 0.03
        elif verb == "take":
            ep.judge["min_height"] = min(heights)
            ep.success = min(heights) >= 0.05
        elif verb == "place":
            tilt = float(np.degrees(np.arccos(np.clip(pose[2, 2], -1.0, 1.0))))
            ep.judge["tilt_deg"] = tilt
            ep.success = abs(pose[2, 3] - TABLE_TOP) < 0.02 and tilt < 15.0
        elif verb == "transfer":
            tp = scene.object_pose(target)
            dist = float(np.linalg.norm(pose[:2, 3] - tp[:2, 3]))
            radius = 0.5 * min(scene.objects[target].footprint)
            ep.judge["offset_from_target"] = dist
            ep.success = dist < radius
        elif verb == "pour":
            ep.judge["particles_in_target"] = fraction_inside(scene, target, particles)
            ep.success = ep.judge["particles_in_target"] >= POUR_FRACTION
        else:  # stir, cut: the tool's tip worked the target, the tool still held
            ep.judge["tip_working"] = float(np.mean(worked)) if worked else 0.0
            ep.success = pose[2, 3] - TABLE_TOP >= 0.05 and ep.judge["tip_working"] >= TIP_FRACTION
        ep.success = ep.success and ep.stable
    return ep


def tip_works(scene: object, verb: str, tool: str, target: str) -> bool:
    """Whether a held tool's tip (the far end of its head or blade) works the target now: for
    stir inside the container (within its opening's radius of its axis, below its rim); for cut
    on the object's top (within its footprint's inscribed radius plus 1 cm of its axis, within
    2 cm of its top's height)."""
    spawned, goal = scene.objects[tool], scene.objects[target]
    tip = (scene.object_pose(tool) @ np.array([spawned.spec.bounds[1][0] * spawned.scale, 0.0, 0.0, 1.0]))[:3]
    pose = scene.object_pose(target)
    off = float(np.linalg.norm(tip[:2] - pose[:2, 3]))
    height = pose[2, 3] + goal.spec.size[2] * goal.scale
    if verb == "stir":
        return off < goal.spec.opening * goal.scale and tip[2] < height
    return off < 0.5 * min(goal.footprint) + 0.01 and abs(tip[2] - height) < 0.02


def fraction_inside(scene: object, target: str, particles: list[int]) -> float:
    """Fraction of the particle bodies inside a scene object: within its footprint's inscribed
    circle around its frame's vertical axis, below its top plus 1 cm."""
    pose, tgt = scene.object_pose(target), scene.objects[target]
    rim = pose[2, 3] + tgt.spec.size[2] * tgt.scale + 0.01
    inside = 0
    for b in particles:
        p = scene.world.body_pose(b)[:3, 3]
        inside += bool(np.linalg.norm(p[:2] - pose[:2, 3]) < 0.5 * min(tgt.footprint) and p[2] < rim)
    return inside / len(particles)


def grasp_distance(spec: object, scale: float, obj_pose: np.ndarray, hand: np.ndarray) -> float:
    """Distance (m) from a hand point to the nearest catalog grasp frame of an object: any yaw for
    yaw-symmetric grasps; a side grasp on one face of a box-shaped object (its point on a vertical
    face of the bounding box) stands for the same grasp on each of its four vertical faces, at the
    same height (the catalog lists one face; a hand may take any)."""
    local = (np.linalg.inv(obj_pose) @ np.append(hand, 1.0))[:3]
    lo, hi = (np.asarray(b, float) * scale for b in spec.bounds)
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    best = np.inf
    for g in spec.grasps:
        p = g.matrix(scale)[:3, 3]
        if g.yaw_symmetric:
            r, rl = np.hypot(p[0], p[1]), np.hypot(local[0], local[1])
            best = min(best, float(np.hypot(r - rl, local[2] - p[2])))
            continue
        points = [p]
        on_face = np.isclose(np.abs(p[:2] - centre[:2]), half[:2], atol=1e-3 * scale)
        if g.name == "side" and on_face.any():
            points = [
                np.array([centre[0] + sx * half[0] * (k == 0), centre[1] + sx * half[1] * (k == 1), p[2]])
                for k in (0, 1)
                for sx in (-1.0, 1.0)
            ]
        best = min(best, *(float(np.linalg.norm(local - q)) for q in points))
    return best


def summarise(episodes: list[Episode]) -> str:
    """Markdown table: one row per verb and hand."""
    rows = [
        "| verb | hand | scenes | success | rate | unstable | not ok (top reason) |",
        "|---|---|---:|---:|---:|---:|---|",
    ]
    keys = sorted({(e.verb, e.hand) for e in episodes}, key=lambda k: (list(VERBS).index(k[0]), k[1]))
    for verb, hand in keys:
        eps = [e for e in episodes if (e.verb, e.hand) == (verb, hand)]
        ok = sum(e.success for e in eps)
        reasons = Counter(
            e.reason.split(":")[0] + ": " + e.reason.split(":")[-1].strip()[:60] for e in eps if e.result != "ok"
        )
        top = reasons.most_common(1)[0] if reasons else ("", 0)
        rows.append(
            f"| {verb} | {hand} | {len(eps)} | {ok} | {100 * ok / len(eps):.0f}% | {sum(not e.stable for e in eps)} | "
            f"{sum(e.result != 'ok' for e in eps)} ({top[0]}) |"
        )
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``v2c-eval primitives`` (a leading ``primitives`` word is accepted)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["primitives"]:
        argv = argv[1:]
    ap = argparse.ArgumentParser(prog="v2c-eval primitives", description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", type=int, default=50, help="scenes per verb and hand (default 50)")
    ap.add_argument("--seed", type=int, default=0, help="first scene seed")
    ap.add_argument("--verbs", default=",".join(VERBS), help=f"comma-separated, from {','.join(VERBS)}")
    ap.add_argument("--hands", default="righthand,lefthand", help="comma-separated hand words")
    ap.add_argument("--max-time", type=float, default=30.0, help="simulated seconds per episode")
    ap.add_argument("--markdown", type=Path, help="write the table to this Markdown file")
    ap.add_argument("--json", type=Path, help="write every episode to this JSON file")
    args = ap.parse_args(argv)
    verbs = [v for v in args.verbs.split(",") if v]
    hands = [h for h in args.hands.split(",") if h]
    bad = [v for v in verbs if v not in VERBS] + [h for h in hands if h not in ("righthand", "lefthand", "bothhand")]
    if bad or args.scenes < 1:
        print(f"v2c-eval primitives: unknown verb/hand {bad} or --scenes < 1", file=sys.stderr)
        return 2
    if "bothhand" in hands and (one := [v for v in verbs if v not in BOTHHAND_VERBS]):
        print(f"v2c-eval primitives: bothhand is evaluated for {', '.join(BOTHHAND_VERBS)}, not {one}", file=sys.stderr)
        return 2
    episodes: list[Episode] = []
    # scene by scene over every verb and hand, the table and the episodes rewritten after each
    # episode: a run stopped part way keeps what it measured, spread over all verbs
    for k in range(args.scenes):
        for verb in verbs:
            for hand in hands:
                seed = args.seed + k
                t0 = time.perf_counter()
                ep = run_episode(verb, hand, seed, args.max_time)
                episodes.append(ep)
                print(
                    f"{verb} {hand} seed {seed}: {'OK ' if ep.success else 'no '} {ep.result} {ep.reason[:70]!r} "
                    f"tilt {ep.tilt_deg:.1f} deg slip {100 * ep.slip_m:.2f} cm ({time.perf_counter() - t0:.0f} s)",
                    file=sys.stderr,
                    flush=True,
                )
                _write(args, episodes, args.scenes * len(verbs) * len(hands))
    print(summarise(episodes))
    return 0


def _write(args: argparse.Namespace, episodes: list[Episode], planned: int) -> None:
    """Write the table (``--markdown``) and the episodes (``--json``) measured so far, of ``planned``."""
    if args.markdown:
        seeds = f"seeds {args.seed}..{args.seed + args.scenes - 1}"
        done = "" if len(episodes) == planned else f" (in progress: {len(episodes)} of {planned} episodes)"
        args.markdown.write_text(f"# v2c-eval primitives\n\n{seeds}{done}\n\n{summarise(episodes)}\n")
    if args.json:
        args.json.write_text(json.dumps([asdict(e) for e in episodes], indent=2))


if __name__ == "__main__":
    sys.exit(main())
