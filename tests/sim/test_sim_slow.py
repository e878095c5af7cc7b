"""Whole-series checks over the 40 configurations (slow): the demonstrators differ as EVALUATION.md says."""

from __future__ import annotations

import pytest

from idipsc.sim.metrics import summarize
from idipsc.sim.record import record
from idipsc.sim.runner import run_trials
from idipsc.sim.scenarios import CONFIGURATIONS

pytestmark = pytest.mark.slow


def test_over_all_configurations_nice_is_slow_and_safe_greedy_fast() -> None:
    n = len(CONFIGURATIONS)
    nice = summarize([t.result for t in run_trials("nice", seed=0, trials=n, jobs=2)])
    greedy = summarize([t.result for t in run_trials("greedy", seed=0, trials=n, jobs=2)])
    goalone = summarize([t.result for t in run_trials("goalone", seed=0, trials=n, jobs=2)])
    assert nice.time_to_goal is not None and greedy.time_to_goal is not None
    assert goalone.time_to_goal is not None
    assert nice.time_to_goal > greedy.time_to_goal + 2.0
    assert greedy.time_to_goal < goalone.time_to_goal + 2.0  # Greedy costs little time over GoAlone
    assert nice.blame < 0.85 * greedy.blame < 0.85 * goalone.blame
    assert nice.collisions == 0 and nice.success_rate >= 0.9


def test_door_demonstrator_succeeds_where_nice_and_greedy_fail() -> None:
    door_trials = run_trials("door", kind="door", seed=0, trials=20, jobs=2)
    door = summarize([t.result for t in door_trials])
    nice = summarize([t.result for t in run_trials("nice", kind="door", seed=0, trials=20, jobs=2)])
    greedy = summarize([t.result for t in run_trials("greedy", kind="door", seed=0, trials=20, jobs=2)])
    # The door demonstrator never drives into the door; what it still loses is Nice's slowness in a crowd.
    assert door.success_rate >= 0.8 and all(t.result.door_collisions == 0 for t in door_trials)
    # without a door rule only a door that happens to open just as the robot arrives lets it through
    assert nice.success_rate <= 0.2 and greedy.success_rate <= 0.2


def test_demonstration_sets_have_the_paper_s_proportions() -> None:
    nice = record("nice", 20, seed=1).examples
    greedy = record("greedy", 20, seed=1).examples
    assert len(nice) > 1.2 * len(greedy)  # Nice takes longer: more timesteps for the same episodes
    greedy_passes = int((greedy.next == 3).sum())
    assert greedy_passes > 0 and int((nice.next == 3).sum()) == 0
