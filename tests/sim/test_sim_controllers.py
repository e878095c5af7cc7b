"""Each action's controller does what its name says: Halt, Follow, Pass, GoAlone."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import cast

import numpy as np

from idipsc.sim import controllers
from idipsc.sim.runner import run_trial
from idipsc.sim.scenarios import HumanSpec, staged
from idipsc.sim.state import observe
from idipsc.sim.world import A_MAX, HUMAN_RADIUS, ROBOT_RADIUS, V_MAX, World


def run(world: World, action: str, seconds: float) -> list[tuple[float, float, float]]:
    """Drive with one action; (x, y, speed) of the robot after every control step."""
    mem = controllers.Memory()
    out = []
    for _ in range(round(seconds * 10)):
        obs = observe(world)
        world.step(controllers.command(action, world, obs, mem))
        out.append((float(world.robot_pos[0]), float(world.robot_pos[1]), float(np.hypot(*world.robot_vel))))
    return out


def test_goalone_drives_at_full_speed_toward_the_target() -> None:
    world = World(staged())
    track = run(world, "GoAlone", 3.0)
    assert abs(track[-1][2] - V_MAX) < 1e-9
    assert all(abs(y) < 1e-9 for _, y, _ in track)


def test_halt_stops_within_the_braking_distance() -> None:
    world = World(staged())
    run(world, "GoAlone", 3.0)
    v0 = float(np.hypot(*world.robot_vel))
    x0 = float(world.robot_pos[0])
    track = run(world, "Halt", 3.0)
    stop = next(i for i, (_, _, v) in enumerate(track) if v < 1e-9)
    assert abs(v0 - V_MAX) < 1e-9
    assert (stop + 1) * 0.1 <= v0 / A_MAX + 0.1 + 1e-9  # stopped as soon as the deceleration limit allows
    assert track[-1][0] - x0 <= v0**2 / (2 * A_MAX) + 1e-9
    assert track[-1][0] - x0 > 0.9 * v0**2 / (2 * A_MAX)  # it did brake at (not far below) A_MAX
    assert track[-1][2] == 0.0


def test_follow_keeps_the_gap_behind_a_slower_human_at_its_speed() -> None:
    human = HumanSpec(x=6.0, y=0.0, direction=1, speed=1.0, lane=0.0)
    world = World(staged((human,)))
    run(world, "Follow", 15.0)
    gap = float(world.human_pos[0, 0] - world.robot_pos[0]) - (ROBOT_RADIUS + HUMAN_RADIUS)
    assert abs(gap - controllers.FOLLOW_GAP) < 0.1
    assert abs(float(world.robot_vel[0]) - float(world.human_vel[0, 0])) < 0.05
    assert abs(float(world.robot_vel[0]) - 1.0) < 0.1
    assert world.collision_count == 0


def test_follow_falls_in_behind_a_human_in_another_lane() -> None:
    human = HumanSpec(x=6.0, y=-0.8, direction=1, speed=1.0, lane=-0.8)
    world = World(staged((human,)))
    run(world, "Follow", 15.0)
    assert abs(float(world.robot_pos[1] - world.human_pos[0, 1])) < 0.1


def test_follow_without_anyone_ahead_is_goalone() -> None:
    world = World(staged())
    track = run(world, "Follow", 3.0)
    assert abs(track[-1][2] - V_MAX) < 1e-9


def _vec(state: Mapping[str, object], key: str, i: int) -> tuple[float, float]:
    v = cast(Sequence[Sequence[float]], state[key])[i]
    return float(v[0]), float(v[1])


def passer(prev: str, state: Mapping[str, object]) -> str:
    """GoAlone until a human is 3 m ahead, then Pass for good (the controller returns once clear)."""
    present = cast(Sequence[bool], state["human_present"])
    if prev == "GoAlone" and present[0] and math.hypot(*_vec(state, "human_pos", 0)) < 3.0:
        return "Pass"
    return prev


def test_pass_overtakes_a_slower_human_on_the_free_side() -> None:
    slow = HumanSpec(x=6.0, y=0.0, direction=1, speed=0.6, lane=0.0)
    # Someone further up the left side: the right side is the free one.
    blocker = HumanSpec(x=9.0, y=1.1, direction=1, speed=0.6, lane=1.1)
    trial = run_trial(passer, staged((slow, blocker)), record=True)
    frames = [s.frame for s in trial.steps]
    assert trial.result.success and trial.result.collisions == 0
    # Beside the slow human (same x) the robot was well to its right.
    beside = [f for f in frames if abs(f.robot[0] - f.humans[0][0]) < 0.3]
    assert beside and all(f.robot[1] - f.humans[0][1] < -(ROBOT_RADIUS + HUMAN_RADIUS) for f in beside)
    # It sped up to v_max to get past, then went back to its lane (the goal is on y = 0).
    assert max(math.hypot(*f.robot_vel) for f in beside) > V_MAX - 0.05
    assert abs(frames[-1].robot[1]) < 0.5
    # And it was much faster than the 0.6 m/s human it overtook.
    assert trial.result.time_to_goal is not None and trial.result.time_to_goal < 24.0


def test_pass_chooses_the_left_when_the_right_is_taken() -> None:
    slow = HumanSpec(x=6.0, y=0.0, direction=1, speed=0.6, lane=0.0)
    blocker = HumanSpec(x=9.0, y=-1.1, direction=1, speed=0.6, lane=-1.1)
    world = World(staged((slow, blocker), start=(3.5, 0.0)))
    obs = observe(world)
    mem = controllers.switch("Pass", world, obs)
    assert mem.leader == 0 and mem.side == 1.0
