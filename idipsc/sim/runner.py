"""Running a policy in the world: one trial, or many seeded trials (optionally over processes)."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Protocol, runtime_checkable

import numpy as np

from idipsc.domain import SOCNAV
from idipsc.parallel import workers
from idipsc.sim import controllers
from idipsc.sim.metrics import Accumulator, TrialResult, result
from idipsc.sim.oracles import ORACLES, make_oracle
from idipsc.sim.scenarios import TIME_LIMIT, Kind, Scenario, trial_rng, trial_scenario
from idipsc.sim.state import observe
from idipsc.sim.world import DT_PHYSICS, Frame, World

Policy = Callable[[str, Mapping[str, object]], str]
BUILTIN_POLICIES: tuple[str, ...] = ("goalone", *ORACLES)
_ACTIONS = frozenset(SOCNAV.actions)


@runtime_checkable
class EpisodicPolicy(Protocol):
    """A policy with per-episode state (the demonstrators): reset before every trial."""

    def __call__(self, prev: str, state: Mapping[str, object]) -> str: ...

    def reset(self, rng: np.random.Generator | None) -> None: ...


class PolicyError(ValueError):
    """A policy that cannot be loaded, or that answered something that is not a socnav action."""


@dataclass(frozen=True, slots=True)
class Step:
    """One control step as the policy saw it: ⟨prev, state, next⟩ at time t, and the picture of it."""

    t: float
    prev: str
    next: str
    state: dict[str, object]
    frame: Frame


@dataclass(frozen=True, slots=True)
class Trial:
    result: TrialResult
    steps: tuple[Step, ...] = ()


def go_alone(prev: str, state: Mapping[str, object]) -> str:
    """The robot's default behaviour: GoAlone, always."""
    return "GoAlone"


def load_policy(spec: str) -> Policy:
    """A policy from `file.asp` (through the emitted Python), a built-in name, or `module:function`."""
    if spec.endswith(".asp"):
        if not Path(spec).is_file():
            raise PolicyError(f"policy file {spec!r} does not exist")
        from idipsc.backend.python import step_function_from_file  # the core stays importable without sim

        return step_function_from_file(spec)
    if spec == "goalone":
        return go_alone
    if spec in ORACLES:
        return make_oracle(spec)
    if ":" in spec:
        module_name, _, attr = spec.rpartition(":")
        try:
            module = importlib.import_module(module_name)
        except ImportError as exc:
            raise PolicyError(f"cannot import {module_name!r} for policy {spec!r}: {exc}") from exc
        fn = getattr(module, attr, None)
        if not callable(fn):
            raise PolicyError(f"{module_name!r} has no callable {attr!r}")
        return fn  # type: ignore[no-any-return]
    raise PolicyError(
        f"policy {spec!r} is neither a .asp file, a built-in ({', '.join(BUILTIN_POLICIES)}) nor module:function"
    )


def checked_action(answer: str) -> str:
    """A policy's answer, if it is one of the domain's actions (else PolicyError)."""
    if answer not in _ACTIONS:
        raise PolicyError(f"the policy answered {answer!r}, which is not one of {', '.join(SOCNAV.actions)}")
    return answer


def run_trial(
    policy: Policy,
    scenario: Scenario,
    *,
    trial: int = 0,
    seed: int = 0,
    record: bool = False,
    stop_at_goal: bool = True,
) -> Trial:
    """Run `policy` in `scenario` until the goal is reached (unless `stop_at_goal` is off) or time is up.

    The policy is called every control step with (current action, state) and answers the next action;
    `record` keeps every step (for demonstrations, rendering and Foxglove).
    """
    if isinstance(policy, EpisodicPolicy):
        policy.reset(trial_rng(seed, trial, 1))
    world = World(scenario)
    acc = Accumulator()
    action = SOCNAV.actions[0]
    mem = controllers.Memory()
    steps: list[Step] = []
    limit = round(scenario.time_limit / DT_PHYSICS)
    while world.ticks < limit:
        obs = observe(world)
        nxt = checked_action(policy(action, obs.state))
        if record:
            steps.append(Step(round(world.t, 6), action, nxt, obs.state, world.frame(nxt)))
        if nxt != action:
            mem = controllers.switch(nxt, world, obs)
            action = nxt
        world.step(controllers.command(action, world, obs, mem))
        acc.update(world)
        if stop_at_goal and world.reached:
            break
    return Trial(result(world, acc, trial=trial, seed=seed), tuple(steps))


@dataclass(frozen=True, slots=True)
class _Job:
    policy: str | Policy
    kind: Kind
    seed: int
    trial: int
    humans: int | None
    speed: float | None
    time_limit: float
    record: bool
    stop_at_goal: bool


_LOADED: dict[str, Policy] = {}


def _run_job(job: _Job) -> Trial:
    if isinstance(job.policy, str):
        policy = _LOADED.get(job.policy)
        if policy is None:
            policy = _LOADED[job.policy] = load_policy(job.policy)
    else:
        policy = job.policy
    scenario = trial_scenario(job.kind, job.seed, job.trial, job.humans, speed=job.speed, time_limit=job.time_limit)
    return run_trial(
        policy, scenario, trial=job.trial, seed=job.seed, record=job.record, stop_at_goal=job.stop_at_goal
    )


def run_trials(
    policy: str | Policy,
    *,
    kind: Kind = "hallway",
    seed: int = 0,
    trials: int = 1,
    humans: int | None = None,
    speed: float | None = None,
    time_limit: float = TIME_LIMIT,
    jobs: int = 1,
    record: bool = False,
    stop_at_goal: bool = True,
    first_trial: int = 0,
) -> list[Trial]:
    """Trials first_trial … first_trial+trials−1 of the series `seed`, in trial order.

    Trial k's scenario and any policy noise come from generators seeded by (seed, k) alone, so the results
    are the same whether the trials run in one process or spread over `jobs` processes. `policy` is a spec
    for `load_policy` or a callable (which must be picklable when jobs > 1).
    """
    job_list = [
        _Job(policy, kind, seed, first_trial + k, humans, speed, time_limit, record, stop_at_goal)
        for k in range(trials)
    ]
    # fork on Linux: workers start at once and callers need no `if __name__ == "__main__"` guard; spawn
    # elsewhere (fork is unsafe on macOS). Either way each trial depends only on (seed, trial).
    method: Literal["fork", "spawn"] = "fork" if sys.platform.startswith("linux") else "spawn"
    with workers(jobs, method=method) as w:
        return w.map(_run_job, job_list)


def results(trials: Sequence[Trial]) -> list[TrialResult]:
    return [t.result for t in trials]
