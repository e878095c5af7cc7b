"""Trial metrics of EVALUATION.md: force, blame, time to goal, success, collisions, minimum distance."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from idipsc.demos.examples import Examples
from idipsc.sim.world import HUMAN_RADIUS, ROBOT_RADIUS, V_MAX, World

# Force: A·exp((r_r + r_h − d)/B) of the closest human; blame: (|v_r|/v_max)·exp(−d/1 m). d is the distance
# between centres, in both and in the minimum distance, so the three numbers speak of the same thing.
FORCE_A = 2.1
FORCE_B = 0.3
BLAME_LENGTH = 1.0


class Accumulator:
    """Sums the per-step social metrics of one trial (one update per control step)."""

    def __init__(self) -> None:
        self.steps = 0
        self.force_sum = 0.0
        self.blame_sum = 0.0
        self.min_distance = math.inf

    def update(self, world: World) -> None:
        self.steps += 1
        if world.n_humans == 0:
            return
        diff = world.human_pos - world.robot_pos
        d = float(np.sqrt(np.einsum("ij,ij->i", diff, diff)).min())
        self.force_sum += FORCE_A * math.exp((ROBOT_RADIUS + HUMAN_RADIUS - d) / FORCE_B)
        speed = math.hypot(float(world.robot_vel[0]), float(world.robot_vel[1]))
        self.blame_sum += (speed / V_MAX) * math.exp(-d / BLAME_LENGTH)
        self.min_distance = min(self.min_distance, d)

    @property
    def force(self) -> float:
        return self.force_sum / self.steps if self.steps else 0.0

    @property
    def blame(self) -> float:
        return self.blame_sum / self.steps if self.steps else 0.0


@dataclass(frozen=True, slots=True)
class TrialResult:
    """One trial's outcome. `time_to_goal` is None when the goal was not reached in the time limit;
    `min_distance` is None without humans. Success: the goal reached with no collision at all."""

    trial: int
    seed: int
    scenario: str
    humans: int
    start_lane: str
    goal_lane: str
    success: bool
    reached: bool
    collisions: int
    human_collisions: int
    wall_collisions: int
    door_collisions: int
    time_to_goal: float | None
    duration: float
    force: float
    blame: float
    min_distance: float | None
    steps: int

    def to_dict(self) -> dict[str, object]:
        return asdict(self)

    def line(self) -> str:
        status = "ok  " if self.success else ("coll" if self.collisions else "late")
        ttg = f"{self.time_to_goal:5.1f}s" if self.time_to_goal is not None else "   --"
        dmin = f"{self.min_distance:.2f}m" if self.min_distance is not None else "--"
        return (
            f"trial {self.trial:4d}  {self.scenario:7s} humans {self.humans:2d}  "
            f"{self.start_lane:>6s}->{self.goal_lane:<6s}  {status}  time {ttg}  collisions {self.collisions}"
            f"  force {self.force:.3f}  blame {self.blame:.3f}  min_dist {dmin}"
        )


def result(world: World, acc: Accumulator, *, trial: int, seed: int) -> TrialResult:
    sc = world.scenario
    human, wall, door = world.collisions
    return TrialResult(
        trial=trial,
        seed=seed,
        scenario=sc.kind,
        humans=len(sc.humans),
        start_lane=sc.start_lane,
        goal_lane=sc.goal_lane,
        success=world.reached and world.collision_count == 0,
        reached=world.reached,
        collisions=world.collision_count,
        human_collisions=human,
        wall_collisions=wall,
        door_collisions=door,
        time_to_goal=round(world.reached_at, 6) if world.reached_at is not None else None,
        duration=round(world.t, 6),
        force=acc.force,
        blame=acc.blame,
        min_distance=acc.min_distance if math.isfinite(acc.min_distance) else None,
        steps=acc.steps,
    )


@dataclass(frozen=True, slots=True)
class Summary:
    """Over many trials: rates and means. Time to goal is the mean over the trials that reached it."""

    trials: int
    success_rate: float
    reached: int
    collisions: int
    trials_with_collision: int
    time_to_goal: float | None
    force: float
    blame: float
    min_distance: float | None

    def to_dict(self) -> dict[str, object]:
        return asdict(self)

    def line(self) -> str:
        ttg = f"{self.time_to_goal:.1f} s (mean of {self.reached} reached)" if self.time_to_goal is not None else "--"
        dmin = f"{self.min_distance:.2f} m" if self.min_distance is not None else "--"
        return (
            f"summary: {self.trials} trials  success {100 * self.success_rate:.1f}%  collisions {self.collisions}"
            f" (in {self.trials_with_collision} trials)  time to goal {ttg}  force {self.force:.3f}"
            f"  blame {self.blame:.3f}  min distance {dmin}"
        )


def summarize(results: Sequence[TrialResult]) -> Summary:
    n = len(results)
    times = [r.time_to_goal for r in results if r.time_to_goal is not None]
    dists = [r.min_distance for r in results if r.min_distance is not None]
    return Summary(
        trials=n,
        success_rate=sum(r.success for r in results) / n if n else 0.0,
        reached=len(times),
        collisions=sum(r.collisions for r in results),
        trials_with_collision=sum(1 for r in results if r.collisions),
        time_to_goal=sum(times) / len(times) if times else None,
        force=sum(r.force for r in results) / n if n else 0.0,
        blame=sum(r.blame for r in results) / n if n else 0.0,
        min_distance=min(dists) if dists else None,
    )


def satisfaction(policy: Callable[[str, Mapping[str, object]], str], examples: Examples) -> float:
    """Demonstration satisfaction: the share of examples ⟨prev, s, next⟩ where the policy picks `next`."""
    actions = examples.domain.actions
    if len(examples) == 0:
        return 1.0
    hits = sum(
        policy(actions[int(examples.prev[i])], examples.state(i)) == actions[int(examples.next[i])]
        for i in range(len(examples))
    )
    return hits / len(examples)
