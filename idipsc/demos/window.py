"""pips-style windowing: the examples near an action change, plus a seeded sample of the rest."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from idipsc.demos.examples import Examples

DEFAULT_REST = 0.1  # the share of the far-from-any-switch examples kept, so "stay" is still evidenced


def window_mask(examples: Examples, k: int, *, rest: float = DEFAULT_REST,
                seed: int = 0) -> npt.NDArray[np.bool_]:
    """Which examples to keep: every example within `k` steps (in file order, in the same episode) of
    one whose action changes (prev != next), and `round(rest * m)` of the m others, drawn with `seed`.

    pips' `WindowExamples` copies a window around each switch (examples can appear twice); here each
    example is kept at most once, and the sample of the rest keeps the learner from seeing switches only.
    """
    if k < 0:
        raise ValueError("the window must be >= 0 steps")
    if not 0.0 <= rest <= 1.0:
        raise ValueError("rest must be a share between 0 and 1")
    n = len(examples)
    keep = np.zeros(n, dtype=np.bool_)
    if n == 0:
        return keep
    order = np.argsort(examples.episode, kind="stable")  # rows of each episode together, in file order
    ep = examples.episode[order]
    switch = (examples.prev != examples.next)[order]
    starts = np.flatnonzero(np.r_[True, ep[1:] != ep[:-1]])
    first = np.repeat(starts, np.diff(np.r_[starts, n]))  # each position's episode start
    last = np.repeat(np.r_[starts[1:], n] - 1, np.diff(np.r_[starts, n]))
    pos = np.arange(n)
    lo, hi = np.maximum(pos - k, first), np.minimum(pos + k, last)
    csum = np.r_[0, np.cumsum(switch)]
    near = csum[hi + 1] - csum[lo] > 0
    keep[order[near]] = True
    others = np.flatnonzero(~keep)
    m = round(rest * len(others))
    if m:
        rng = np.random.default_rng(seed)
        keep[rng.choice(others, size=m, replace=False)] = True
    return keep


def window(examples: Examples, k: int, *, rest: float = DEFAULT_REST, seed: int = 0) -> Examples:
    """The windowed examples, in their original order (see `window_mask`)."""
    return examples.subset(window_mask(examples, k, rest=rest, seed=seed))
