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
import numpy.typing as npt

from idipsc.analysis.localize import EpisodeOrder, episode_order
from idipsc.demos.examples import Examples

BoolArray = npt.NDArray[np.bool_]

# Steps before a switch whose "stay" labels are forgiven (0.3 s at 10 Hz: about a demonstrator's delay).
DEFAULT_LENIENCY = 3


def late_stays(examples: Examples, source: int, target: int, k: int = DEFAULT_LENIENCY,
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


__all__ = ["DEFAULT_LENIENCY", "late_stays"]
