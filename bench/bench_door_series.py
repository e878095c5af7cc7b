"""Door success of repaired policies across demonstration series: how much `idipsc experiment door` depends
on which door demonstrations repair happens to see.

Run: .venv/bin/python bench/bench_door_series.py [--base DIR] [--series 5 15 25] [--trials 200] [--jobs 2]
     [--cluster ADDRESS] [--features FILE] [--round-min-score S]

Series s repairs Nice-I with the door oracle's ten episodes of series s and Greedy-I with greedy-door's of
series s + 1, each through the experiment's two correction rounds (learn.ROUND_SERIES_STRIDE), exactly as the
experiment does at seed 0 (which uses series 5 and 6). Every repaired policy then runs the experiment's 200
door trials. The unrepaired policies run them too, as the baseline of the same process. DIR holds Nice-I.asp
and Greedy-I.asp (a report's policies/); without it they are synthesized as the experiment synthesizes them.
`--features` (a features file, as `idipsc repair --features`) and `--round-min-score` (the correction
rounds' --min-score; the experiment's is localize.ROUND_MIN_SCORE) measure repairs the experiment does not make.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections import Counter
from pathlib import Path

from idipsc.analysis.localize import ROUND_MIN_SCORE
from idipsc.analysis.size import size_of
from idipsc.eval import experiments, learn, stats
from idipsc.eval.trials import Entry, evaluate
from idipsc.parallel import workers
from idipsc.sim.metrics import TrialResult
from idipsc.synth.enumerate import FeatureSpec, load_feature_spec

# (base policy, demonstrator, series offset from s): the experiment's NiceDoor-I and GreedyDoor-I.
PIPELINES = (("Nice-I", "door", 0), ("Greedy-I", "greedy-door", 1))


def failure_kinds(results: list[TrialResult]) -> str:
    """Failed trials by their first cause: a person, a wall, the door, or the time limit."""
    kinds: Counter[str] = Counter()
    for r in results:
        if r.success:
            continue
        kinds["people" if r.human_collisions else "wall" if r.wall_collisions else
              "door" if r.door_collisions else "timeout"] += 1
    return ", ".join(f"{k} {n}" for k, n in sorted(kinds.items())) or "none"


def interval(xs: list[float]) -> str:
    """Mean, worst and the 95% t-interval of the mean of per-series rates (percent)."""
    est = stats.mean_ci(xs, level=0.95)
    if len(xs) < 2:
        return f"mean {est.mean:.1f}, worst {min(xs):.1f} (one series: no interval)"
    lo, hi = max(0.0, est.low), min(100.0, est.high)  # a success rate's interval stays within 0–100%
    return f"mean {est.mean:.1f} [95% CI {lo:.1f}, {hi:.1f}], worst {min(xs):.1f}, best {max(xs):.1f}"


def base_policies(base: Path | None, jobs: int) -> dict[str, str]:
    if base is not None:
        return {name: (base / f"{name}.asp").read_text(encoding="utf-8") for name, _, _ in PIPELINES}
    ctx = experiments.Context(Path(tempfile.mkdtemp(prefix="idipsc-door-series-")), jobs=jobs)
    return {name: ctx.policy(name) for name, _, _ in PIPELINES}


def repaired(text: str, oracle: str, series: int, jobs: int, features: FeatureSpec | None = None,
             round_min_score: float = ROUND_MIN_SCORE) -> str:
    """The experiment's door repair of `text` with `oracle`'s demonstrations of `series`."""
    sizes = experiments.FULL
    spec = learn.DemoSpec(oracle, sizes.door_episodes, series, "door")
    demos = learn.record(spec)
    out, _ = learn.iterate(text, demos, spec, sizes.door_rounds, path="door.asp", timeout=sizes.learn_timeout,
                           jobs=jobs, features=features, round_min_score=round_min_score)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--base", type=Path, help="a directory with Nice-I.asp and Greedy-I.asp")
    ap.add_argument("--series", type=int, nargs="+", default=[5, 15, 25])
    ap.add_argument("--trials", type=int, default=experiments.FULL.door_trials)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--cluster", default=None, help="run the trials on Dask: local:N or tcp://HOST:PORT")
    ap.add_argument("--features", type=Path, help="a features file every repair is limited to")
    ap.add_argument("--round-min-score", type=float, default=ROUND_MIN_SCORE,
                    help="the correction rounds' --min-score (default: the experiment's)")
    args = ap.parse_args()
    features = None if args.features is None else load_feature_spec(args.features)
    work = Path(tempfile.mkdtemp(prefix="idipsc-door-series-"))
    plan = experiments.Context(work, door_trials=args.trials).plan("door")  # the experiment's door trials
    bases = base_policies(args.base, args.jobs)
    entries = []
    for name, text in bases.items():
        (work / f"{name}.asp").write_text(text, encoding="utf-8")
        entries.append(Entry(f"{name} (unrepaired)", str(work / f"{name}.asp")))
    seconds: list[float] = []
    for s in args.series:
        for name, oracle, offset in PIPELINES:
            t0 = time.monotonic()
            path = work / f"{name}_s{s + offset}.asp"
            path.write_text(repaired(bases[name], oracle, s + offset, args.jobs, features, args.round_min_score),
                            encoding="utf-8")
            seconds.append(time.monotonic() - t0)
            entries.append(Entry(f"{name} + {oracle} series {s + offset}", str(path)))
    with workers(args.jobs, args.cluster) as w:
        ev = evaluate(entries, plan, workers=w)
    for e in entries:
        res = ev.results[e.name]
        print(f"{e.name:34s} door success {100 * ev.summary(e.name)['success'].mean:5.1f}%  "
              f"failures: {failure_kinds(res)}")
    for name, oracle, offset in PIPELINES:
        rates = [100 * ev.summary(f"{name} + {oracle} series {s + offset}")["success"].mean for s in args.series]
        print(f"{name} repaired by {oracle}, door success over {len(rates)} series: {interval(rates)}")
        for s in args.series:
            added = size_of((work / f"{name}_s{s + offset}.asp").read_text(encoding="utf-8")).minus(
                size_of(bases[name]))
            print(f"  series {s + offset}: added {added.comparisons} comparisons, {added.params} params, "
                  f"widest line {added.widest}")
    print(f"repair: {statistics.mean(seconds):.0f} s per door policy (wall, jobs {args.jobs}); policies in {work}")


if __name__ == "__main__":
    main()
