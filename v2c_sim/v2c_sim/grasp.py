"""Grasping by contact: which hand links touch an object, whether they touch it from opposing
sides, and a fixed constraint that holds the object once they do.

A hand holds an object through its finger contacts; friction alone lets a heavy object creep out
of PyBullet's soft contacts, so once the fingers touch the object on opposing sides (a contact on
the palm or thumb, another on a finger, with roughly opposed normals) the object may be fixed to
the palm at its current relative pose (``p.JOINT_FIXED``). The constraint is refused without such
contacts and removed when the hand opens (:meth:`Grasps.detach`).

Contact normals are world-frame unit vectors pointing from the object towards the hand link
(PyBullet's ``contactNormalOnB`` with the object as body B).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as pb

from robot_description import humanoid as H
from v2c_sim.plant import RobotPlant
from v2c_sim.world import World

OPPOSED_COS = -0.5
"""Two contact normals count as opposed when their dot product is at most this (within 60° of
antiparallel)."""


@dataclass(frozen=True)
class Contact:
    """One contact between a hand link and an object.

    Attributes:
        link: the hand link's name (e.g. ``"right_index_2_link"``).
        point: contact point on the object (world, m).
        normal: unit normal from the object towards the hand link (world).
        force: normal force (N).
    """

    link: str
    point: np.ndarray
    normal: np.ndarray
    force: float


def hand_links(side: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(palm side, finger side) link names of one hand: the palm and the thumb's phalanges, then
    the other fingers' phalanges."""
    if side not in H.SIDES:
        raise ValueError(f"side must be one of {H.SIDES}, got {side!r}")
    thumb = tuple(f"{side}_thumb_{k}_link" for k in (1, 2))
    fingers = tuple(f"{side}_{f}_{k}_link" for f in H.FINGERS if f != "thumb" for k in (1, 2))
    return (f"{side}_palm", *thumb), fingers


class Grasps:
    """Contact sensing and grasp constraints for both hands of a robot plant.

    Args:
        plant: the robot whose hands grasp.
        opposed_cos: dot-product bound below which two contact normals are opposed.
        light_mass: bodies whose base is lighter than this (kg) are not obstacles to
            :meth:`external_contacts`: the 2 g spheres of a pour, caught between the fingers and the
            container, pressed on the hand with 170 N of solver force.
    """

    def __init__(self, plant: RobotPlant, opposed_cos: float = OPPOSED_COS, light_mass: float = 0.01) -> None:
        if not -1.0 <= opposed_cos < 0.0:
            raise ValueError(f"opposed_cos must be in [-1, 0), got {opposed_cos}")
        self.plant = plant
        self.opposed_cos = opposed_cos
        self.light_mass = light_mass
        self._constraints: dict[str, tuple[int, int]] = {}  # side → (constraint id, object body)
        self._mass: dict[int, float] = {}

    @property
    def _client(self) -> int:
        return self.plant.world.client

    def finger_contacts(self, side: str, body: int) -> list[Contact]:
        """Every contact between one hand (palm and phalanges) and any link of ``body``."""
        palm_side, finger_side = hand_links(side)
        out = []
        for name in palm_side + finger_side:
            points = pb.getContactPoints(
                self.plant.body, body, linkIndexA=self.plant.link_index(name), physicsClientId=self._client
            )
            out += [Contact(name, np.asarray(cp[6]), np.asarray(cp[7]), float(cp[9])) for cp in points]
        return out

    def touching(self, side: str) -> list[int]:
        """Bodies other than the robot touching one hand, in increasing body id."""
        bodies: set[int] = set()
        for name in sum(hand_links(side), ()):
            for cp in pb.getContactPoints(
                self.plant.body, linkIndexA=self.plant.link_index(name), physicsClientId=self._client
            ):
                if cp[2] != self.plant.body:
                    bodies.add(cp[2])
        return sorted(bodies)

    def external_contacts(self, side: str) -> dict[int, float]:
        """Body → total normal force (N) it puts on one hand (palm, phalanges, wrist), for bodies
        other than the robot, the object the hand holds and bodies lighter than ``light_mass``:
        what the hand bumps into."""
        held = self.held(side)
        forces: dict[int, float] = {}
        for name in (*sum(hand_links(side), ()), f"{side}_wrist_link"):
            for cp in pb.getContactPoints(
                self.plant.body, linkIndexA=self.plant.link_index(name), physicsClientId=self._client
            ):
                if cp[2] not in (self.plant.body, held) and self._base_mass(cp[2]) >= self.light_mass:
                    forces[cp[2]] = forces.get(cp[2], 0.0) + float(cp[9])
        return forces

    def _base_mass(self, body: int) -> float:
        """Mass (kg) of a body's base link (cached; bodies do not change mass)."""
        if body not in self._mass:
            self._mass[body] = float(pb.getDynamicsInfo(body, -1, physicsClientId=self._client)[0])
        return self._mass[body]

    def opposing_contact(self, side: str, body: int) -> bool:
        """True when the hand presses on ``body`` (normal force > 0) on its palm side (palm or
        thumb) and on its finger side with normals at most ``opposed_cos`` apart (dot product),
        i.e. pinching it."""
        palm_side, _ = hand_links(side)
        contacts = [c for c in self.finger_contacts(side, body) if c.force > 0.0]
        a = [c.normal for c in contacts if c.link in palm_side]
        b = [c.normal for c in contacts if c.link not in palm_side]
        if not a or not b:
            return False
        return float(np.min(np.asarray(a) @ np.asarray(b).T)) <= self.opposed_cos

    def attach(self, side: str, body: int) -> tuple[bool, str]:
        """Fix ``body`` to the hand's palm at their current relative pose.

        Returns:
            (True, "") when attached; (False, reason) when refused: the hand already holds
            something, the body is fixed (zero mass) or is the robot, or the fingers do not
            touch it from opposing sides.
        """
        c = self._client
        if side in self._constraints:
            return False, f"the {side} hand already holds body {self._constraints[side][1]}"
        if body == self.plant.body:
            return False, "the robot cannot hold itself"
        if pb.getDynamicsInfo(body, -1, physicsClientId=c)[0] <= 0.0:
            return False, f"body {body} is fixed (zero mass)"
        if not self.opposing_contact(side, body):
            return False, f"the {side} fingers do not touch body {body} on opposing sides"
        palm = self.plant.link_index(f"{side}_palm")
        # constraint frames are relative to the links' centre-of-mass frames
        state = pb.getLinkState(self.plant.body, palm, computeForwardKinematics=True, physicsClientId=c)
        obj_pos, obj_orn = pb.getBasePositionAndOrientation(body, physicsClientId=c)
        inv_pos, inv_orn = pb.invertTransform(state[0], state[1])
        rel_pos, rel_orn = pb.multiplyTransforms(inv_pos, inv_orn, obj_pos, obj_orn)
        cid = pb.createConstraint(
            self.plant.body,
            palm,
            body,
            -1,
            pb.JOINT_FIXED,
            [0.0, 0.0, 0.0],
            rel_pos,
            [0.0, 0.0, 0.0],
            parentFrameOrientation=rel_orn,
            childFrameOrientation=[0.0, 0.0, 0.0, 1.0],
            physicsClientId=c,
        )
        self._constraints[side] = (cid, body)
        return True, ""

    def detach(self, side: str) -> bool:
        """Remove the hand's grasp constraint; False when it held nothing."""
        entry = self._constraints.pop(side, None)
        if entry is None:
            return False
        pb.removeConstraint(entry[0], physicsClientId=self._client)
        return True

    def held(self, side: str) -> int | None:
        """Body id fixed to the hand, or None."""
        entry = self._constraints.get(side)
        return None if entry is None else entry[1]


def spawn_particles(
    world: World,
    container: np.ndarray,
    inner_radius: float,
    bottom: float,
    count: int = 32,
    radius: float = 0.006,
    mass: float = 0.002,
) -> list[int]:
    """Fill a container with small spheres standing in for a liquid or grains (poured with it).

    The spheres are stacked in rings inside the cylinder of ``inner_radius`` (m) above the
    container's inner bottom, ``bottom`` m above the container frame ``container`` (4×4, world,
    z up), one sphere diameter plus 1 mm apart; step the world a little so they settle.

    Args:
        world: the world to spawn in.
        container: the container's frame (world ← container).
        inner_radius: radius of the container's inside (m).
        bottom: height of the inner bottom above the container frame (m).
        count: number of spheres.
        radius: sphere radius (m).
        mass: sphere mass (kg).

    Returns:
        the spheres' body ids.
    """
    if count < 1 or radius <= 0.0 or inner_radius < 1.5 * radius:
        raise ValueError(f"cannot put {count} spheres of radius {radius} m in a container of radius {inner_radius} m")
    c = world.client
    pitch = 2 * radius + 0.001
    local: list[tuple[float, float]] = [(0.0, 0.0)]
    ring = 1
    while ring * pitch + radius <= inner_radius:
        n = int(2 * np.pi * ring)  # circumference / pitch, rounded down
        local += [
            (ring * pitch * np.cos(2 * np.pi * k / n), ring * pitch * np.sin(2 * np.pi * k / n)) for k in range(n)
        ]
        ring += 1
    shape = pb.createCollisionShape(pb.GEOM_SPHERE, radius=radius, physicsClientId=c)
    visual = pb.createVisualShape(pb.GEOM_SPHERE, radius=radius, rgbaColor=[0.3, 0.5, 0.95, 1.0], physicsClientId=c)
    bodies = []
    for k in range(count):
        x, y = local[k % len(local)]
        z = bottom + radius + 0.001 + (k // len(local)) * pitch
        pos = (container @ np.array([x, y, z, 1.0]))[:3]
        bodies.append(pb.createMultiBody(mass, shape, visual, basePosition=pos.tolist(), physicsClientId=c))
    return bodies
