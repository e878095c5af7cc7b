"""Random socnav-like examples for the synthesis tests and the benchmark (no simulator needed)."""

from __future__ import annotations

import numpy as np

from idipsc.demos.examples import Examples
from idipsc.domain import SOCNAV, Domain


def random_socnav(n: int, seed: int, domain: Domain = SOCNAV) -> Examples:
    """n independent states of the hallway domain, robot frame, with absent humans parked 100 m ahead."""
    rng = np.random.default_rng(seed)
    present = rng.random((n, 3)) < np.array([0.9, 0.6, 0.3])
    human_pos = np.stack([rng.uniform(-1.0, 8.0, (n, 3)), rng.uniform(-2.0, 2.0, (n, 3))], axis=2)
    order = np.argsort(np.where(present, np.hypot(human_pos[..., 0], human_pos[..., 1]), 1e9), axis=1)
    human_pos = np.take_along_axis(human_pos, order[..., None], axis=1)
    present = np.take_along_axis(present, order, axis=1)
    human_vel = rng.normal(0.0, 0.7, (n, 3, 2))
    human_pos[~present] = (100.0, 0.0)
    human_vel[~present] = 0.0
    inputs = {
        "goal": np.stack([rng.uniform(2, 20, n), rng.uniform(-1, 1, n)], axis=1),
        "target": np.stack([rng.uniform(0.5, 3, n), rng.uniform(-1, 1, n)], axis=1),
        "robot_vel": np.stack([rng.uniform(0, 1.5, n), rng.normal(0, 0.1, n)], axis=1),
        "human_pos": human_pos,
        "human_vel": human_vel,
        "human_present": present,
        "door_open": rng.random(n) < 0.5,
        "door_pos": np.stack([rng.uniform(-1, 10, n), rng.uniform(-1, 1, n)], axis=1),
    }
    prev = rng.integers(0, len(domain.actions), n).astype(np.int64)
    return Examples(domain, inputs, prev, prev.copy(), np.zeros(n, np.int64), np.arange(n, dtype=np.float64),
                    np.ones(n), tuple("test" for _ in range(n)))


def label(policy_text: str, examples: Examples, noise: float, seed: int) -> tuple[Examples, object]:
    """The examples with `next` chosen by a known policy, then a share `noise` of labels flipped at random."""
    from dataclasses import replace

    from idipsc.analysis.vector import decide
    from idipsc.pipeline import compile_file

    comp = compile_file("<generator>.asp", text=policy_text)
    assert comp.ok and comp.policy is not None, comp.diagnostics
    nxt = decide(comp.policy, examples)
    rng = np.random.default_rng(seed)
    flip = rng.random(len(examples)) < noise
    other = rng.integers(0, len(examples.domain.actions), len(examples))
    noisy = np.where(flip, other, nxt).astype(np.int64)
    return replace(examples, next=noisy), comp.policy
