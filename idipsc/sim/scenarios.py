"""Hallway and door scenarios: the 40 seeded evaluation configurations and hand-staged scenes for tests."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

Kind = Literal["hallway", "door"]
KINDS: tuple[Kind, ...] = ("hallway", "door")

LENGTH = 30.0
WIDTH = 3.5
# Lanes as the robot sees them driving toward +x: left is +y.
LANES: dict[str, float] = {"left": 1.1, "middle": 0.0, "right": -1.1}
START_X = 1.0
GOAL_X = 29.0
# All (start lane, goal lane) pairs except middle → middle: 8 of them.
LANE_PAIRS: tuple[tuple[str, str], ...] = tuple(
    (a, b) for a in LANES for b in LANES if not (a == "middle" and b == "middle")
)
HUMAN_COUNTS: tuple[int, ...] = (1, 5, 8, 10, 15)
SPEEDS: tuple[float, ...] = (1.0, 1.5, 2.0)
# Interleaved (trial k: count k mod 5, lane pair k div 5), so that even a few trials see every crowd size;
# any 40 consecutive trials cover all 40 configurations once.
CONFIGURATIONS: tuple[tuple[int, str, str], ...] = tuple(
    (HUMAN_COUNTS[k % len(HUMAN_COUNTS)], *LANE_PAIRS[k // len(HUMAN_COUNTS)])
    for k in range(len(HUMAN_COUNTS) * len(LANE_PAIRS))
)
TIME_LIMIT = 60.0
DOOR_RANGE = (8.0, 20.0)
DOOR_DELAY_RANGE = (2.0, 8.0)
# Initial placement: humans apart from each other, from the robot's start and from the door.
_MIN_SPACING = 0.8
_START_CLEARANCE = 2.5
_DOOR_CLEARANCE = 0.8
# Most pedestrians keep to their right; the rest walk wherever they like, so the robot meets both.
_KEEP_RIGHT = 0.8


@dataclass(frozen=True, slots=True)
class HumanSpec:
    """A pedestrian's start: position, walking direction along x (+1/-1), preferred speed, lane y."""

    x: float
    y: float
    direction: int
    speed: float
    lane: float


@dataclass(frozen=True, slots=True)
class Scenario:
    """Everything that makes one trial's world; the world adds no randomness of its own."""

    kind: Kind
    humans: tuple[HumanSpec, ...]
    start: tuple[float, float]
    goal: tuple[float, float]
    start_lane: str = "middle"
    goal_lane: str = "middle"
    door_x: float | None = None
    door_delay: float = 0.0
    time_limit: float = TIME_LIMIT

    def describe(self) -> str:
        door = f" door@{self.door_x:.1f}m+{self.door_delay:.1f}s" if self.door_x is not None else ""
        return f"{self.kind} humans={len(self.humans)} {self.start_lane}->{self.goal_lane}{door}"


def trial_rng(seed: int, trial: int, stream: int = 0) -> np.random.Generator:
    """The generator of one trial: independent of every other trial, so runs split over processes agree."""
    return np.random.default_rng(np.random.SeedSequence([seed, trial, stream]))


def configuration(trial: int, humans: int | None = None) -> tuple[int, str, str]:
    """Trial k's (human count, start lane, goal lane): all 40 configurations in turn, or the 8 lane pairs
    for a fixed human count."""
    if humans is None:
        return CONFIGURATIONS[trial % len(CONFIGURATIONS)]
    a, b = LANE_PAIRS[trial % len(LANE_PAIRS)]
    return humans, a, b


def make_scenario(
    kind: Kind,
    humans: int,
    rng: np.random.Generator,
    *,
    start_lane: str = "middle",
    goal_lane: str = "middle",
    speed: float | None = None,
    time_limit: float = TIME_LIMIT,
) -> Scenario:
    """A random scenario: humans placed apart, walking both ways; for `door`, a door and its delay."""
    if start_lane not in LANES or goal_lane not in LANES:
        raise ValueError(f"unknown lane in {start_lane!r} -> {goal_lane!r}; lanes are {', '.join(LANES)}")
    door_x: float | None = None
    door_delay = 0.0
    if kind == "door":
        door_x = float(rng.uniform(*DOOR_RANGE))
        door_delay = float(rng.uniform(*DOOR_DELAY_RANGE))
    start = (START_X, LANES[start_lane])
    placed: list[HumanSpec] = []
    for _ in range(humans):
        x, y = _free_spot(rng, placed, start, door_x)
        direction = 1 if rng.random() < 0.5 else -1
        v = float(speed) if speed is not None else float(rng.choice(SPEEDS))
        if rng.random() < _KEEP_RIGHT:
            lane = -direction * float(rng.uniform(0.2, 1.0))  # the right side of its walking direction
        else:
            lane = float(rng.uniform(-1.0, 1.0))
        placed.append(HumanSpec(x, y, direction, v, lane))
    return Scenario(
        kind=kind,
        humans=tuple(placed),
        start=start,
        goal=(GOAL_X, LANES[goal_lane]),
        start_lane=start_lane,
        goal_lane=goal_lane,
        door_x=door_x,
        door_delay=door_delay,
        time_limit=time_limit,
    )


def _free_spot(
    rng: np.random.Generator, placed: list[HumanSpec], start: tuple[float, float], door_x: float | None
) -> tuple[float, float]:
    for _ in range(1000):
        x = float(rng.uniform(0.8, LENGTH - 0.8))
        y = float(rng.uniform(-1.2, 1.2))
        if (x - start[0]) ** 2 + (y - start[1]) ** 2 < _START_CLEARANCE**2:
            continue
        if door_x is not None and abs(x - door_x) < _DOOR_CLEARANCE:
            continue
        if any((x - h.x) ** 2 + (y - h.y) ** 2 < _MIN_SPACING**2 for h in placed):
            continue
        return x, y
    raise ValueError("could not place the humans apart; too many for the hallway")


def trial_scenario(
    kind: Kind,
    seed: int,
    trial: int,
    humans: int | None = None,
    *,
    speed: float | None = None,
    time_limit: float = TIME_LIMIT,
) -> Scenario:
    """Trial k of a seeded series: its configuration, and its humans drawn from the trial's own generator."""
    count, a, b = configuration(trial, humans)
    return make_scenario(
        kind, count, trial_rng(seed, trial), start_lane=a, goal_lane=b, speed=speed, time_limit=time_limit
    )


def staged(
    humans: tuple[HumanSpec, ...] = (),
    *,
    start: tuple[float, float] = (START_X, 0.0),
    goal: tuple[float, float] = (GOAL_X, 0.0),
    door_x: float | None = None,
    door_delay: float = 0.0,
    time_limit: float = TIME_LIMIT,
) -> Scenario:
    """A hand-built scene (tests, examples): exactly these humans, optionally a door."""
    return Scenario(
        kind="door" if door_x is not None else "hallway",
        humans=humans,
        start=start,
        goal=goal,
        door_x=door_x,
        door_delay=door_delay,
        time_limit=time_limit,
    )


def with_time_limit(scenario: Scenario, time_limit: float) -> Scenario:
    return replace(scenario, time_limit=time_limit)
