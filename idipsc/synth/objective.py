"""The objective repair and synthesis share: demonstrations satisfied, minus a price for every atom added.

Gains are counted in examples (their weights). An atom's price is a share of the *switch* examples the
change serves (`a1 → a2` with a1 ≠ a2, not stays): stays outnumber switches a hundredfold in every data
set, so a price in all examples would let through any atom that fixes a handful of stays, and no price at
all takes every atom that explains one more example — the growth that made door repairs 20–30 atoms long.

A change must also pay on demonstrations it was not fitted to. `held_out_gain` refits it on all but one
fold of whole episodes and counts what it gains on the fold it did not see: a condition that only tells
one episode from another (how far this trial's goal was) gains on the episodes it was fitted to and loses
or gains nothing on the others, so it is refused however well it fits.

Sequential data (a recording is long runs of one action and a few switches) is scored in switches, not in
examples (`line_events`): a line gains one for each demonstrated switch it makes within ±SWITCH_WINDOW
steps, replayed from the moment the demonstrator entered the line's source action, and loses
SPURIOUS_SWITCH_COST for each stretch where it switches and the demonstrator did not, however many steps
its condition holds there. A program that never switches gains nothing, whatever share of the steps are
stays, and `switch_weights` gives the per-example search the same scale. `file_folds` checks the choices
made on some files on the others (leave one file out).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from idipsc.analysis.episodes import EpisodeOrder
from idipsc.analysis.localize import Segments
from idipsc.demos.examples import BoolArray, FloatArray, IntArray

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
# A threshold must lie this share of its feature's span (over the examples searched) inside the values
# the feature takes: a cut in the outer edge separates a degenerate corner of the data (an angle saturated at
# π, a sensor's clipped reading), which no new situation will meet in the same way.
EDGE_SHARE = 0.01
# … and between two values this share of the span apart or more. Closer values differ by rounding noise
# (a sum that is 0 on one side and -1.4e-15 m on the other), not by anything a sensor can tell apart: a
# cut there is a sign test of arithmetic error. Real neighbouring values in thousands of examples lie a
# thousandth of the span apart or more, and float noise on metre-sized values is ~1e-15 m.
RESOLUTION_SHARE = 1e-9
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
    robin), so no episode is split between fitting and checking. Fewer folds when there are fewer episodes,
    and none for a single episode: there is nothing to hold out, and callers judge on all of it."""
    ids = np.unique(episode)
    k = min(k, len(ids))
    return [np.isin(episode, ids[f::k]) for f in range(k)] if k >= 2 else []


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


# ---------------------------------------------------------------------------------- sequential data
# Steps either side of a demonstrated switch within which a predicted one matches it (reports' default).
SWITCH_WINDOW = 3
# A robot that stops in the hallway for nothing costs its user as much as one that does not stop where the
# demonstrator did: each is one switch wrong. At 1 a line is kept only when it makes more right switches
# than wrong ones, i.e. when at least half of what it predicts is right.
SPURIOUS_SWITCH_COST = 1.0


@dataclass(frozen=True)
class LineEvents:
    """What one line a → b does, replayed from each demonstrated switch (counts of switches)."""

    caught: int  # demonstrated a → b it makes within ±window steps
    spurious: int  # stretches of a where it switches with no demonstrated a → b within ±window
    demonstrated: int  # demonstrated a → b

    @property
    def gain(self) -> float:
        return self.caught - SPURIOUS_SWITCH_COST * self.spurious

    def __add__(self, other: LineEvents) -> LineEvents:
        return LineEvents(self.caught + other.caught, self.spurious + other.spurious,
                          self.demonstrated + other.demonstrated)


NO_EVENTS = LineEvents(0, 0, 0)


def _next_true(mask: BoolArray) -> IntArray:
    """For every position, the first position at or after it where `mask` holds (len(mask) if none)."""
    n = len(mask)
    idx = np.where(mask, np.arange(n), n)
    out: IntArray = np.minimum.accumulate(idx[::-1])[::-1].astype(np.int64)
    return out


def line_events(fire: BoolArray, taken: BoolArray, eo: EpisodeOrder, seg: Segments, source: int,
                target: int, within: BoolArray | None = None, window: int = SWITCH_WINDOW) -> LineEvents:
    """The switches a line source → target makes, replayed from each demonstrated switch.

    `fire` is the line's condition on every example, `taken` where an earlier line of the same source holds
    (the robot then leaves by that line: first match). Each stretch of `source` (`seg`, in episode order)
    starts in it; the line switches at the first step its condition holds before an earlier line's does. A
    stretch that ends in a demonstrated switch to `target` runs on `window` steps past its end (a late
    reaction), and the switch is caught when the line's falls within ±window of it; a switch anywhere else
    is spurious. `within` (example mask) keeps only the stretches starting there (a fold).
    """
    f, t = _next_true(fire[eo.order]), _next_true(taken[eo.order])
    mine = seg.action == source
    if within is not None:
        mine &= within[eo.order][seg.start]
    start, end, ends_b = seg.start[mine], seg.end[mine], seg.next[mine] == target
    horizon = np.where(ends_b, np.minimum(end + window, seg.run_end[mine]), end)
    u = f[start]
    switched = (u <= horizon) & (u < t[start])
    caught = ends_b & switched & (u >= end - window)
    return LineEvents(int(caught.sum()), int((switched & ~caught).sum()), int(ends_b.sum()))


def switch_weights(eo: EpisodeOrder, seg: Segments, source: int, positive: BoolArray, negative: BoolArray
                   ) -> FloatArray:
    """Example weights for the search of a line out of `source`: each positive (a demonstrated switch) weighs
    one switch, and the negatives of one stretch of `source` weigh SPURIOUS_SWITCH_COST together, so that a
    stretch of a thousand stays counts as one chance of a spurious switch, not as a thousand examples."""
    n = len(positive)
    w = np.zeros(n, dtype=np.float64)
    neg = negative[eo.order]
    which = np.repeat(np.arange(len(seg.start)), seg.end - seg.start + 1)  # segment of each position
    counts = np.bincount(which[neg], minlength=len(seg.start)).astype(np.float64)
    per = np.where(counts > 0, SPURIOUS_SWITCH_COST / np.maximum(counts, 1.0), 0.0)
    ordered = np.where(neg & (seg.action[which] == source), per[which], 0.0)
    w[eo.order] = ordered
    w[positive] = 1.0
    return w


def file_folds(group: IntArray) -> list[BoolArray]:
    """One fold per group (per demonstration file): leave-one-file-out. Fewer than two groups: none."""
    ids = np.unique(group)
    return [] if len(ids) < 2 else [group == g for g in ids]


__all__ = [
    "ATOM_SWITCH_SHARE",
    "FOLDS",
    "MIN_ATOM_PRICE",
    "MOVE_PRICE",
    "NO_EVENTS",
    "RESOLUTION_SHARE",
    "SPURIOUS_SWITCH_COST",
    "SWITCH_WINDOW",
    "LineEvents",
    "atom_price",
    "episode_folds",
    "file_folds",
    "held_out_gain",
    "line_events",
    "move_cost",
    "pays",
    "switch_weights",
]
