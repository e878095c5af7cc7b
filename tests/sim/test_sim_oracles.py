"""The demonstrators: meaningfully different behaviour, and flaws only where a human would have them."""

from __future__ import annotations

import numpy as np
import pytest

from idipsc.sim.metrics import summarize
from idipsc.sim.oracles import JITTER, MAX_DELAY_STEPS, Greedy, Nice, make_oracle
from idipsc.sim.runner import run_trial, run_trials
from idipsc.sim.scenarios import HumanSpec, staged
from idipsc.sim.state import observe
from idipsc.sim.world import World


def actions_of(policy: str, seed: int, trials: int, humans: int) -> set[str]:
    done = run_trials(policy, seed=seed, trials=trials, humans=humans, record=True, time_limit=30.0)
    return {s.next for t in done for s in t.steps}


def test_greedy_passes_nice_follows_and_never_passes() -> None:
    greedy = actions_of("greedy", 1, 3, 8)
    nice = actions_of("nice", 1, 3, 8)
    assert "Pass" in greedy
    assert "Pass" not in nice and {"Follow", "Halt"} <= nice


def test_nice_is_slower_and_less_to_blame_than_greedy() -> None:
    nice = summarize([t.result for t in run_trials("nice", seed=2, trials=8, humans=10)])
    greedy = summarize([t.result for t in run_trials("greedy", seed=2, trials=8, humans=10)])
    assert nice.time_to_goal is not None and greedy.time_to_goal is not None
    # Margins as measured once walkers stopped freezing in front of a waiting robot (21.5 s vs 19.8 s,
    # blame 0.157 vs 0.166): before, Nice's long standstills beside frozen walkers padded both.
    assert nice.time_to_goal > greedy.time_to_goal + 1.0
    assert nice.blame < greedy.blame
    assert nice.collisions <= greedy.collisions


def test_door_halts_at_the_closed_door_and_goes_when_it_opens() -> None:
    scenario = staged(door_x=12.0, door_delay=4.0)
    door = run_trial(make_oracle("door"), scenario, record=True)
    assert door.result.success and door.result.door_collisions == 0
    halted = [s for s in door.steps if s.next == "Halt"]
    assert halted and all(s.frame.door_closed for s in halted[:-1])
    nice = run_trial(make_oracle("nice"), scenario).result
    assert nice.door_collisions == 1 and not nice.success


def test_a_slower_human_ahead_is_followed_by_nice_and_passed_by_greedy() -> None:
    world = World(staged((HumanSpec(2.6, 0.0, 1, 0.8, 0.0),)))  # 1.6 m ahead, catching up
    world.robot_vel = np.array([1.5, 0.0])
    state = observe(world).state
    assert Nice()("GoAlone", state) == "Follow"
    assert Greedy()("GoAlone", state) == "Pass"


def test_flaws_are_drawn_per_episode_within_their_ranges() -> None:
    exact = Nice()
    seen_delays = set()
    for seed in range(40):
        o = Nice(noisy=True)
        o.reset(np.random.default_rng(seed))
        for key, value in Nice.NOMINAL.items():
            assert abs(o.th[key] - value) <= JITTER * abs(value) + 1e-12
        assert 0.02 <= o.flip <= 0.05
        seen_delays.add(o.delay_steps)
    assert seen_delays == set(range(MAX_DELAY_STEPS + 1))
    exact.reset(np.random.default_rng(0))  # not noisy: nothing changes
    assert exact.th == Nice.NOMINAL and exact.flip == 0.0 and exact.delay_steps == 0


def test_slips_happen_only_near_a_boundary() -> None:
    far = World(staged((HumanSpec(12.0, 0.0, -1, 1.0, 0.0),)))  # 11 m away: nothing to decide
    near = World(staged((HumanSpec(1.0 + 3.5, 0.0, 1, 0.8, 0.0),)))  # right at Nice's follow distance
    near.robot_vel = np.array([1.5, 0.0])
    s_far, s_near = observe(far).state, observe(near).state
    o = Nice(noisy=True)
    o.reset(np.random.default_rng(1))
    o.th = dict(Nice.NOMINAL)
    o.flip = 0.5  # exaggerated, so slips show up in a few hundred decisions
    assert {o("GoAlone", s_far) for _ in range(300)} == {"GoAlone"}
    assert {o("GoAlone", s_near) for _ in range(300)} == {"GoAlone", "Follow"}


def test_unknown_oracle() -> None:
    with pytest.raises(ValueError, match="unknown oracle"):
        make_oracle("polite")
