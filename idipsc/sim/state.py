"""The socnav state of DEMOS.md, computed from the world in the robot's frame every control step."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from idipsc.sim.world import HALF_WIDTH, World

FloatArray = npt.NDArray[np.float64]

N_HUMANS = 3
# An absent human: far ahead and at rest, so that distance tests read "nobody there" and nothing is NaN.
ABSENT_POS = (100.0, 0.0)
# With no door in the scenario the state shows an open door equally far away.
NO_DOOR_POS = (100.0, 0.0)


@dataclass(frozen=True, slots=True)
class Observation:
    """The policy's state dict and, for the controllers, which world humans it shows (nearest first)."""

    state: dict[str, object]
    ahead: tuple[int, ...]


def rotation(heading: float) -> FloatArray:
    """The matrix taking world-frame vectors (as rows, `v @ R`) into the robot frame."""
    c, s = math.cos(heading), math.sin(heading)
    # Row-vector form of R(-heading): x' = c·x + s·y, y' = -s·x + c·y.
    return np.array([[c, -s], [s, c]], dtype=np.float64)


def to_robot_frame(world: World, points: FloatArray) -> FloatArray:
    """World points (n, 2) in the robot frame: robot at the origin, x along its heading."""
    return np.asarray((points - world.robot_pos) @ rotation(world.heading), dtype=np.float64)


def nearest_ahead(world: World) -> tuple[tuple[int, ...], FloatArray, FloatArray]:
    """The up to three nearest humans ahead (robot-frame x > 0): world indices, robot-frame pos and vel."""
    if world.n_humans == 0:
        empty = np.zeros((0, 2))
        return (), empty, empty
    rot = rotation(world.heading)
    rel = (world.human_pos - world.robot_pos) @ rot
    ahead = np.flatnonzero(rel[:, 0] > 0.0)
    if ahead.size == 0:
        empty = np.zeros((0, 2))
        return (), empty, empty
    dist = np.einsum("ij,ij->i", rel[ahead], rel[ahead])
    # A stable sort: equal distances keep world order, so the choice never depends on anything else.
    order = ahead[np.argsort(dist, kind="stable")][:N_HUMANS]
    return tuple(int(i) for i in order), rel[order], world.human_vel[order] @ rot


def observe(world: World) -> Observation:
    """The state a policy sees now (DEMOS.md `state`: SI units, robot frame, never NaN)."""
    rot = rotation(world.heading)
    goal = (world.goal - world.robot_pos) @ rot
    target = (world.local_target() - world.robot_pos) @ rot
    robot_vel = world.robot_vel @ rot
    idx, pos, vel = nearest_ahead(world)
    human_pos = pos.tolist()
    human_vel = vel.tolist()
    present = [True] * len(idx)
    while len(human_pos) < N_HUMANS:
        human_pos.append(list(ABSENT_POS))
        human_vel.append([0.0, 0.0])
        present.append(False)
    if world.door_x is None:
        door_pos = list(NO_DOOR_POS)
    else:
        # The nearest point of the door line: its distance is how far the robot is from the door.
        y = min(max(float(world.robot_pos[1]), -HALF_WIDTH), HALF_WIDTH)
        door_pos = ((np.array([world.door_x, y]) - world.robot_pos) @ rot).tolist()
    state: dict[str, object] = {
        "goal": goal.tolist(),
        "target": target.tolist(),
        "robot_vel": robot_vel.tolist(),
        "human_pos": human_pos,
        "human_vel": human_vel,
        "human_present": present,
        "door_open": world.door_open,
        "door_pos": door_pos,
    }
    return Observation(state, idx)

