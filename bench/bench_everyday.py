"""The README's everyday loop over many demonstration series: how well, and how small, a door repair of a
base policy is on seeds it never saw.

Run: .venv/bin/python bench/bench_everyday.py [--base examples/nice.asp] [--series 200 219] [--trials 60]
     [--episodes 8] [--rounds 2] [--jobs 2]

Series s records `--episodes` noisy door-demonstrator episodes of series s, repairs the base policy with
them, then (the paper's iterate step, `--rounds` times) lets the demonstrator correct the repaired policy as
it drives and repairs again — what `idipsc demo` and the README's loop do. Every repaired policy then runs
`--trials` door trials and as many hallway trials of seed s + 1000, configurations no demonstration came
from. The base policy runs the same trials in the same process, as the baseline.

It prints, per series, door and hallway success and what the repair added (comparisons and params as
written, the widest line), then the mean, the worst series and a 95% t-interval of the mean over series.
Series 100–199 are for choosing numbers; 200–219 are the held-out range results are reported on.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from bench_door_series import failure_kinds, interval

from idipsc.analysis.size import size_of
from idipsc.eval import learn
from idipsc.eval.trials import Entry, Plan, evaluate


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--base", type=Path, default=Path(__file__).resolve().parents[1] / "examples" / "nice.asp")
    ap.add_argument("--series", type=int, nargs=2, default=[200, 219], metavar=("FIRST", "LAST"))
    ap.add_argument("--trials", type=int, default=60)
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    base = args.base.read_text(encoding="utf-8")
    base_size = size_of(base)
    work = Path(tempfile.mkdtemp(prefix="idipsc-everyday-"))
    rows: list[tuple[int, float, float, float, float, int, int, int, float]] = []
    for s in range(args.series[0], args.series[1] + 1):
        t0 = time.monotonic()
        spec = learn.DemoSpec("door", args.episodes, s, "door")
        demos = learn.record(spec)
        text, _ = learn.iterate(base, demos, spec, args.rounds, path="policy.asp", timeout=300.0, jobs=args.jobs)
        seconds = time.monotonic() - t0
        path = work / f"repaired_s{s}.asp"
        path.write_text(text, encoding="utf-8")
        (work / "base.asp").write_text(base, encoding="utf-8")
        entries = [Entry("base", str(work / "base.asp")), Entry("repaired", str(path))]
        rates, failures = {}, {}
        for kind in ("door", "hallway"):
            ev = evaluate(entries, Plan(kind=kind, seed=s + 1000, trials=args.trials), jobs=args.jobs)
            for e in entries:
                rates[(kind, e.name)] = 100 * ev.summary(e.name)["success"].mean
            failures[kind] = failure_kinds(ev.results["repaired"])
        added = size_of(text).minus(base_size)
        rows.append((s, rates[("door", "base")], rates[("door", "repaired")], rates[("hallway", "base")],
                     rates[("hallway", "repaired")], added.comparisons, added.params, added.widest, seconds))
        print(f"series {s}: door {rates[('door', 'base')]:5.1f}% -> {rates[('door', 'repaired')]:5.1f}%  "
              f"hallway {rates[('hallway', 'base')]:5.1f}% -> {rates[('hallway', 'repaired')]:5.1f}%  "
              f"added {added.comparisons} comparisons, {added.params} params, widest line {added.widest}  "
              f"repair {seconds:.0f} s  (repaired fails: door {failures['door']}; hallway {failures['hallway']}; "
              f"{path})", flush=True)
    print(f"{len(rows)} series {args.series[0]}-{args.series[1]}, {args.trials} trials each, base {args.base}")
    print("door success, repaired:   " + interval([r[2] for r in rows]))
    print("door success, base:       " + interval([r[1] for r in rows]))
    print("hallway success, repaired: " + interval([r[4] for r in rows]))
    print("hallway success, base:    " + interval([r[3] for r in rows]))
    print(f"comparisons added: max {max(r[5] for r in rows)}, params added: max {max(r[6] for r in rows)}, "
          f"widest line: {max(r[7] for r in rows)}; repair {statistics.mean(r[8] for r in rows):.0f} s mean")


if __name__ == "__main__":
    main()
