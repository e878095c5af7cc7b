"""Door trials per second on a Dask cluster of 1, 2 and 4 local workers, against `--jobs` in the same run.

Run: .venv/bin/python bench/bench_cluster.py [--trials 40] [--workers 1 2 4]

Every configuration runs the same door trials of examples/nice.asp and must give the same results as the
first (`--jobs 1`): a figure from a run that changed the answer would be no figure. It prints trials per
second, the speedup over one process, the efficiency (speedup / workers), and the scheduling overhead per
task (no-op tasks on the cluster). On a machine with fewer cores than workers, the efficiency says more
about the machine than about the scheduler: `nproc` is printed beside it.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from idipsc.eval.trials import Entry, Plan, evaluate
from idipsc.parallel import Dask, workers

NICE = str(Path(__file__).resolve().parents[1] / "examples" / "nice.asp")


def _noop(x: int) -> int:
    return x


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=40)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2, 4])
    args = ap.parse_args()
    plan = Plan(kind="door", seed=0, trials=args.trials)
    entries = [Entry("nice", NICE)]
    print(f"{args.trials} door trials of examples/nice.asp; {os.cpu_count()} cores (nproc)")
    t0 = time.perf_counter()
    reference = evaluate(entries, plan, jobs=1).to_json()
    base = time.perf_counter() - t0
    print(f"{'--jobs 1':22s} {args.trials / base:6.2f} trials/s  speedup 1.00")
    for n in args.workers:
        for label in (f"--jobs {n}", f"--cluster local:{n}"):
            with workers(n, f"local:{n}" if label.startswith("--cluster") else None) as w:
                t0 = time.perf_counter()
                got = evaluate(entries, plan, workers=w).to_json()
                seconds = time.perf_counter() - t0
                if isinstance(w, Dask):
                    t1 = time.perf_counter()
                    w.map(_noop, list(range(200)))
                    overhead = (time.perf_counter() - t1) / 200
            assert got == reference, f"{label} changed the results"
            speedup = base / seconds
            extra = f"  scheduling {1e3 * overhead:.2f} ms/task" if isinstance(w, Dask) else ""
            print(f"{label:22s} {args.trials / seconds:6.2f} trials/s  speedup {speedup:.2f}  "
                  f"efficiency {speedup / n:.2f}{extra}")


if __name__ == "__main__":
    main()
