"""Random robot-frame hallway states for the benchmarks (humans ahead, a door, the socnav inputs)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

Inputs = dict[str, npt.NDArray[np.float64] | npt.NDArray[np.bool_]]


def random_socnav_inputs(rng: np.random.Generator, n: int) -> Inputs:
    """n states: a nearest human 0.3–6 m ahead, a second one 70% of the time, the third slot empty (at the
    100 m sentinel), a door 0.2–6 m ahead that is open half the time."""
    d = rng.uniform(0.3, 6.0, n)
    a = rng.uniform(-0.6, 0.6, n)
    h0 = np.stack([d * np.cos(a), d * np.sin(a)], axis=1)
    h1 = h0 + np.stack([rng.uniform(0.5, 4.0, n), rng.uniform(-1.0, 1.0, n)], axis=1)
    present = np.stack([np.ones(n, bool), rng.uniform(size=n) < 0.7, np.zeros(n, bool)], axis=1)
    far = np.array([100.0, 0.0])
    pos = np.stack([h0, np.where(present[:, 1:2], h1, far), np.tile(far, (n, 1))], axis=1)
    vel = np.zeros((n, 3, 2))
    vel[:, :2, 0] = rng.uniform(-1.0, 1.0, (n, 2)) * present[:, :2]
    return {
        "goal": np.stack([rng.uniform(5, 20, n), rng.uniform(-1, 1, n)], axis=1),
        "target": np.stack([rng.uniform(1, 3, n), rng.uniform(-0.5, 0.5, n)], axis=1),
        "robot_vel": np.stack([rng.uniform(0.0, 1.2, n), np.zeros(n)], axis=1),
        "human_pos": pos,
        "human_vel": vel,
        "human_present": present,
        "door_open": rng.uniform(size=n) < 0.5,
        "door_pos": np.stack([rng.uniform(0.2, 6.0, n), rng.uniform(-0.3, 0.3, n)], axis=1),
    }
