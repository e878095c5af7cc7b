"""Reaction-delay leniency: which stays are forgiven, and that a late demonstrator's switch is learned."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from synthgen import random_socnav

from idipsc.analysis.lenient import late_stays
from idipsc.analysis.vector import decide
from idipsc.demos.examples import Examples
from idipsc.pipeline import compile_file
from idipsc.synth import ldips
from idipsc.synth.enumerate import build_features

G, H, F = 0, 1, 2  # GoAlone, Halt, Follow


def _timeline(pairs: list[tuple[int, int]], episodes: list[int]) -> Examples:
    ex = random_socnav(len(pairs), seed=0)
    return replace(ex, prev=np.array([p for p, _ in pairs], dtype=np.int64),
                   next=np.array([n for _, n in pairs], dtype=np.int64),
                   episode=np.array(episodes, dtype=np.int64))


def test_marks_the_stays_just_before_each_switch_of_that_pair_only() -> None:
    pairs = [(G, G)] * 5 + [(G, F), (F, F), (F, G), (G, G), (G, G), (G, H)]
    ex = _timeline(pairs, [0] * len(pairs))
    assert np.flatnonzero(late_stays(ex, G, F, 3)).tolist() == [2, 3, 4]
    # the band stops at the previous switch: only the two stays after F → G come before G → H
    assert np.flatnonzero(late_stays(ex, G, H, 3)).tolist() == [8, 9]
    assert np.flatnonzero(late_stays(ex, F, G, 3)).tolist() == [6]  # then the switch G → F, not a stay
    assert not late_stays(ex, G, F, 0).any()


def test_does_not_reach_into_the_previous_episode_and_follows_time_not_file_order() -> None:
    pairs = [(G, G), (G, G), (G, F), (G, G)]
    ex = _timeline(pairs, [0, 1, 1, 1])
    assert np.flatnonzero(late_stays(ex, G, F, 3)).tolist() == [1]
    shuffled = ex.subset(np.array([3, 2, 0, 1]))
    assert np.flatnonzero(late_stays(shuffled, G, F, 3)).tolist() == [3]


def _approaches(seed: int, episodes: int = 40, steps: int = 60) -> Examples:
    """Episodes where a human approaches; the demonstrator switches to Follow one to three steps after
    the distance drops below 3 m."""
    rng = np.random.default_rng(seed)
    ex = random_socnav(episodes * steps, seed=seed)
    pos = ex.inputs["human_pos"].copy()
    present = ex.inputs["human_present"].copy()
    prev, nxt = [], []
    for e in range(episodes):
        start, delay = rng.uniform(6.0, 9.0), int(rng.integers(1, 4))
        state, seen = G, None
        for k in range(steps):
            i = steps * e + k
            d = start - 0.1 * k
            pos[i, 0] = (d, 0.0)
            present[i, 0] = True
            want = state
            if state == G and d < 3.0:
                seen = k if seen is None else seen
                if k - seen >= delay:
                    want = F
            prev.append(state)
            nxt.append(want)
            state = want
    return replace(ex, inputs={**ex.inputs, "human_pos": pos, "human_present": present},
                   prev=np.array(prev, dtype=np.int64), next=np.array(nxt, dtype=np.int64),
                   episode=np.repeat(np.arange(episodes, dtype=np.int64), steps),
                   t=np.arange(episodes * steps, dtype=np.float64))


def test_a_late_demonstrator_still_teaches_its_switch() -> None:
    """Counted as negatives, the late stays outnumber the switches and the best line by count is a
    memorized patchwork; forgiven, the line fires where the demonstrator meant it to, also on new
    episodes."""
    train, test = _approaches(1), _approaches(2)
    fs = build_features(train, depth=1)
    strict, _, _ = ldips.synthesize_policy(train, fs, ldips.Options(leniency=0))
    lenient, _, _ = ldips.synthesize_policy(train, fs, ldips.Options(leniency=3))
    (rule,) = [r for s, t, r in lenient if s == "GoAlone" and t == "Follow"]
    assert rule.text.startswith(("norm(human_pos[0]) <", "human_pos[0].x <")), rule.text
    (theta,) = [p.default for p in rule.params]
    assert theta is not None and 2.85 <= theta <= 3.05  # the first step under 3 m

    def held_out_recall(rules: list[tuple[str, str, ldips.SynthResult]]) -> float:
        comp = compile_file("p.asp", text=ldips.policy_text(test.domain, rules, "// test\n"))
        assert comp.policy is not None
        switches = (test.prev == G) & (test.next == F)
        return float((decide(comp.policy, test)[switches] == F).mean())

    assert held_out_recall(lenient) == 1.0
    assert held_out_recall(strict) < held_out_recall(lenient)
