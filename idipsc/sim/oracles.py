"""Scripted demonstrators (Nice, Greedy, Door) with human-like flaws: delay, jittered thresholds, slips."""

from __future__ import annotations

import abc
import math
from collections.abc import Mapping, Sequence
from typing import ClassVar, cast

import numpy as np

# Reaction delay: 0–0.5 s, i.e. 0–5 control steps at 10 Hz, drawn per episode.
MAX_DELAY_STEPS = 5
JITTER = 0.10  # thresholds scaled by U(1 − JITTER, 1 + JITTER) per episode
FLIP_RANGE = (0.02, 0.05)  # per-episode probability of getting a near-boundary comparison wrong
# "Near a boundary": within this share of the threshold (plus a small absolute band for thresholds near 0).
NEAR_RELATIVE = 0.10
NEAR_ABSOLUTE = 0.05


def _vec(state: Mapping[str, object], key: str) -> tuple[float, float]:
    v = cast(Sequence[float], state[key])
    return float(v[0]), float(v[1])


def _vecs(state: Mapping[str, object], key: str) -> list[tuple[float, float]]:
    return [(float(v[0]), float(v[1])) for v in cast(Sequence[Sequence[float]], state[key])]


class Oracle(abc.ABC):
    """A demonstrator: `oracle(prev, state)` is the action it wants next. Without `reset(rng)` it is exact;
    after `reset(rng)` with `noisy=True` it has this episode's thresholds, slip rate and reaction delay."""

    name = "oracle"
    NOMINAL: ClassVar[Mapping[str, float]] = {}

    def __init__(self, *, noisy: bool = False) -> None:
        self.noisy = noisy
        self.th = dict(self.NOMINAL)
        self.flip = 0.0
        self.delay_steps = 0
        self._rng: np.random.Generator | None = None

    def reset(self, rng: np.random.Generator | None) -> None:
        """Start an episode: draw its flaws from `rng` (none when not noisy or rng is None)."""
        self.th = dict(self.NOMINAL)
        self.flip = 0.0
        self.delay_steps = 0
        self._rng = rng
        if self.noisy and rng is not None:
            for key in sorted(self.th):
                self.th[key] *= float(rng.uniform(1.0 - JITTER, 1.0 + JITTER))
            self.flip = float(rng.uniform(*FLIP_RANGE))
            self.delay_steps = int(rng.integers(0, MAX_DELAY_STEPS + 1))

    def __call__(self, prev: str, state: Mapping[str, object]) -> str:
        return self.decide(prev, state)

    @abc.abstractmethod
    def decide(self, prev: str, state: Mapping[str, object]) -> str:
        """The action this demonstrator wants after `prev` in `state` (before delay and slips)."""

    # Comparisons against named thresholds; near the threshold a noisy demonstrator sometimes slips.
    def lt(self, value: float, key: str) -> bool:
        thr = self.th[key]
        return self._slip(value < thr, value, thr)

    def gt(self, value: float, key: str) -> bool:
        thr = self.th[key]
        return self._slip(value > thr, value, thr)

    def _slip(self, outcome: bool, value: float, thr: float) -> bool:
        if self.flip <= 0.0 or self._rng is None:
            return outcome
        if abs(value - thr) > NEAR_RELATIVE * abs(thr) + NEAR_ABSOLUTE:
            return outcome
        return (not outcome) if float(self._rng.random()) < self.flip else outcome


class _Scene:
    """The features the demonstrators look at, read once from a state dict."""

    __slots__ = ("closing", "d0", "door_ahead", "door_dist", "door_open", "gap01", "p0", "p1", "rvx", "v0x", "y0")

    def __init__(self, state: Mapping[str, object]) -> None:
        pos = _vecs(state, "human_pos")
        vel = _vecs(state, "human_vel")
        present = cast(Sequence[bool], state["human_present"])
        rvx = self.rvx = _vec(state, "robot_vel")[0]
        self.p0 = bool(present[0])
        self.p1 = bool(present[1])
        self.d0 = math.hypot(*pos[0])
        self.y0 = pos[0][1]
        self.v0x = vel[0][0]
        self.closing = rvx - self.v0x  # > 0: the robot is catching up with (or meeting) the nearest human
        self.gap01 = pos[1][0] - pos[0][0]  # how far beyond the nearest the second human is
        door = _vec(state, "door_pos")
        self.door_open = bool(state["door_open"])
        self.door_dist = math.hypot(*door)
        self.door_ahead = door[0] > 0.0


# Humans walking toward the robot faster than this (m/s, robot frame) count as oncoming.
_ONCOMING = -0.3


class Nice(Oracle):
    """Passive: follows rather than passes, keeps its distance, halts for oncoming humans in its way."""

    name = "nice"
    NOMINAL: ClassVar[Mapping[str, float]] = {
        "close": 1.4,  # an oncoming human in the way this near: halt
        "release": 1.8,  # … and go again once it is further than this (or out of the way)
        "in_path": 0.7,  # "in the way": this close to the robot's line ahead
        "near": 3.5,  # a slower human ahead this near: fall in behind
        "too_close": 2.0,  # following, but nearer than this: stop and let the gap open
        "resume": 2.3,  # … and follow again beyond this
        "clear": 4.0,  # the human followed is further than this: carry on alone
        "closing": 0.1,  # m/s: catching up faster than this counts as "slower human ahead"
        "pull_away": -0.2,  # m/s: the human followed walks away faster than this: carry on alone
    }

    def decide(self, prev: str, state: Mapping[str, object]) -> str:
        s = _Scene(state)
        oncoming = s.p0 and s.v0x < _ONCOMING
        in_path = s.p0 and self.lt(abs(s.y0), "in_path")
        if prev == "Halt":
            if oncoming and in_path and self.lt(s.d0, "release"):
                return "Halt"
            if s.p0 and not oncoming and self.lt(s.d0, "resume"):
                return "Halt"  # wait until the human ahead has moved on
            if s.p0 and not oncoming and self.lt(s.d0, "near"):
                return "Follow"
            return "GoAlone"
        if oncoming and in_path and self.lt(s.d0, "close"):
            return "Halt"
        if prev == "Follow":
            if s.p0 and not oncoming and self.lt(s.d0, "too_close"):
                return "Halt"
            if not s.p0 or self.gt(s.d0, "clear") or self.lt(s.closing, "pull_away"):
                return "GoAlone"
            return "Follow"
        # From GoAlone (and from a Pass, which Nice never chooses itself).
        if s.p0 and not oncoming and self.gt(s.closing, "closing") and self.lt(s.d0, "near"):
            return "Follow"
        return "GoAlone"


class Greedy(Oracle):
    """Time-efficient: passes slower humans when the way beside them is free, halts only when a collision
    is imminent."""

    name = "greedy"
    NOMINAL: ClassVar[Mapping[str, float]] = {
        "imminent": 0.9,  # a human this near …
        "imminent_closing": 0.8,  # … closing faster than this (m/s): halt, a collision is imminent
        "release": 1.5,  # halted: go again once the human is further than this
        "near": 1.8,  # a slower human ahead this near: pass it (or follow while no side is free)
        "clear": 3.0,  # passing or following, the nearest human ahead is further than this: go alone
        "closing": 0.2,  # m/s: catching up faster than this counts as "slower human ahead"
        "free_gap": 1.5,  # the side is free when the second human is this much further than the first
    }

    def decide(self, prev: str, state: Mapping[str, object]) -> str:
        s = _Scene(state)
        if prev == "Halt":
            if s.p0 and self.lt(s.d0, "release") and s.closing > 0.3:
                return "Halt"
            return "GoAlone"
        if s.p0 and self.lt(s.d0, "imminent") and self.gt(s.closing, "imminent_closing"):
            return "Halt"
        slower_ahead = s.p0 and s.v0x > _ONCOMING and self.gt(s.closing, "closing")
        free = not s.p1 or self.gt(s.gap01, "free_gap")
        if prev == "Pass":
            if not s.p0 or self.gt(s.d0, "clear") or not slower_ahead:
                return "GoAlone"
            return "Pass"
        if prev == "Follow":
            if slower_ahead and free:
                return "Pass"
            if not s.p0 or self.gt(s.d0, "clear") or not slower_ahead:
                return "GoAlone"
            return "Follow"
        if slower_ahead and self.lt(s.d0, "near"):
            return "Pass" if free else "Follow"
        return "GoAlone"


class Door(Oracle):
    """Halts before a closed door and goes when it opens; otherwise behaves as its base demonstrator."""

    name = "door"
    # Braking from v_max takes 1.125 m, and up to 0.5 s of delay another 0.75 m: halting from 2.8 m (±10%)
    # ends between 0.6 and 3.1 m from the door, never against it and always where the door can see the
    # robot (world.DOOR_TRIGGER), so the demonstrator simply waits until the door opens.
    NOMINAL: ClassVar[Mapping[str, float]] = {"door_stop": 2.8}

    def __init__(self, base: Oracle, *, noisy: bool = False) -> None:
        super().__init__(noisy=noisy)
        self.base = base
        self.name = "door" if base.name == "nice" else f"{base.name}-door"

    def reset(self, rng: np.random.Generator | None) -> None:
        super().reset(rng)
        self.base.reset(rng)  # its own thresholds and slips; the delay is this demonstrator's

    def decide(self, prev: str, state: Mapping[str, object]) -> str:
        s = _Scene(state)
        if not s.door_open and s.door_ahead and self.lt(s.door_dist, "door_stop"):
            return "Halt"
        return self.base.decide(prev, state)


ORACLES: tuple[str, ...] = ("nice", "greedy", "door", "greedy-door")


def make_oracle(name: str, *, noisy: bool = False) -> Oracle:
    """A demonstrator by name: nice, greedy, door (Door over Nice) or greedy-door (Door over Greedy)."""
    if name == "nice":
        return Nice(noisy=noisy)
    if name == "greedy":
        return Greedy(noisy=noisy)
    if name == "door":
        return Door(Nice(noisy=noisy), noisy=noisy)
    if name == "greedy-door":
        return Door(Greedy(noisy=noisy), noisy=noisy)
    raise ValueError(f"unknown oracle {name!r}; known: {', '.join(ORACLES)}")
