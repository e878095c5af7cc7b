"""The objective repair and synthesis share: demonstrations satisfied, minus a price for every atom added.

Gains are counted in examples (their weights). An atom's price is a share of the *switch* examples the
change serves (`a1 → a2` with a1 ≠ a2, not stays): stays outnumber switches a hundredfold in every data
set, so a price in all examples would let through any atom that fixes a handful of stays, and no price at
all takes every atom that explains one more example — the growth that made door repairs 20–30 atoms long.

A change must also pay on demonstrations it was not fitted to. `held_out_gain` refits it on all but one
fold of whole episodes and counts what it gains on the fold it did not see: a condition that only tells
one episode from another (how far this trial's goal was) gains on the episodes it was fitted to and loses
or gains nothing on the others, so it is refused however well it fits.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from idipsc.demos.examples import BoolArray, IntArray

# An added atom must make this share of the switches it serves agree (more on held-out episodes), so a
# condition earns its place by fixing a real part of the behaviour, not a few slips of the demonstrator.
ATOM_SWITCH_SHARE = 0.10
# … and at least one example. Where a transition was shown once (the pips recordings: one switch of a
# kind per file), that one switch is all the evidence there is, and a line that catches it is wanted.
MIN_ATOM_PRICE = 1.0
# Moving a threshold by its own scale (doubling it, or 0.1 of its unit from zero) costs as much as adding
# an atom: SRTR may retune freely near a value, but a far move (a 2 m keep-distance to 101 m, past every
# real human, to fit the examples of empty slots) must gain like a new condition.
MOVE_PRICE = 1.0
# Folds of whole episodes for the held-out check (a demonstration series has 8–10 episodes: 3 folds keep
# two thirds of them for fitting while each fold still holds several episodes).
FOLDS = 3

Fit = Callable[[BoolArray], Callable[[BoolArray], float] | None]


def atom_price(switches: float) -> float:
    """What one added atom must gain, in examples, for a change serving `switches` switch examples."""
    return max(MIN_ATOM_PRICE, ATOM_SWITCH_SHARE * switches)


def pays(gain: float, atoms: int, switches: float) -> bool:
    """Whether a change that gains `gain` examples and adds `atoms` atoms is worth it."""
    return gain >= atom_price(switches) * atoms - 1e-9


def move_cost(moves: Sequence[tuple[float, float, float]]) -> float:
    """What retuning costs, in atoms: Σ MOVE_PRICE·|new − old| / scale over (old, new, scale) triples."""
    return MOVE_PRICE * sum(abs(new - old) / scale for old, new, scale in moves)


def episode_folds(episode: IntArray, k: int = FOLDS) -> list[BoolArray]:
    """`k` masks over the examples, each holding whole episodes (episode ids in sorted order, dealt round
    robin), so no episode is split between fitting and checking. Fewer folds when there are fewer episodes."""
    ids = np.unique(episode)
    k = min(k, len(ids))
    return [np.isin(episode, ids[f::k]) for f in range(k)]


def held_out_gain(fit: Fit, folds: Sequence[BoolArray]) -> float:
    """The change refitted on all folds but one, scored on that one, summed over the folds: what it gains
    on demonstrations it did not see. `fit(train)` returns the change's gain function (examples gained on
    a mask), or None when nothing could be fitted on `train` (that fold gains nothing)."""
    total = 0.0
    for test in folds:
        gain = fit(~test)
        if gain is not None:
            total += gain(test)
    return total


__all__ = [
    "ATOM_SWITCH_SHARE",
    "FOLDS",
    "MIN_ATOM_PRICE",
    "MOVE_PRICE",
    "atom_price",
    "episode_folds",
    "held_out_gain",
    "move_cost",
    "pays",
]
