"""The social baseline: a robot driven by the humans' own social force model (it yields to everyone)."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from idipsc.sim import humans as sf
from idipsc.sim.metrics import Accumulator, TrialResult, result
from idipsc.sim.scenarios import Scenario
from idipsc.sim.world import DT_CONTROL, DT_PHYSICS, HALF_WIDTH, HUMAN_RADIUS, ROBOT_RADIUS, V_MAX, World

FloatArray = npt.NDArray[np.float64]

SOCIAL = "social"


def desired(world: World) -> FloatArray:
    """The robot's preferred velocity: v_max toward GoAlone's local target (the humans aim at their lane)."""
    d = world.local_target() - world.robot_pos
    n = math.hypot(float(d[0]), float(d[1]))
    return np.zeros(2) if n < 1e-9 else d * (V_MAX / n)


def social_command(world: World) -> FloatArray:
    """The velocity the social force model gives the robot one control period from now.

    The robot is agent 0 of its own force computation (so `interaction` skips its self-interaction on the
    diagonal) and every human is another agent; walls and a closed door repel it exactly as they repel
    the humans, and the driving term relaxes toward its preferred velocity with the humans' τ. The world
    then tracks this velocity under the robot's acceleration limit.
    """
    pos = world.robot_pos[None, :]
    vel = world.robot_vel[None, :]
    if world.n_humans:
        agent_pos = np.vstack((pos, world.human_pos))
        agent_vel = np.vstack((vel, world.human_vel))
    else:
        agent_pos, agent_vel = pos, vel
    radius = np.full(agent_pos.shape[0], HUMAN_RADIUS)
    radius[0] = ROBOT_RADIUS
    door = world.door_x if world.door_closed else None
    want = desired(world)[None, :]
    # Blocked, it sidesteps harder, as blocked humans do (it keeps to no lane, so it has none to move).
    blocked = sf.blockage(vel, want / max(math.hypot(float(want[0, 0]), float(want[0, 1])), 1e-9), np.array([V_MAX]))
    acc = sf.interaction(pos, vel, want, ROBOT_RADIUS, agent_pos, agent_vel, radius, HALF_WIDTH, door, blocked)
    acc = acc + (want - vel) / sf.TAU
    cmd: FloatArray = world.robot_vel + acc[0] * DT_CONTROL
    speed = math.hypot(float(cmd[0]), float(cmd[1]))
    return cmd * (V_MAX / speed) if speed > V_MAX else cmd


def run_social(scenario: Scenario, *, trial: int = 0, seed: int = 0) -> TrialResult:
    """One trial with the social controller, scored exactly as `idipsc.sim.runner.run_trial` scores one.

    The runner only knows the four socnav actions, so this is the same loop (step, accumulate, stop at the
    goal or the time limit) with the action controllers replaced by `social_command`.
    """
    world = World(scenario)
    acc = Accumulator()
    limit = round(scenario.time_limit / DT_PHYSICS)
    while world.ticks < limit:
        world.step(social_command(world))
        acc.update(world)
        if world.reached:
            break
    return result(world, acc, trial=trial, seed=seed)
