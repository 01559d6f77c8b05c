"""The executor's plant in simulation: v2c_sim's RobotPlant behind the executor's Plant protocol.

Only v2c_sim touches PyBullet; this adapter converts configurations (the controller's body model:
free-flyer base + 30 body joints, by joint name) and steps the world. Hand synergies go to the
plant's finger servos. The hand closes physically: an object between the fingers stops them short
of their synergy targets, as on a SoftHand. As soon as a closing hand's fingers press on an object
from opposing sides (palm or thumb against a finger, :class:`v2c_sim.grasp.Grasps`), the object
is fixed to the palm at its relative pose then; waiting for the fingers to stall lets the soft
contacts squeeze a round object out of the hand first. From then on the fingers stay where they
touched it (their targets are their positions at that moment) until the hand opens: closing on
against an object the constraint holds, they squeezed it at up to 540 N, and PyBullet turned the
fight between the squeezing contacts and the constraint into a wrench on the robot that no body
applied: the centre of pressure under the soles moved 13 cm behind the centre of mass the moment
the squeeze built up (pour, right hand, seed 4046), and in the pour's tilt, with the arm far
out, the robot tipped over backwards on its heels (pour right 4015, left 4041). The constraint
is removed when the hand opens: once an opening hand no longer pinches the object (or is below
``closing``), so the fingers' contact forces have eased off and do not fling it. A hand feels a grasp while it holds
an object that way.
"""

from __future__ import annotations

import numpy as np

from robot_description import humanoid as H
from v2c_executor.wbc.model import KinematicModel
from v2c_sim.grasp import Grasps


class SimPlant:
    """Drives a :class:`v2c_sim.plant.RobotPlant`.

    Args:
        plant: the simulated robot (in its world).
        robot: the controller's kinematic model (for joint names and configuration layout).
        closing: a hand commanded to at least this synergy (0 open .. 1 closed) is closing and
            takes hold of what its fingers pinch.
    """

    def __init__(self, plant, robot: KinematicModel, closing: float = 0.3) -> None:
        self.plant = plant
        self.robot = robot
        self.closing = closing
        self.grasps = Grasps(plant)
        self.synergy: dict[str, float] = {}
        self._opening: set[str] = set()
        self._holding: dict[str, dict[str, float]] = {}  # side → finger targets while it holds
        names = plant.joint_names
        self._q_index = np.concatenate([np.arange(7), 7 + np.array([names.index(n) for n in robot.joint_names])])
        self._step = plant.world.config.time_step

    @property
    def time(self) -> float:
        """World time (s)."""
        return self.plant.world.time

    def configuration(self) -> np.ndarray:
        return self.plant.pinocchio_configuration()[self._q_index]

    def command(self, q: np.ndarray, synergy: dict[str, float]) -> None:
        self.plant.set_joint_position_targets(dict(zip(self.robot.joint_names, q[7:].tolist(), strict=True)))
        for side, s in synergy.items():
            if s < self.synergy.get(side, 0.0):
                self._opening.add(side)
            elif s > self.synergy.get(side, 0.0):
                self._opening.discard(side)
            if side in self._holding and side not in self._opening:
                self.plant.set_joint_position_targets(self._holding[side])
            else:
                self.plant.set_hand(side, s)
        self.synergy.update(synergy)

    def advance(self, dt: float) -> None:
        self.plant.step(max(1, round(dt / self._step)))
        for side, s in self.synergy.items():
            body = self.grasps.held(side)
            if body is None and s >= self.closing and side not in self._opening:
                for other in self.grasps.touching(side):
                    if self.grasps.attach(side, other)[0]:
                        self._holding[side] = self._fingers(side)
                        self.plant.set_joint_position_targets(self._holding[side])
                        break
            elif (
                body is not None
                and side in self._opening
                and (s < self.closing or not self.grasps.opposing_contact(side, body))
            ):
                self.grasps.detach(side)
                self._holding.pop(side, None)

    def _fingers(self, side: str) -> dict[str, float]:
        """The hand's finger joint positions now (rad), by joint name."""
        names, q = self.plant.joint_names, self.plant.joint_state().positions
        return {n: float(q[names.index(n)]) for n in H.hand_synergy(side, 0.0)}

    def grasped(self, side: str) -> bool:
        return self.grasps.held(side) is not None

    def hand_contact(self, side: str) -> tuple[float, str]:
        """Contact force (N) on the hand from anything but the object it holds, and the name of
        the body pressing hardest (its label in the world, e.g. ``bowl`` or ``table``; ``""`` when
        nothing touches it or the body has no label)."""
        forces = self.grasps.external_contacts(side)
        if not forces:
            return 0.0, ""
        body = max(forces, key=lambda b: forces[b])
        name = next((lb.name for lb in self.plant.world.labelled if lb.body == body), "")
        return sum(forces.values()), name
