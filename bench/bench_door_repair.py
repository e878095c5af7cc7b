"""CPU seconds of one door repair, the step every figure of the repair issue waits on.

Run: .venv/bin/python bench/bench_door_repair.py [--base examples/nice.asp] [--series 105] [--episodes 10]
     [--profile 12] [--jobs 2]

Records `--episodes` noisy door-demonstrator episodes of a training series (100–199: nothing reported is
measured on them) and repairs the base policy with them as `idipsc repair` does, once; prints the examples,
CPU and wall seconds and what the repair added, and with `--profile N` the N most expensive functions
(cumulative). The baseline in the same process is scoring the same examples once (`check`'s work).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import resource
import time
from pathlib import Path

from idipsc.analysis.size import size_of
from idipsc.eval import learn

ROOT = Path(__file__).resolve().parents[1]


def _cpu() -> float:
    """CPU seconds of this process and of the worker processes it has reaped (--jobs forks them)."""
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + kids.ru_utime + kids.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--base", type=Path, default=ROOT / "examples" / "nice.asp")
    ap.add_argument("--series", type=int, default=105)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--profile", type=int, default=0, help="print the N most expensive functions")
    ap.add_argument("--jobs", type=int, default=1, help="processes for the repair (`idipsc repair --jobs`)")
    args = ap.parse_args()
    base = args.base.read_text(encoding="utf-8")
    demos = learn.record(learn.DemoSpec("door", args.episodes, args.series, "door"))
    t0 = time.process_time()
    learn.scores(base, demos)
    score_cpu = time.process_time() - t0
    prof = cProfile.Profile() if args.profile else None
    c0, w0 = _cpu(), time.monotonic()
    if prof:
        prof.enable()
    text = learn.repair_text(base, demos, path=str(args.base), jobs=args.jobs)
    if prof:
        prof.disable()
    cpu, wall = _cpu() - c0, time.monotonic() - w0
    added = size_of(text).minus(size_of(base))
    print(f"{len(demos)} examples (series {args.series}, {args.episodes} episodes) repairing {args.base.name}: "
          f"{cpu:.1f} s CPU, {wall:.1f} s wall (--jobs {args.jobs}); "
          f"added {added.comparisons} comparisons, {added.params} params")
    print(f"baseline: scoring them once {score_cpu:.2f} s CPU ({cpu / max(score_cpu, 1e-9):.0f}x); target 10 s")
    if prof:
        out = io.StringIO()
        pstats.Stats(prof, stream=out).sort_stats("cumulative").print_stats(args.profile)
        print(out.getvalue())


if __name__ == "__main__":
    main()
