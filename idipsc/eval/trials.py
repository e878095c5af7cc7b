"""Every policy on the same seeded trials (40 configurations × repeats), over processes if asked."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from idipsc import interp, ir, parallel
from idipsc.eval import stats
from idipsc.eval.social import SOCIAL, run_social
from idipsc.parallel import Workers
from idipsc.sim.metrics import TrialResult
from idipsc.sim.runner import Policy, load_policy, run_trial
from idipsc.sim.scenarios import CONFIGURATIONS, HUMAN_COUNTS, TIME_LIMIT, Kind, trial_scenario

Progress = Callable[[int, int], None]
METRICS: tuple[str, ...] = ("force", "blame", "time_to_goal")


@dataclass(frozen=True, slots=True)
class Plan:
    """Which trials: trial k of series `seed` is configuration k mod 40 (40·r trials: each r times)."""

    kind: Kind = "hallway"
    seed: int = 0
    trials: int = len(CONFIGURATIONS)
    humans: int | None = None
    speed: float | None = None
    time_limit: float = TIME_LIMIT
    # Trial numbers 0, stride, 2·stride, …: a stride prime to 40 spreads a few trials over all configurations.
    stride: int = 1

    def trial_ids(self) -> list[int]:
        return [k * self.stride for k in range(self.trials)]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True, slots=True)
class Entry:
    """A policy under evaluation: its display name and its spec (a .asp path, a built-in, `social`,
    or `module:function`)."""

    name: str
    spec: str


def parse_entry(text: str) -> Entry:
    """`NAME=SPEC` or a bare SPEC (named after the file's stem, or the spec itself)."""
    name, eq, spec = text.partition("=")
    if eq and name and spec:
        return Entry(name, spec)
    return Entry(Path(text).stem if text.endswith(".asp") else text, text)


class InterpretedPolicy:
    """A compiled `.asp` policy run by the reference interpreter (picklable: it is plain IR data)."""

    def __init__(self, policy: ir.Policy) -> None:
        self.policy = policy

    def __call__(self, prev: str, state: Mapping[str, object]) -> str:
        return interp.step(self.policy, prev, state)


def load(spec: str) -> Policy:
    """A runnable policy: `.asp` through the emitted Python when that back end exists, else interpreted."""
    if spec.endswith(".asp"):
        try:
            return load_policy(spec)
        except ImportError:  # the Python back end is not there: the interpreter has the same meaning
            from idipsc.pipeline import load_policy as compile_policy

            policy, _ = compile_policy(spec)
            return InterpretedPolicy(policy)
    return load_policy(spec)


_CACHE: dict[str, Policy] = {}


@dataclass(frozen=True, slots=True)
class _Job:
    spec: str
    plan: Plan
    trial: int
    # An .asp policy travels as its emitted Python, so a worker on another machine needs no copy of the file
    # (nor of the files it `use`s); the emitted module is what the runner would have compiled it to.
    code: str | None = None


def _shipped(spec: str) -> str | None:
    """The emitted Python of an .asp spec (None for the other kinds, which every worker can load)."""
    if not spec.endswith(".asp"):
        return None
    from idipsc.backend.python import emit_python
    from idipsc.pipeline import load_policy as compile_policy

    policy, _ = compile_policy(spec)
    return emit_python(policy, name=Path(spec).stem)


def _from_code(code: str, name: str) -> Policy:
    from idipsc.backend.python import EmittedPolicy

    return EmittedPolicy(code, name)


def run_job(job: _Job) -> TrialResult:
    """One trial of one policy; module-level so worker processes can run it, caching loaded policies."""
    plan = job.plan
    scenario = trial_scenario(
        plan.kind, plan.seed, job.trial, plan.humans, speed=plan.speed, time_limit=plan.time_limit
    )
    if job.spec == SOCIAL:
        return run_social(scenario, trial=job.trial, seed=plan.seed)
    key = job.spec if job.code is None else job.code
    policy = _CACHE.get(key)
    if policy is None:
        policy = _CACHE[key] = load(job.spec) if job.code is None else _from_code(job.code, Path(job.spec).stem)
    return run_trial(policy, scenario, trial=job.trial, seed=plan.seed).result


@dataclass(frozen=True)
class Evaluation:
    """Per-trial results of every policy on the same plan, in trial order."""

    plan: Plan
    entries: tuple[Entry, ...]
    results: dict[str, list[TrialResult]] = field(default_factory=dict)

    def select(self, names: Sequence[str]) -> Evaluation:
        """The same trials for a subset of the policies, in the order given."""
        entries = {e.name: e for e in self.entries}
        return Evaluation(self.plan, tuple(entries[n] for n in names), {n: self.results[n] for n in names})

    def summary(self, name: str) -> dict[str, stats.Estimate]:
        return summarize(self.results[name])

    def by_humans(self, name: str) -> dict[int, dict[str, stats.Estimate]]:
        return by_humans(self.results[name])

    def to_json(self) -> dict[str, Any]:
        return {
            "plan": self.plan.to_dict(),
            "policies": [
                {
                    "name": e.name,
                    "spec": e.spec,
                    "summary": {k: v.to_dict() for k, v in self.summary(e.name).items()},
                    "by_humans": {
                        str(h): {k: v.to_dict() for k, v in row.items()} for h, row in self.by_humans(e.name).items()
                    },
                    "trials": [r.to_dict() for r in self.results[e.name]],
                }
                for e in self.entries
            ],
        }


def from_json(data: Mapping[str, Any]) -> Evaluation:
    """An evaluation read back from `Evaluation.to_json()` (to redraw figures without rerunning trials)."""
    plan = Plan(**data["plan"])
    entries = tuple(Entry(p["name"], p["spec"]) for p in data["policies"])
    results = {p["name"]: [TrialResult(**t) for t in p["trials"]] for p in data["policies"]}
    return Evaluation(plan, entries, results)


def evaluate(entries: Sequence[Entry], plan: Plan, *, jobs: int = 1, workers: Workers | None = None,
             progress: Progress | None = None) -> Evaluation:
    """Run every entry on the plan's trials, over `workers` (else `jobs` local processes); the results are
    identical wherever the trials run.

    Each trial's world and policy noise are seeded by (seed, trial) alone, so where a trial runs changes
    nothing; results are put back in (policy, trial) order whatever order the workers finish in.
    """
    names = [e.name for e in entries]
    if len(set(names)) != len(names):
        raise ValueError(f"policy names must differ: {', '.join(names)}")
    for e in entries:  # fail before any worker starts, with the user's spec in the message
        if e.spec != SOCIAL:
            load(e.spec)
    code = {e.name: _shipped(e.spec) for e in entries}
    jobs_list = [(e.name, _Job(e.spec, plan, k, code[e.name])) for e in entries for k in plan.trial_ids()]
    if workers is None:
        with parallel.workers(jobs) as local:
            out = local.map(run_job, [job for _, job in jobs_list], progress)
    else:
        out = workers.map(run_job, [job for _, job in jobs_list], progress)
    results: dict[str, list[TrialResult]] = {e.name: [] for e in entries}
    for (name, _), r in zip(jobs_list, out, strict=True):
        results[name].append(r)
    return Evaluation(plan, tuple(entries), results)


def summarize(results: Sequence[TrialResult]) -> dict[str, stats.Estimate]:
    """Mean and 90% interval of force and blame (all trials) and time to goal (the trials that reached
    it); success and collision rates (share of trials with any collision) with Wilson intervals."""
    n = len(results)
    return {
        "success": stats.wilson(sum(r.success for r in results), n),
        "collision": stats.wilson(sum(1 for r in results if r.collisions), n),
        "force": stats.mean_ci([r.force for r in results]),
        "blame": stats.mean_ci([r.blame for r in results]),
        "time_to_goal": stats.mean_ci([r.time_to_goal for r in results if r.time_to_goal is not None]),
        "min_distance": stats.mean_ci([r.min_distance for r in results if r.min_distance is not None]),
    }


def by_humans(results: Sequence[TrialResult]) -> dict[int, dict[str, stats.Estimate]]:
    """`summarize` per human count, in the order of the configurations (counts without trials left out)."""
    out: dict[int, dict[str, stats.Estimate]] = {}
    for h in HUMAN_COUNTS:
        sel = [r for r in results if r.humans == h]
        if sel:
            out[h] = summarize(sel)
    return out


def table(ev: Evaluation) -> list[list[str]]:
    """The summary table: a header row, then one row per policy (percentages for the rates)."""
    rows = [["policy", "trials", "success %", "collision %", "force", "blame", "time to goal (s)"]]
    for e in ev.entries:
        s = ev.summary(e.name)
        rows.append(
            [
                e.name,
                str(len(ev.results[e.name])),
                _rate(s["success"]),
                _rate(s["collision"]),
                s["force"].text(3),
                s["blame"].text(3),
                s["time_to_goal"].text(1),
            ]
        )
    return rows


def _rate(e: stats.Estimate) -> str:
    if e.n == 0:
        return "--"
    return f"{100 * e.mean:.1f} [{100 * e.low:.1f}, {100 * e.high:.1f}]"


def markdown(rows: Sequence[Sequence[str]]) -> str:
    """A GitHub-flavoured markdown table from a header row and data rows."""
    head, *body = rows
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in body]
    return "\n".join(lines) + "\n"
