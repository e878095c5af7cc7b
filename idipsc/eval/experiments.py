"""The paper's experiments (EVALUATION.md's table), one function each, writing DIR/NAME.md with its data."""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from idipsc.demos.examples import Examples
from idipsc.eval import learn, plots
from idipsc.eval.report import Check, code_block, dump_json, write_markdown
from idipsc.eval.social import SOCIAL
from idipsc.eval.trials import Entry, Evaluation, Plan, evaluate, markdown, table
from idipsc.fileio import write_atomic
from idipsc.parallel import Workers
from idipsc.sim.scenarios import Kind

ProgressFactory = Callable[[str], Callable[[int, int], None] | None]
EXPERIMENTS: tuple[str, ...] = ("demo-table", "metrics", "adapt", "door")


@dataclass(frozen=True, slots=True)
class Sizes:
    """How much of everything: the paper's sizes, or a quick version for tests."""

    nice_episodes: int
    greedy_episodes: int
    hallway_trials: int
    door_trials: int
    adapt_episodes: int
    adapt_time_limit: float
    door_episodes: int
    door_rounds: int  # the paper's iterate step: deploy the door policy, record corrections, repair again
    learn_timeout: float


FULL = Sizes(
    nice_episodes=18,
    greedy_episodes=12,
    hallway_trials=1000,
    door_trials=200,
    adapt_episodes=10,
    adapt_time_limit=15.0,
    door_episodes=10,
    door_rounds=2,
    learn_timeout=600.0,
)
QUICK = Sizes(
    nice_episodes=3,
    greedy_episodes=3,
    hallway_trials=12,
    door_trials=8,
    adapt_episodes=3,
    adapt_time_limit=10.0,
    # With three door episodes the seed-1 and seed-3 repairs found no door condition (NiceDoor-I 12.5%
    # against Nice-I's 25% on the 8 trials); with five NiceDoor-I gets 25 / 50 / 62.5% at seeds 1 / 2 / 3.
    door_episodes=5,
    door_rounds=1,
    learn_timeout=90.0,
)

# Each demonstration set: (oracle, scenario kind, seed offset of its trial series).
DEMO_SETS: dict[str, tuple[str, Kind, int]] = {
    "nice": ("nice", "hallway", 1),
    "greedy": ("greedy", "hallway", 2),
    "adapt-greedy": ("greedy", "hallway", 3),
    "adapt-nice": ("nice", "hallway", 4),
    "door": ("door", "door", 5),
    "greedy-door": ("greedy-door", "door", 6),
}


@dataclass
class Context:
    """One run's settings and everything it has made so far, so `all` learns and simulates each thing once."""

    out: Path
    quick: bool = False
    jobs: int = 1  # local processes for learning, and for trials when there are no `workers`
    seed: int = 0
    workers: Workers | None = None  # where trials and recordings run (--jobs, --cluster); the same results
    progress: ProgressFactory = field(default=lambda label: None)
    note: Callable[[str], None] = field(default=lambda text: None)
    demos: dict[str, Examples] = field(default_factory=dict)
    policies: dict[str, str] = field(default_factory=dict)
    learn_seconds: dict[str, float] = field(default_factory=dict)
    _evals: dict[tuple[str, str, Plan], Any] = field(default_factory=dict)

    # Fewer (or more) trials than the paper's 1,000 hallway / 200 door trials, e.g. on a loaded machine.
    hallway_trials: int | None = None
    door_trials: int | None = None

    @property
    def sizes(self) -> Sizes:
        base = QUICK if self.quick else FULL
        return replace(
            base,
            hallway_trials=self.hallway_trials or base.hallway_trials,
            door_trials=self.door_trials or base.door_trials,
        )

    # -- demonstrations --------------------------------------------------------------------------------
    def demo_set(self, name: str) -> Examples:
        if name not in self.demos:
            oracle, kind, offset = DEMO_SETS[name]
            s = self.sizes
            episodes = {
                "nice": s.nice_episodes,
                "greedy": s.greedy_episodes,
                "door": s.door_episodes,
                "greedy-door": s.door_episodes,
            }.get(name, s.adapt_episodes)
            limit = s.adapt_time_limit if name.startswith("adapt-") else 60.0
            # Demonstration trials come from their own series, never the evaluation's (seed·1000 + offset).
            spec = learn.DemoSpec(oracle, episodes, self.seed * 1000 + offset, kind, limit)
            self.note(f"recording {episodes} {oracle} demonstrations ({kind}) …")
            self.demos[name] = learn.record(spec, progress=self.progress(f"demos {name}"), workers=self.workers)
        return self.demos[name]

    # -- policies --------------------------------------------------------------------------------------
    def policy(self, name: str) -> str:
        """A learned policy's text by its paper name; learned on first use and written to policies/."""
        if name not in self.policies:
            t0 = time.monotonic()
            self.policies[name] = self._learn(name)
            self.learn_seconds[name] = time.monotonic() - t0
            write_atomic(self.policy_path(name), self.policies[name])
        return self.policies[name]

    def policy_path(self, name: str) -> Path:
        return self.out / "policies" / f"{name}.asp"

    def _learn(self, name: str) -> str:
        timeout = self.sizes.learn_timeout
        if name in ("Nice-I", "Greedy-I"):
            demos = self.demo_set("nice" if name == "Nice-I" else "greedy")
            self.note(f"synthesizing {name} from {len(demos)} examples …")
            return learn.synthesize(demos, timeout=timeout, jobs=self.jobs)
        adapt = {
            "ToGreedy-S": ("Nice-I", "adapt-greedy", True),
            "ToGreedy-I": ("Nice-I", "adapt-greedy", False),
            "ToNice-S": ("Greedy-I", "adapt-nice", True),
            "ToNice-I": ("Greedy-I", "adapt-nice", False),
            "NiceDoor-I": ("Nice-I", "door", False),
            "GreedyDoor-I": ("Greedy-I", "greedy-door", False),
        }
        base, demos_name, params_only = adapt[name]
        demos = self.demo_set(demos_name)
        self.note(
            f"repairing {base} into {name} with {len(demos)} examples{' (parameters only)' if params_only else ''} …"
        )
        if demos_name in ("door", "greedy-door"):
            return self._iterate(name, self.policy(base), demos_name, demos)
        return learn.repair_text(
            self.policy(base),
            demos,
            params_only=params_only,
            timeout=timeout,
            jobs=self.jobs,
            path=f"{name}.asp",
        )

    def _iterate(self, name: str, text: str, demos_name: str, demos: Examples) -> str:
        """Door policies are repaired and go through the paper's iterate step (`learn.iterate`): deployed
        in new door episodes, corrected by their demonstrator, repaired again."""
        oracle, kind, offset = DEMO_SETS[demos_name]
        spec = learn.DemoSpec(oracle, self.sizes.door_episodes, self.seed * 1000 + offset, kind)
        text, _ = learn.iterate(text, demos, spec, self.sizes.door_rounds, path=f"{name}.asp",
                                timeout=self.sizes.learn_timeout, jobs=self.jobs,
                                progress=lambda label: self.progress(f"{name} {label}"),
                                note=lambda msg: self.note(f"{name}: {msg}"), workers=self.workers)
        return text

    # -- trials ----------------------------------------------------------------------------------------
    def plan(self, kind: Kind) -> Plan:
        n = self.sizes.hallway_trials if kind == "hallway" else self.sizes.door_trials
        # 40·r trials meet every configuration r times; any other count (the quick runs) takes a stride of 7,
        # prime to 40, so that even a few trials meet every human count.
        return Plan(kind=kind, seed=self.seed, trials=n, stride=1 if n % 40 == 0 else 7)

    def evaluate(self, names: list[str], kind: Kind, label: str) -> Evaluation:
        """Every named policy on this run's trials of `kind`; a (policy text, plan) pair runs only once."""
        plan = self.plan(kind)
        entries = [self._entry(n) for n in names]
        todo = [e for e in entries if self._key(e, plan) not in self._evals]
        if todo:
            self.note(f"{label}: {len(todo)} policies × {plan.trials} {kind} trials …")
            ev = evaluate(todo, plan, jobs=self.jobs, workers=self.workers, progress=self.progress(label))
            for e in todo:
                self._evals[self._key(e, plan)] = ev.results[e.name]
        return Evaluation(plan, tuple(entries), {e.name: self._evals[self._key(e, plan)] for e in entries})

    def _entry(self, name: str) -> Entry:
        builtin = {"GoAlone": "goalone", "Social": SOCIAL}
        if name in builtin:
            return Entry(name, builtin[name])
        self.policy(name)
        return Entry(name, str(self.policy_path(name)))

    def _key(self, e: Entry, plan: Plan) -> tuple[str, str, Plan]:
        return (e.name, self.policies.get(e.name, e.spec), plan)


# -- the experiments ---------------------------------------------------------------------------------------
def demo_table(ctx: Context) -> dict[str, Any]:
    """Fig. demoTable: Nice-I and Greedy-I, each scored on both demonstration sets."""
    sets = {"Nice": ctx.demo_set("nice"), "Greedy": ctx.demo_set("greedy")}
    pols = {"Nice-I": ctx.policy("Nice-I"), "Greedy-I": ctx.policy("Greedy-I")}
    loc = {p: {s: learn.scores(text, ex, f"{p}.asp") for s, ex in sets.items()} for p, text in pols.items()}
    sat = {p: {s: v.satisfaction for s, v in d.items()} for p, d in loc.items()}
    rows = [["demo set", "Nice-I satisfied %", "Greedy-I satisfied %", "timesteps", "paper (Nice-I / Greedy-I)"]]
    paper = {"Nice": "92 / 76 (5642 steps)", "Greedy": "81 / 94 (2618 steps)"}
    for s, ex in sets.items():
        rows.append([s, f"{100 * sat['Nice-I'][s]:.1f}", f"{100 * sat['Greedy-I'][s]:.1f}", str(len(ex)), paper[s]])
    # Satisfaction flatters a policy that seldom switches (DEMOS.md): the other scores say how much of it
    # is just staying put.
    extra = [
        ["policy", "demo set", "satisfied %", "always stay %", "switch recall %", "switch precision %", "closed loop %"]
    ]
    for p, d in loc.items():
        for s, v in d.items():
            extra.append(
                [
                    p,
                    s,
                    *(
                        f"{100 * x:.1f}"
                        for x in (
                            v.satisfaction,
                            v.baseline_stay,
                            v.transition_recall,
                            v.transition_precision,
                            v.closed_loop,
                        )
                    ),
                ]
            )
    png = plots.grouped_bars(
        list(sets),
        {p: [100 * sat[p][s] for s in sets] for p in pols},
        ctx.out / "demo-table.png",
        ylabel="demonstrations satisfied (%)",
        title="satisfaction of each policy on each demonstration set",
    )
    n, g = sat["Nice-I"], sat["Greedy-I"]
    checks = [
        Check("Nice-I ≥ 92% on the Nice demonstrations", f"{100 * n['Nice']:.1f}%", n["Nice"] >= 0.92),
        Check("Greedy-I ≥ 94% on the Greedy demonstrations", f"{100 * g['Greedy']:.1f}%", g["Greedy"] >= 0.94),
        Check(
            "Nice-I scores lower on the Greedy set than on its own",
            f"{100 * n['Greedy']:.1f}% < {100 * n['Nice']:.1f}%",
            n["Greedy"] < n["Nice"],
        ),
        Check(
            "Greedy-I scores lower on the Nice set than on its own",
            f"{100 * g['Nice']:.1f}% < {100 * g['Greedy']:.1f}%",
            g["Nice"] < g["Greedy"],
        ),
    ]
    write_markdown(
        ctx.out / "demo-table.md",
        "demo-table: synthesized policies on the demonstration sets",
        "Fig. demoTable: Nice-I satisfies 92% of the Nice and 76% of the Greedy demonstrations; Greedy-I 81% and 94%.",
        markdown(rows)
        + "\nDEMOS.md's scores beside satisfaction (switches matched within ±3 steps):\n\n"
        + markdown(extra),
        [png],
        checks,
        _policy_blocks(ctx, list(pols)),
    )
    data = {
        "satisfaction": sat,
        "scores": {p: {s: v.to_json() for s, v in d.items()} for p, d in loc.items()},
        "timesteps": {s: len(ex) for s, ex in sets.items()},
        "checks": [c.to_dict() for c in checks],
        "learn_seconds": ctx.learn_seconds,
    }
    dump_json(ctx.out / "demo-table.json", data)
    return data


def metrics(ctx: Context) -> dict[str, Any]:
    """Fig. metrics1: force, blame and time of GoAlone, Nice-I, Greedy-I and the social baseline."""
    names = ["GoAlone", "Nice-I", "Greedy-I", "Social"]
    ev = ctx.evaluate(names, "hallway", "metrics")
    s = {n: ev.summary(n) for n in names}
    t, f, b = ({n: s[n][k].mean for n in names} for k in ("time_to_goal", "force", "blame"))
    learned = ["GoAlone", "Nice-I", "Greedy-I"]
    checks = [
        Check(
            "Greedy-I reaches the goal faster than Nice-I and Social",
            f"{t['Greedy-I']:.1f} s vs {t['Nice-I']:.1f} s and {t['Social']:.1f} s",
            t["Greedy-I"] < min(t["Nice-I"], t["Social"]),
        ),
        Check(
            "Nice-I has the lowest force of GoAlone, Nice-I, Greedy-I",
            ", ".join(f"{n} {f[n]:.3f}" for n in learned),
            f["Nice-I"] < min(f[n] for n in learned if n != "Nice-I"),
        ),
        Check(
            "Nice-I has the lowest blame of GoAlone, Nice-I, Greedy-I",
            ", ".join(f"{n} {b[n]:.3f}" for n in learned),
            b["Nice-I"] < min(b[n] for n in learned if n != "Nice-I"),
        ),
    ]
    pngs = plots.metric_figures(ev, ctx.out, "metrics")
    write_markdown(
        ctx.out / "metrics.md",
        "metrics: force, blame and time to goal (Fig. metrics1)",
        "Fig. metrics1: Greedy-I is consistently fastest but has the highest force and blame; "
        "Nice-I is slower with the lowest force and blame; Rosnav (here: Social) is comparable to "
        "Nice-I in force and blame but much slower.",
        markdown(table(ev)),
        pngs,
        checks,
        _policy_blocks(ctx, ["Nice-I", "Greedy-I"]),
    )
    data = {**ev.to_json(), "checks": [c.to_dict() for c in checks]}
    dump_json(ctx.out / "metrics.json", data)
    return data


def _values(ev: Evaluation, name: str, key: str) -> list[float]:
    vals = [getattr(r, key) for r in ev.results[name]]
    return [float(v) for v in vals if v is not None]


def _pooled_sd(start: Sequence[float], target: Sequence[float]) -> float:
    return math.sqrt((statistics.pvariance(start) + statistics.pvariance(target)) / 2)


def shift(start: Sequence[float], target: Sequence[float], adapted: Sequence[float]) -> float:
    """How far a metric's mean moved from the start policy's toward the target policy's, in units of the
    pooled per-trial standard deviation of the two (an effect size; positive: toward the target).

    A ratio to the start–target gap would explode when the two policies differ little in a metric;
    the standard deviation keeps every metric on a comparable, bounded scale.
    """
    if not start or not target or not adapted:
        return 0.0
    ms, mt, ma = (statistics.fmean(v) for v in (start, target, adapted))
    sd = _pooled_sd(start, target)
    if sd == 0.0 or mt == ms:
        return 0.0
    return math.copysign(1.0, mt - ms) * (ma - ms) / sd


def closer(start: Sequence[float], target: Sequence[float], adapted: Sequence[float]) -> float:
    """How much nearer the target policy's mean the adapted policy's is than the start policy's was, in
    pooled standard deviations: |start − target| − |adapted − target|. Like `shift` short of the target;
    past it, going further counts against (a ToGreedy policy faster and pushier than Greedy-I itself
    has not taken on Greedy's preferences, it has overshot them)."""
    if not start or not target or not adapted:
        return 0.0
    ms, mt, ma = (statistics.fmean(v) for v in (start, target, adapted))
    sd = _pooled_sd(start, target)
    return 0.0 if sd == 0.0 else (abs(ms - mt) - abs(ma - mt)) / sd


def _per_metric_rows(values: dict[str, dict[str, float]]) -> list[list[str]]:
    """A table of one adapt measure: a row per policy, a column per metric and their mean."""
    keys = ("force", "blame", "time_to_goal", "mean")
    return [["policy", "force", "blame", "time to goal", "mean"]] + [
        [name, *(f"{v[k]:.2f}" for k in keys)] for name, v in values.items()
    ]


def adapt(ctx: Context) -> dict[str, Any]:
    """Fig. metrics2: Nice-I → Greedy and Greedy-I → Nice, by parameters only (-S) and by IDIPS (-I)."""
    names = ["Nice-I", "Greedy-I", "ToGreedy-S", "ToGreedy-I", "ToNice-S", "ToNice-I"]
    ev = ctx.evaluate(names, "hallway", "adapt")
    keys = ("force", "blame", "time_to_goal")
    shifts: dict[str, dict[str, float]] = {}
    nearer: dict[str, dict[str, float]] = {}
    for to, start, target in (("ToGreedy", "Nice-I", "Greedy-I"), ("ToNice", "Greedy-I", "Nice-I")):
        for how in ("S", "I"):
            name = f"{to}-{how}"
            runs = {k: (_values(ev, start, k), _values(ev, target, k), _values(ev, name, k)) for k in keys}
            per = {k: shift(*v) for k, v in runs.items()}
            shifts[name] = {**per, "mean": sum(per.values()) / len(per)}
            near = {k: closer(*v) for k, v in runs.items()}
            nearer[name] = {**near, "mean": sum(near.values()) / len(near)}
    checks = [
        Check(
            f"{to}-I ends nearer the target's force, blame and time than {to}-S (mean)",
            f"{nearer[to + '-I']['mean']:.2f} vs {nearer[to + '-S']['mean']:.2f}",
            nearer[to + "-I"]["mean"] > nearer[to + "-S"]["mean"],
        )
        for to in ("ToGreedy", "ToNice")
    ]
    pngs = plots.metric_figures(ev.select(["Nice-I", "Greedy-I", "ToGreedy-S", "ToGreedy-I"]), ctx.out, "adapt_greedy")
    pngs += plots.metric_figures(ev.select(["Nice-I", "Greedy-I", "ToNice-S", "ToNice-I"]), ctx.out, "adapt_nice")
    body = (
        markdown(table(ev))
        + "\nNearer the target (what the targets compare): how much closer to the target policy's mean each "
        "adapted policy ends than the start policy was, in pooled standard deviations of the per-trial "
        "values (0 = as far from it as the start policy; overshooting the target counts against):\n\n"
        + markdown(_per_metric_rows(nearer))
        + "\nShift toward the target: how far each mean moved from the start policy's toward the target "
        "policy's, in the same units (negative = away from the target; overshooting counts for):\n\n"
        + markdown(_per_metric_rows(shifts))
    )
    write_markdown(
        ctx.out / "adapt.md",
        "adapt: changing preferences by SRTR (-S) and IDIPS (-I) (Fig. metrics2)",
        "Fig. metrics2: force and blame shift as expected for both; the adaptation is "
        "significantly more effective with IDIPS (ToGreedy-S cannot improve time as much as "
        "ToGreedy-I; ToNice-S has a higher time to goal than ToNice-I).",
        body,
        pngs,
        checks,
        _policy_blocks(ctx, names),
    )
    data = {**ev.to_json(), "shifts": shifts, "nearer": nearer, "checks": [c.to_dict() for c in checks]}
    dump_json(ctx.out / "adapt.json", data)
    return data


def door(ctx: Context) -> dict[str, Any]:
    """Fig. doorTable: success on door trials before and after repair with door demonstrations."""
    names = ["Nice-I", "Greedy-I", "NiceDoor-I", "GreedyDoor-I"]
    ev = ctx.evaluate(names, "door", "door")
    succ = {n: ev.summary(n)["success"].mean for n in names}
    paper = {"Nice-I": 2, "Greedy-I": 7, "NiceDoor-I": 100, "GreedyDoor-I": 84}
    rows = [["policy", "success % (ours)", "paper %"]] + [[n, f"{100 * succ[n]:.1f}", str(paper[n])] for n in names]
    checks = [
        Check(f"{n} succeeds in ≥ 95% of door trials", f"{100 * succ[n]:.1f}%", succ[n] >= 0.95)
        for n in ("NiceDoor-I", "GreedyDoor-I")
    ]
    checks += [
        Check(f"unrepaired {n} stays low (< 20%)", f"{100 * succ[n]:.1f}%", succ[n] < 0.2)
        for n in ("Nice-I", "Greedy-I")
    ]
    pngs = [plots.rate_figure(ev, ctx.out, "door_success")]
    write_markdown(
        ctx.out / "door.md",
        "door: repairing for a closed door (Fig. doorTable)",
        "Fig. doorTable (simulation): Nice-I 2%, Greedy-I 7%, NiceDoor-I 100%, GreedyDoor-I 84%.",
        markdown(rows) + "\n" + markdown(table(ev)),
        pngs,
        checks,
        _policy_blocks(ctx, names),
    )
    data = {**ev.to_json(), "checks": [c.to_dict() for c in checks]}
    dump_json(ctx.out / "door.json", data)
    return data


RUNNERS: dict[str, Callable[[Context], dict[str, Any]]] = {
    "demo-table": demo_table,
    "metrics": metrics,
    "adapt": adapt,
    "door": door,
}


def run(name: str, ctx: Context) -> dict[str, Any]:
    """One experiment by name, or `all` of them (sharing demonstrations, policies and trials)."""
    if name == "all":
        out: dict[str, Any] = {}
        t0 = time.monotonic()
        for n in EXPERIMENTS:
            out[n] = RUNNERS[n](ctx)
        checks = [Check.from_dict(c) for n in EXPERIMENTS for c in out[n]["checks"]]
        write_markdown(
            ctx.out / "all.md",
            "all experiments",
            "",
            f"{len(EXPERIMENTS)} experiments in {time.monotonic() - t0:.0f} s "
            f"({'quick' if ctx.quick else 'full'}; seed {ctx.seed}; jobs {ctx.jobs}; "
            f"{ctx.sizes.hallway_trials} hallway and {ctx.sizes.door_trials} door trials per policy); details in "
            + ", ".join(f"[{n}.md]({n}.md)" for n in EXPERIMENTS)
            + "\n",
            [],
            checks,
            [],
        )
        dump_json(ctx.out / "all.json", {"checks": [c.to_dict() for c in checks]})
        return out
    if name not in RUNNERS:
        raise ValueError(f"unknown experiment {name!r}; known: {', '.join((*EXPERIMENTS, 'all'))}")
    return RUNNERS[name](ctx)


def _policy_blocks(ctx: Context, names: list[str]) -> list[tuple[str, str]]:
    return [
        (f"{n} ([policies/{n}.asp](policies/{n}.asp))", code_block(ctx.policies[n], "asp"))
        for n in names
        if n in ctx.policies
    ]
