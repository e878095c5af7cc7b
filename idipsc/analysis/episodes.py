"""Where each example stands in its episode: the order that switches, replays and leniency walk in."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from idipsc.demos.examples import Examples, IntArray


@dataclass(frozen=True, eq=False)
class EpisodeOrder:
    """The examples in episode order: `order[j]` is the j-th example by (episode, t, file position),
    `step[j]` its step number in its episode, `start[j]` the position (in that order) of its first step."""

    order: IntArray
    step: IntArray
    start: IntArray


def episode_order(examples: Examples) -> EpisodeOrder:
    """Where each example stands in its episode (recall/precision and the closed-loop replay need it)."""
    n = len(examples)
    ep, t = examples.episode, examples.t
    # recordings are nearly always stored in episode order already: check in O(n) before sorting
    if n == 0 or bool(np.all((ep[1:] > ep[:-1]) | ((ep[1:] == ep[:-1]) & (t[1:] >= t[:-1])))):
        order = np.arange(n, dtype=np.int64)
    else:
        order = np.lexsort((np.arange(n), t, ep)).astype(np.int64)
    ep = ep[order]
    starts = np.ones(n, dtype=np.bool_)
    starts[1:] = ep[1:] != ep[:-1]
    start = np.maximum.accumulate(np.where(starts, np.arange(n), 0)).astype(np.int64)
    return EpisodeOrder(order, np.arange(n, dtype=np.int64) - start, start)


__all__ = ["EpisodeOrder", "episode_order"]
