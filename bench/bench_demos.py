"""Benchmark: write 1,000,000 socnav examples to MCAP once, then time reading them back (load + validate)."""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from idipsc.demos.examples import Examples
from idipsc.demos.load import load_demos
from idipsc.demos.mcap_format import read_mcap, write_mcap
from idipsc.domain import SOCNAV


def socnav_demos(n: int, seed: int = 0, steps: int = 600) -> Examples:
    """Recorder-like data: 10 Hz episodes of `steps` steps, smooth motion, rare switches, absent humans."""
    rng = np.random.default_rng(seed)
    episode = np.arange(n, dtype=np.int64) // steps
    t = (np.arange(n) % steps) * 0.1 + episode * steps * 0.1  # seconds since the start of the file

    def walk(shape: tuple[int, ...], scale: float) -> np.ndarray:
        return np.cumsum(rng.normal(0.0, scale, (n, *shape)), axis=0) + rng.normal(0.0, 3.0, shape)

    present = np.repeat(rng.random((n // 50 + 1, 3)) < 0.6, 50, axis=0)[:n]
    human_pos, human_vel = walk((3, 2), 0.05), rng.normal(0.0, 1.0, (n, 3, 2))
    human_pos[~present], human_vel[~present] = (100.0, 0.0), 0.0
    inputs = {
        "goal": walk((2,), 0.1), "target": walk((2,), 0.05), "robot_vel": rng.normal(1.0, 0.3, (n, 2)),
        "human_pos": human_pos, "human_vel": human_vel, "human_present": present,
        "door_open": np.repeat(rng.random(n // 100 + 1) < 0.5, 100)[:n], "door_pos": walk((2,), 0.1),
    }
    nxt = np.repeat(rng.integers(0, 4, n // 100 + 1), 100)[:n].astype(np.int64)  # a switch every ~10 s
    prev = np.r_[nxt[:1], nxt[:-1]]
    sources = ("oracle:nice", "oracle:greedy", "user")
    source = tuple(sources[e % 3] for e in episode.tolist())
    return Examples(SOCNAV, inputs, prev, nxt, episode, t, np.ones(n), source)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=1_000_000, help="examples (default 1,000,000)")
    ap.add_argument("--repeat", type=int, default=3, help="timed reads (the best is reported)")
    ap.add_argument("--keep", type=Path, default=None, help="reuse/keep the MCAP file at this path")
    args = ap.parse_args()

    path = args.keep or Path(tempfile.mkdtemp(prefix="idipsc-bench-")) / "demos.mcap"
    ex = None
    if not path.exists():
        t0 = time.perf_counter()
        ex = socnav_demos(args.n)
        t1 = time.perf_counter()
        write_mcap(path, ex)
        t2 = time.perf_counter()
        print(f"generate {args.n:,} examples: {t1 - t0:.2f} s; write MCAP: {t2 - t1:.2f} s "
              f"({args.n / (t2 - t1):,.0f} examples/s)")
    size = os.path.getsize(path)
    print(f"file {path}: {size / 1e6:.1f} MB ({size / args.n:.0f} B/example)")
    times, cpus = [], []
    for _ in range(args.repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        back = read_mcap(path, SOCNAV)  # load + validate against the domain
        times.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    best, cpu = min(times), min(cpus)
    # CPU time too: on a shared machine the wall time also counts other people's processes.
    print(f"read + validate {len(back):,} examples: best {best:.2f} s wall, {cpu:.2f} s CPU of {args.repeat} "
          f"({', '.join(f'{x:.2f}' for x in times)}) -> {len(back) / best:,.0f} examples/s "
          f"({len(back) / cpu:,.0f} per CPU second)")
    if ex is not None:
        assert back.equals(ex), "the examples read back differ from those written"
        print("read back equal to what was written: yes")
    t0 = time.perf_counter()
    win = load_demos(path, SOCNAV, window=3)
    print(f"read + window 3: {time.perf_counter() - t0:.2f} s, {len(win):,} examples kept")
    if args.keep is None:
        path.unlink()
        path.parent.rmdir()


if __name__ == "__main__":
    main()
