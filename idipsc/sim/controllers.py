"""The four socnav actions as velocity controllers: GoAlone, Halt, Follow, Pass."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from idipsc.sim.scenarios import LENGTH
from idipsc.sim.state import Observation
from idipsc.sim.world import A_MAX, GOAL_TOLERANCE, HALF_WIDTH, HUMAN_RADIUS, ROBOT_RADIUS, V_MAX, World

FloatArray = npt.NDArray[np.float64]

# Follow: this much free space between the robot's front and the leader's back.
FOLLOW_GAP = 1.2
K_GAP = 1.0  # 1/s: how fast the gap error turns into speed
K_LAT = 1.5  # 1/s: lateral tracking gain
MAX_LAT = 0.8  # m/s: lateral speed limit, so lane changes are gentle
# Pass: the side lane is this far beside the passed human (centres), and the pass ends when the human is
# this far behind the robot's centre.
PASS_OFFSET = 1.2
PASS_CLEAR = 0.8
# The robot never aims closer to a wall than this (centre): a wall margin of 0.1 m.
Y_LIMIT = HALF_WIDTH - ROBOT_RADIUS - 0.1
# … and never drives so fast toward an end wall that it could not stop this far (body) from it.
END_MARGIN = 0.1
_SIDE_BY_SIDE = ROBOT_RADIUS + HUMAN_RADIUS + 0.1
_LOOK_PAST = 4.0  # m past the passed human that must be free on the chosen side


@dataclass(slots=True)
class Memory:
    """What a controller remembers between control steps of the same action."""

    leader: int = -1  # Follow/Pass: the world index of the human being followed or passed
    side: float = 0.0  # Pass: +1 to the left (+y), -1 to the right
    done: bool = False  # Pass: the passed human is behind, the robot returns to its way

    def copy(self) -> Memory:
        return Memory(self.leader, self.side, self.done)


def switch(action: str, world: World, obs: Observation) -> Memory:
    """The memory an action starts with when the policy switches to it."""
    mem = Memory()
    if action == "Pass" and obs.ahead:
        mem.leader = obs.ahead[0]
        mem.side = choose_side(world, mem.leader)
    return mem


def command(action: str, world: World, obs: Observation, mem: Memory) -> FloatArray:
    """The velocity (m/s, world frame) the robot should drive at under `action` now."""
    if action == "GoAlone":
        cmd = go_alone(world)
    elif action == "Halt":
        return np.zeros(2)
    elif action == "Follow":
        cmd = follow(world, obs)
    elif action == "Pass":
        cmd = pass_(world, mem)
    else:
        raise ValueError(f"unknown action {action!r}")
    return _before_end_wall(world, cmd)


def _before_end_wall(world: World, cmd: FloatArray) -> FloatArray:
    """`cmd` with its speed along the hallway capped to what the robot can still stop from before an end
    wall, unless driving straight on would take it through the goal circle first. The goal is 1 m from
    the wall; a robot that missed the goal circle at full speed (a Pass that ends beside a human standing
    on the goal) used to drive into the wall and count a collision."""
    if abs(float(world.robot_pos[1] - world.goal[1])) < GOAL_TOLERANCE:
        return cmd
    x = float(world.robot_pos[0])
    room = max(0.0, LENGTH - ROBOT_RADIUS - END_MARGIN - x) if cmd[0] > 0 else max(0.0, x - ROBOT_RADIUS - END_MARGIN)
    limit = math.sqrt(A_MAX * room)  # braking at half the limit leaves room for a late control step
    if abs(float(cmd[0])) <= limit:
        return cmd
    return np.array([math.copysign(limit, float(cmd[0])), float(cmd[1])])


def go_alone(world: World) -> FloatArray:
    """Straight to the local target at v_max; the target is kept off the walls."""
    target = world.local_target()
    target[1] = min(max(float(target[1]), -Y_LIMIT), Y_LIMIT)
    return _toward(world.robot_pos, target, V_MAX)


def follow(world: World, obs: Observation) -> FloatArray:
    """Behind the nearest human ahead, at its speed, FOLLOW_GAP between the bodies; alone, GoAlone."""
    if not obs.ahead:
        return go_alone(world)
    i = obs.ahead[0]
    hp = world.human_pos[i]
    hv = world.human_vel[i]
    gap = float(hp[0] - world.robot_pos[0]) - (ROBOT_RADIUS + HUMAN_RADIUS)
    vx = min(max(float(hv[0]) + K_GAP * (gap - FOLLOW_GAP), 0.0), V_MAX)
    # Fall in line behind the leader only while it is well ahead: steering toward a human who is
    # nearly beside the robot would drive into them.
    vy = 0.0
    if gap > FOLLOW_GAP / 2:
        y = min(max(float(hp[1]), -Y_LIMIT), Y_LIMIT)
        vy = _clip(K_LAT * (y - float(world.robot_pos[1])), MAX_LAT)
    return np.array([vx, vy])


def pass_(world: World, mem: Memory) -> FloatArray:
    """Beside the passed human on the chosen side lane at v_max, then back toward the goal once clear."""
    i = mem.leader
    if i < 0 or mem.done:
        return go_alone(world)
    hp = world.human_pos[i]
    hv = world.human_vel[i]
    rp = world.robot_pos
    if float(rp[0] - hp[0]) > PASS_CLEAR:
        mem.done = True
        return go_alone(world)
    lane = min(max(float(hp[1]) + mem.side * PASS_OFFSET, -Y_LIMIT), Y_LIMIT)
    vy = _clip(K_LAT * (lane - float(rp[1])), MAX_LAT)
    gap = float(hp[0] - rp[0]) - (ROBOT_RADIUS + HUMAN_RADIUS)
    # Speed up only once beside the human (or still well behind it); never run into its back.
    beside = abs(float(rp[1] - hp[1])) >= _SIDE_BY_SIDE
    vx = V_MAX if beside or gap > 1.0 else min(max(float(hv[0]), 0.0), V_MAX)
    return np.array([vx, vy])


def choose_side(world: World, leader: int) -> float:
    """The side to pass `leader` on: one with room for the robot, free of other humans, nearest first."""
    hp = world.human_pos[leader]
    rx, ry = float(world.robot_pos[0]), float(world.robot_pos[1])
    best: tuple[float, float, float, float] | None = None
    for side in (1.0, -1.0):
        lane = min(max(float(hp[1]) + side * PASS_OFFSET, -Y_LIMIT), Y_LIMIT)
        room = abs(lane - float(hp[1]))
        blocked = 0.0
        for j in range(world.n_humans):
            if j == leader:
                continue
            q = world.human_pos[j]
            if rx - 1.0 <= float(q[0]) <= float(hp[0]) + _LOOK_PAST and abs(float(q[1]) - lane) < 0.8:
                blocked += 1.0
        score = (0.0 if room >= _SIDE_BY_SIDE else 1.0, blocked, abs(lane - ry), -side)
        if best is None or score < best:
            best = score
    assert best is not None
    return -best[3]


def _toward(p: FloatArray, target: FloatArray, speed: float) -> FloatArray:
    d = target - p
    n = math.hypot(float(d[0]), float(d[1]))
    if n < 1e-9:
        return np.zeros(2)
    return d * (speed / n)


def _clip(v: float, limit: float) -> float:
    return min(max(v, -limit), limit)
