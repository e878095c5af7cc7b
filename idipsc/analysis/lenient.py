"""Reaction-delay leniency: the "stay" examples just before a demonstrated switch are not held against
a line that fires there.

A demonstrator (a person, or an oracle with its reaction delay) switches a few steps after the situation
called for it, so the steps just before each switch a1 → a2 are labelled "stay in a1" although a2 was
already right. Counted as negatives of a1 → a2, they outnumber the switches themselves whenever the delay
is longer than a step, and the best line by count becomes "never switch". The learner therefore treats
them as neither positive nor negative for that switch (they stay negatives of every other line), as
DEMOS.md's transition recall already matches switches within ±k steps.
"""

from __future__ import annotations

import numpy as np

from idipsc.analysis.episodes import EpisodeOrder, episode_order
from idipsc.demos.examples import BoolArray, Examples, IntArray

# Steps before a switch whose "stay" labels synthesis forgives (0.3 s at 10 Hz: about a demonstrator's delay).
SYNTH_LENIENCY = 3
# Repair (and `idipsc check`, which shows the lines repair would work on) forgives 5 steps (0.5 s), the
# demonstrators' longest reaction delay. A repair learns from a few episodes, where one late demonstrator's
# stays are enough to veto a right line or to pick a wrong one. On the door experiment's pipeline over
# demonstration series 5 / 15 / 25 (bench/bench_door_series.py), 5 instead of 3 gave GreedyDoor-I
# 95.0 / 88.0 / 86.0% instead of 92.5 / 35.5 / 83.0% and NiceDoor-I 85.5 / 98.0 / 93.5% instead of
# 90.5 / 90.0 / 99.5% (the rounds then held to MIN_SCORE). With 5 in synthesis too, NiceDoor-I fell to
# 76.5% on series 5.
REPAIR_LENIENCY = 5


def late_stays(examples: Examples, source: int, target: int, k: int = SYNTH_LENIENCY,
               order: EpisodeOrder | None = None) -> BoolArray:
    """The examples ⟨source, s, source⟩ within `k` steps before a switch source → target of the same
    episode, with only such stays between them and the switch."""
    n = len(examples)
    out = np.zeros(n, dtype=np.bool_)
    if k <= 0 or n == 0:
        return out
    eo = order if order is not None else episode_order(examples)
    prev, nxt = examples.prev[eo.order], examples.next[eo.order]
    j = np.flatnonzero((prev == source) & (nxt == target))
    step = eo.step[j]
    marked = np.zeros(n, dtype=np.bool_)
    for s in range(1, k + 1):
        alive = step >= s
        j, step = j[alive], step[alive]
        i = j - s
        stay = (prev[i] == source) & (nxt[i] == source)
        j, step, i = j[stay], step[stay], i[stay]
        marked[i] = True
    out[eo.order[marked]] = True
    return out


class LateStays:
    """`late_stays` of one set of examples for every switch pair, computed on first use."""

    def __init__(self, examples: Examples, k: int) -> None:
        self.examples, self.k = examples, k
        self._order: EpisodeOrder | None = None
        self._masks: dict[tuple[int, int], BoolArray] = {}

    def __call__(self, source: int, target: int) -> BoolArray:
        key = (source, target)
        if key not in self._masks:
            if self.k > 0 and self._order is None:
                self._order = episode_order(self.examples)
            self._masks[key] = late_stays(self.examples, source, target, self.k, self._order)
        return self._masks[key]

    def forgiven(self, decision: IntArray) -> BoolArray:
        """Where a policy's decision is a switch the demonstrator made only a few steps later."""
        ex = self.examples
        out = np.zeros(len(ex), dtype=np.bool_)
        if self.k <= 0:
            return out
        early = decision != ex.prev
        for a, b in sorted(set(zip(ex.prev[early].tolist(), decision[early].tolist(), strict=True))):
            out |= (ex.prev == a) & (decision == b) & self(a, b)
        return out


__all__ = ["REPAIR_LENIENCY", "SYNTH_LENIENCY", "LateStays", "late_stays"]
