"""Metrics exactly as EVALUATION.md defines them, on hand-made situations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from idipsc.demos.examples import Examples
from idipsc.domain import SOCNAV
from idipsc.sim.metrics import Accumulator, TrialResult, satisfaction, summarize
from idipsc.sim.scenarios import HumanSpec, staged
from idipsc.sim.world import World


def test_force_and_blame_of_the_closest_human() -> None:
    humans = (HumanSpec(3.0, 0.0, -1, 1.0, 0.0), HumanSpec(6.0, 0.0, -1, 1.0, 0.0))
    world = World(staged(humans, start=(1.0, 0.0)))
    world.robot_vel = np.array([0.9, 0.0])
    acc = Accumulator()
    acc.update(world)
    d = 2.0  # the nearer human decides
    assert acc.force == pytest.approx(2.1 * math.exp((0.35 + 0.3 - d) / 0.3))
    assert acc.blame == pytest.approx((0.9 / 1.5) * math.exp(-d / 1.0))
    assert acc.min_distance == pytest.approx(d)
    world.robot_vel = np.zeros(2)
    acc.update(world)  # standing still: no blame, the same force
    assert acc.blame == pytest.approx((0.9 / 1.5) * math.exp(-d) / 2)
    assert acc.force == pytest.approx(2.1 * math.exp((0.65 - d) / 0.3))


def test_no_humans_no_force_no_distance() -> None:
    acc = Accumulator()
    acc.update(World(staged()))
    assert acc.force == 0.0 and acc.blame == 0.0 and math.isinf(acc.min_distance)


def _result(success: bool, time: float | None, collisions: int, force: float) -> TrialResult:
    return TrialResult(0, 0, "hallway", 1, "left", "left", success, time is not None, collisions, collisions,
                       0, 0, time, time or 60.0, force, force / 2, 1.0, 100)


def test_summary_means_and_rates() -> None:
    s = summarize([_result(True, 20.0, 0, 0.1), _result(False, None, 0, 0.3), _result(False, 30.0, 2, 0.2)])
    assert s.trials == 3 and s.success_rate == pytest.approx(1 / 3)
    assert s.time_to_goal == pytest.approx(25.0) and s.reached == 2  # over the trials that got there
    assert s.collisions == 2 and s.trials_with_collision == 1
    assert s.force == pytest.approx(0.2) and s.blame == pytest.approx(0.1)


def test_demonstration_satisfaction() -> None:
    n = 4
    inputs = {s.name: np.zeros((n, *s.shape), dtype=np.bool_ if s.kind == "bool" else np.float64)
              for s in SOCNAV.inputs}
    ex = Examples(SOCNAV, inputs, np.array([0, 0, 1, 1]), np.array([0, 1, 1, 0]), np.zeros(n, dtype=np.int64),
                  np.arange(n, dtype=np.float64), np.ones(n), ("x",) * n)
    assert satisfaction(lambda prev, state: prev, ex) == 0.5  # "always stay" gets the two stays
