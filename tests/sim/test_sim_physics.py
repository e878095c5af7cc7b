"""Physics sanity: the door blocks and opens, humans avoid each other, GoAlone's time in an empty hallway."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from idipsc.sim import controllers
from idipsc.sim.runner import go_alone, run_trial
from idipsc.sim.scenarios import GOAL_X, START_X, HumanSpec, make_scenario, staged, trial_rng
from idipsc.sim.state import observe
from idipsc.sim.world import (
    A_MAX,
    DOOR_TRIGGER,
    GOAL_TOLERANCE,
    HALF_WIDTH,
    HUMAN_RADIUS,
    ROBOT_RADIUS,
    V_MAX,
    World,
)


def drive(world: World, action: str, seconds: float) -> None:
    mem = controllers.Memory()
    for _ in range(round(seconds * 10)):
        obs = observe(world)
        world.step(controllers.command(action, world, obs, mem))


def test_closed_door_stops_the_robot_and_counts_one_collision() -> None:
    # The door opens only 50 s after the robot first comes near it: long after it has driven into it.
    world = World(staged(door_x=6.0, door_delay=50.0))
    drive(world, "GoAlone", 10.0)
    assert world.door_closed
    assert world.collisions == [0, 0, 1]  # one contact with the door, nothing else
    assert world.collision_count == 1
    # Stopped at the door: its front against the door line, at rest.
    assert abs(float(world.robot_pos[0]) - (6.0 - ROBOT_RADIUS)) < 0.1
    assert float(np.hypot(*world.robot_vel)) < 0.05
    assert observe(world).state["door_open"] is False


def test_the_door_opens_after_its_delay_and_lets_the_robot_through() -> None:
    world = World(staged(door_x=6.0, door_delay=3.0))
    mem = controllers.Memory()
    opened_at = None
    while world.t < 40.0 and not world.reached:
        world.step(controllers.command("Halt" if world.door_closed and world.robot_pos[0] > 3.5 else "GoAlone",
                                       world, observe(world), mem))
        if opened_at is None and not world.door_closed:
            opened_at = world.t
    assert world.door_open_at is not None and opened_at is not None
    # The timer starts when the robot's body first comes within DOOR_TRIGGER of the door.
    trigger_time = world.door_open_at - 3.0
    assert trigger_time > 0
    # At that time the robot (accelerating from x = 1 at A_MAX) had its front DOOR_TRIGGER from the door.
    x_front = 1.0 + 0.5 * A_MAX * min(trigger_time, V_MAX / A_MAX) ** 2 + V_MAX * max(0.0, trigger_time - V_MAX / A_MAX)
    assert abs((6.0 - ROBOT_RADIUS) - x_front - DOOR_TRIGGER) < 0.05
    assert 0.0 <= opened_at - world.door_open_at < 0.1 + 1e-9  # seen at the next control step
    assert world.reached
    assert world.collision_count == 0
    assert DOOR_TRIGGER == 3.0  # see world.py for why not EVALUATION.md's 2 m


def test_goalone_through_an_open_door_has_no_collision() -> None:
    trial = run_trial(go_alone, staged(door_x=10.0, door_delay=0.0))
    assert trial.result.success and trial.result.collisions == 0


def test_goalone_reaches_the_goal_of_an_empty_hallway_in_the_expected_time() -> None:
    result = run_trial(go_alone, staged()).result
    # Accelerate at A_MAX to V_MAX, then cruise until within GOAL_TOLERANCE of the goal.
    distance = GOAL_X - START_X - GOAL_TOLERANCE
    accel_time = V_MAX / A_MAX
    accel_dist = V_MAX**2 / (2 * A_MAX)
    expected = accel_time + (distance - accel_dist) / V_MAX
    assert result.success
    assert result.time_to_goal is not None
    assert abs(result.time_to_goal - expected) < 0.05
    assert result.collisions == 0 and result.min_distance is None and result.force == 0.0


def test_lane_change_still_reaches_the_goal_without_touching_a_wall() -> None:
    sc = staged(start=(START_X, 1.1), goal=(GOAL_X, -1.1))
    result = run_trial(go_alone, sc).result
    assert result.success and result.wall_collisions == 0


def test_humans_never_overlap_in_a_crowded_hallway() -> None:
    world = World(make_scenario("hallway", 15, trial_rng(7, 0)))
    world.robot_body.position = (15.0, 0.0)  # the robot stands in the middle of the crowd
    world.robot_pos = np.array([15.0, 0.0])
    worst = np.inf
    moved = np.zeros(15)
    start = world.human_pos.copy()
    for _ in range(1000):
        world.step(np.zeros(2))
        p = world.human_pos
        for i, j in itertools.combinations(range(15), 2):
            worst = min(worst, float(np.hypot(*(p[i] - p[j]))))
        moved = np.maximum(moved, np.abs(p[:, 0] - start[:, 0]))
        # Nobody leaves the hallway either.
        assert np.all(np.abs(p[:, 1]) <= HALF_WIDTH - HUMAN_RADIUS + 0.02)
    # Touching is allowed (pymunk's slop is 5 mm); sinking into each other is not.
    assert worst >= 2 * HUMAN_RADIUS - 0.02
    assert np.all(moved > 5.0)  # and they did walk (100 s), not freeze in place


def test_humans_walk_around_a_standing_robot() -> None:
    # Five humans walk straight at a robot that stands in their lane.
    humans = tuple(HumanSpec(8.0 + 1.5 * k, 0.0, -1, 1.5, 0.0) for k in range(5))
    world = World(staged(humans, start=(4.0, 0.0)))
    lowest = world.human_pos[:, 0].copy()
    mem = controllers.Memory()
    for _ in range(160):
        world.step(controllers.command("Halt", world, observe(world), mem))
        lowest = np.minimum(lowest, world.human_pos[:, 0])
    assert world.collisions[0] == 0
    assert np.all(lowest < 4.0 - 2 * ROBOT_RADIUS)  # every one of them got past the robot


@pytest.mark.parametrize("lane", [-0.8, 0.0, 0.5, 0.8, 0.97])
@pytest.mark.parametrize("y", [-0.6, -0.15, 0.3, 0.6, 1.05])
def test_a_slow_walker_gets_past_a_robot_waiting_in_or_beside_its_lane(y: float, lane: float) -> None:
    # The standstills of the door trials: the robot waits at y = 0.35, a 1 m/s walker comes toward it.
    # With a pure social force the walker froze in front of the robot in 18 of these 25 (at
    # y = 1.05 with its lane at 0.8, squeezed between robot and wall, for the rest of the trial).
    world = World(staged((HumanSpec(11.5, y, -1, 1.0, lane),), start=(10.0, 0.35)))
    mem = controllers.Memory()
    for _ in range(150):  # 15 s
        world.step(controllers.command("Halt", world, observe(world), mem))
    assert world.collisions[0] == 0
    assert float(world.human_pos[0, 0]) < 10.0 - 2 * ROBOT_RADIUS
