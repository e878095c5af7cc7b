"""Hand-made socnav examples for the repair tests: random states labelled by a known policy."""

from __future__ import annotations

import numpy as np

from idipsc import ir
from idipsc.analysis import vector
from idipsc.demos.examples import Examples
from idipsc.domain import SOCNAV


def random_states(n: int, seed: int, *, door_share: float = 0.5) -> Examples:
    """`n` socnav states (prev = GoAlone, next = GoAlone until labelled) drawn from a fixed generator."""
    rng = np.random.default_rng(seed)
    near = rng.uniform(0.3, 6.0, size=n)
    ang = rng.uniform(-0.6, 0.6, size=n)
    h0 = np.stack([near * np.cos(ang), near * np.sin(ang)], axis=1)
    h1 = h0 + np.stack([rng.uniform(0.5, 4.0, size=n), rng.uniform(-1.0, 1.0, size=n)], axis=1)
    h2 = np.tile([100.0, 0.0], (n, 1))
    inputs: dict[str, np.ndarray] = {
        "goal": np.stack([rng.uniform(5, 20, size=n), rng.uniform(-1, 1, size=n)], axis=1),
        "target": np.stack([rng.uniform(1, 3, size=n), rng.uniform(-0.5, 0.5, size=n)], axis=1),
        "robot_vel": np.stack([rng.uniform(0.0, 1.2, size=n), np.zeros(n)], axis=1),
        "human_pos": np.stack([h0, h1, h2], axis=1),
        "human_vel": np.stack(
            [
                np.stack([rng.uniform(-1.0, 1.0, size=n), np.zeros(n)], axis=1),
                np.stack([rng.uniform(-1.0, 1.0, size=n), np.zeros(n)], axis=1),
                np.zeros((n, 2)),
            ],
            axis=1,
        ),
        "human_present": np.stack([np.ones(n, bool), np.ones(n, bool), np.zeros(n, bool)], axis=1),
        "door_open": rng.uniform(size=n) >= door_share,
        "door_pos": np.stack([rng.uniform(0.2, 6.0, size=n), rng.uniform(-0.3, 0.3, size=n)], axis=1),
    }
    zeros = np.zeros(n, dtype=np.int64)
    return Examples(
        SOCNAV,
        inputs,
        zeros.copy(),
        zeros.copy(),
        np.arange(n, dtype=np.int64) // 50,
        (np.arange(n) % 50) * 0.1,
        np.ones(n),
        ("test",) * n,
    )


def label(policy: ir.Policy, states: Examples, prev: str | list[str]) -> Examples:
    """The same states with `prev` set (one action, or cycling through a list) and `next` from `policy`."""
    names = [prev] if isinstance(prev, str) else prev
    idx = np.array([SOCNAV.actions.index(names[i % len(names)]) for i in range(len(states))], dtype=np.int64)
    ex = Examples(SOCNAV, states.inputs, idx, idx.copy(), states.episode, states.t, states.weight, states.source)
    nxt = vector.decide(policy, ex)
    return Examples(SOCNAV, states.inputs, idx, nxt, states.episode, states.t, states.weight, states.source)
