"""The socnav state of staged scenes, against values computed by hand."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from idipsc.domain import SOCNAV
from idipsc.sim.scenarios import HumanSpec, staged
from idipsc.sim.state import observe
from idipsc.sim.world import LOOKAHEAD, World


# A human walking toward -x at 1 m/s on its lane has exactly that velocity at the start.
def toward(x: float, y: float, speed: float = 1.0) -> HumanSpec:
    return HumanSpec(x=x, y=y, direction=-1, speed=speed, lane=y)


def away(x: float, y: float, speed: float = 1.0) -> HumanSpec:
    return HumanSpec(x=x, y=y, direction=1, speed=speed, lane=y)


def test_keys_and_shapes_are_the_domain_inputs_and_json_clean() -> None:
    state = observe(World(staged((toward(5.0, 0.5),)))).state
    assert list(state) == [s.name for s in SOCNAV.inputs]
    for spec in SOCNAV.inputs:
        assert np.asarray(state[spec.name]).shape == spec.shape
    json.dumps(state, allow_nan=False)  # never NaN or infinite


def test_heading_along_x_three_nearest_ahead_nearest_first() -> None:
    humans = (
        toward(7.0, 1.0),  # 6.08 m
        away(3.0, -0.5, 1.5),  # 2.06 m: nearest
        toward(0.4, 0.0),  # behind the robot: not in the state
        toward(12.0, 0.0),  # 11 m: fourth nearest ahead, left out
        away(5.0, 0.0),  # 4 m
    )
    world = World(staged(humans, start=(1.0, 0.0), goal=(29.0, 0.0)))
    obs = observe(world)
    s = obs.state
    assert obs.ahead == (1, 4, 0)
    np.testing.assert_allclose(s["human_pos"], [[2.0, -0.5], [4.0, 0.0], [6.0, 1.0]], atol=1e-12)
    np.testing.assert_allclose(s["human_vel"], [[1.5, 0.0], [1.0, 0.0], [-1.0, 0.0]], atol=1e-12)
    assert s["human_present"] == [True, True, True]
    assert s["goal"] == pytest.approx([28.0, 0.0])
    assert s["target"] == pytest.approx([LOOKAHEAD, 0.0])
    assert s["robot_vel"] == pytest.approx([0.0, 0.0])
    assert s["door_open"] is True and s["door_pos"] == [100.0, 0.0]  # no door: open, far away


def test_absent_humans_sit_far_ahead_at_rest() -> None:
    s = observe(World(staged((toward(4.0, 0.0),)))).state
    assert s["human_present"] == [True, False, False]
    assert s["human_pos"][1:] == [[100.0, 0.0], [100.0, 0.0]]
    assert s["human_vel"][1:] == [[0.0, 0.0], [0.0, 0.0]]


def test_robot_frame_rotates_with_the_heading() -> None:
    # The robot at (10, 0) facing +y (left): a human at (10, 1.5) is 1.5 m straight ahead, walking -x in
    # the world, i.e. to the robot's right (-y in its frame); the goal (29, 0) is to its right.
    world = World(staged((toward(10.0, 1.5),), start=(10.0, 0.0)))
    world.heading = math.pi / 2
    world.robot_vel = np.array([0.0, 0.5])
    s = observe(world).state
    assert s["human_pos"][0] == pytest.approx([1.5, 0.0], abs=1e-12)
    assert s["human_vel"][0] == pytest.approx([0.0, 1.0], abs=1e-12)  # -x in the world is +y here
    assert s["robot_vel"] == pytest.approx([0.5, 0.0], abs=1e-12)
    assert s["goal"] == pytest.approx([0.0, -19.0], abs=1e-12)
    assert s["target"] == pytest.approx([0.0, -LOOKAHEAD], abs=1e-12)


def test_door_position_is_the_nearest_point_of_the_door_line() -> None:
    world = World(staged(start=(1.0, 0.4), goal=(29.0, 0.4), door_x=9.0))
    s = observe(world).state
    assert s["door_open"] is False
    assert s["door_pos"] == pytest.approx([8.0, 0.0])
    world.robot_pos = np.array([12.0, -0.3])  # past the door: it is behind
    assert observe(world).state["door_pos"] == pytest.approx([-3.0, 0.0])


def test_target_is_the_goal_when_it_is_near() -> None:
    world = World(staged(start=(27.5, 0.0), goal=(29.0, 0.5)))
    world.heading = 0.0  # (it starts facing the goal)
    assert observe(world).state["target"] == pytest.approx([1.5, 0.5])
