"""Load + validate + score 1,000,000 socnav examples from MCAP; examples per second for each part.

Run: /work/venv/bin/python bench/bench_score.py [--n 1000000] [--episode-length 1000] [--keep FILE]
(`--keep FILE` writes the MCAP file there, or reuses it when it exists, which saves the slow writing.)
The demonstrations are random hallway states labelled by examples/door.asp with other parameter values
(so the policy is not perfect on them), replayed closed loop so that each episode is a consistent action
sequence. They are written once into a temporary MCAP file (not timed), then read back against the
policy's domain (idipsc.demos.load when it exists, else mcap_format.read_mcap) and scored with
idipsc.analysis.localize. The same process times the reference interpreter on a 10,000-example subset
and extrapolates, as the baseline that vectorized scoring replaces. Target: read + score under 10 s.
"""

from __future__ import annotations

import argparse
import importlib.util
import tempfile
import time
from pathlib import Path

import numpy as np
from socnav_states import random_socnav_inputs

from idipsc import interp, ir
from idipsc.analysis.localize import closed_loop_actions, localize
from idipsc.analysis.vector import eval_expr, rule_values
from idipsc.demos.examples import Examples
from idipsc.demos.mcap_format import read_mcap, write_mcap
from idipsc.pipeline import load_policy

ROOT = Path(__file__).resolve().parents[1]
DOOR = ROOT / "examples" / "door.asp"
TARGET_SECONDS = 10.0
INTERP_SUBSET = 10_000


def random_states(policy: ir.Policy, n: int, episode_length: int, seed: int) -> Examples:
    """n socnav states in episodes of `episode_length`, the actions demonstrated by a perturbed door.asp."""
    rng = np.random.default_rng(seed)
    inputs = random_socnav_inputs(rng, n)
    episode = np.arange(n, dtype=np.int64) // episode_length
    t = (np.arange(n, dtype=np.float64) % episode_length) * 0.1
    zeros = np.zeros(n, dtype=np.int64)
    ex = Examples(policy.domain, inputs, zeros, zeros.copy(), episode, t, np.ones(n), ("bench",) * n)
    # the demonstrator: door.asp with other thresholds, run closed loop from GoAlone in every episode
    demo_params = {"near": 2.3, "gap": 0.8, "door_stop": 1.2}
    acted = closed_loop_actions(policy, ex, rule_values(policy, ex, demo_params))
    prev = np.empty(n, dtype=np.int64)
    prev[1:] = acted[:-1]
    prev[t == 0] = 0
    source = ("oracle:door-perturbed",) * n
    return Examples(policy.domain, inputs, prev, acted, episode, t, np.ones(n), source)


def read(path: Path, policy: ir.Policy) -> Examples:
    if importlib.util.find_spec("idipsc.demos.load") is not None:
        from idipsc.demos import load

        ex: Examples = load.load_demos(path, policy.domain)
        return ex
    return read_mcap(path, policy.domain)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--episode-length", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--keep", type=Path, default=None, help="write the MCAP file here and keep it")
    args = ap.parse_args()
    policy, _ = load_policy(DOOR)

    t0 = time.perf_counter()
    ex = random_states(policy, args.n, args.episode_length, args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        path = args.keep if args.keep is not None else Path(tmp) / "bench.mcap"
        reused = args.keep is not None and args.keep.exists()
        if not reused:
            write_mcap(path, ex)
        t_gen = time.perf_counter() - t0
        size = path.stat().st_size

        t0, c0 = time.perf_counter(), time.process_time()
        loaded = read(path, policy)
        t_read, c_read = time.perf_counter() - t0, time.process_time() - c0
    assert len(loaded) == args.n and np.array_equal(loaded.next, ex.next)

    t0, c0 = time.perf_counter(), time.process_time()
    loc = localize(policy, loaded)
    t_score, c_score = time.perf_counter() - t0, time.process_time() - c0

    # baselines in the same process: the reference interpreter on a subset, and one predicate vectorized
    sub = loaded.subset(np.arange(min(INTERP_SUBSET, args.n)))
    acts = policy.domain.actions
    t0 = time.perf_counter()
    for i in range(len(sub)):
        interp.step(policy, acts[int(sub.prev[i])], sub.state(i))
    t_interp = (time.perf_counter() - t0) * args.n / len(sub)
    t0 = time.perf_counter()
    eval_expr(policy.rules[0].pred, loaded, policy.default_params())
    t_one = time.perf_counter() - t0

    total = t_read + t_score
    made = "generated, file reused" if reused else "generated and written"
    print(f"{args.n:,} socnav examples, {args.n // args.episode_length:,} episodes, "
          f"{size / 1e6:.1f} MB MCAP ({made} in {t_gen:.1f} s, not timed)")
    # CPU seconds beside wall seconds: on a shared 2-core machine the wall clock also counts waiting
    print(f"read + validate: {t_read:6.2f} s  {args.n / t_read:12,.0f} examples/s  (CPU {c_read:.2f} s)")
    print(f"score:           {t_score:6.2f} s  {args.n / t_score:12,.0f} examples/s  (CPU {c_score:.2f} s; "
          f"{len(policy.rules)} predicates, recall/precision, closed loop)")
    verdict = "met" if total < TARGET_SECONDS else "MISSED"
    print(f"total:           {total:6.2f} s  (CPU {c_read + c_score:.2f} s; target {TARGET_SECONDS:.0f} s: "
          f"{verdict})")
    print(f"baseline: reference interpreter {t_interp:8.1f} s for all examples (extrapolated from "
          f"{len(sub):,}; {t_interp / t_score:,.0f}x the vectorized scoring); one predicate vectorized "
          f"{t_one:.3f} s")
    print(f"satisfaction {loc.satisfaction:.4f}, always stay {loc.baseline_stay:.4f}, "
          f"closed loop {loc.closed_loop:.4f}, recall {loc.transition_recall:.3f}, "
          f"precision {loc.transition_precision:.3f}, faulty {len(loc.faulty)} of {len(loc.transitions)}")


if __name__ == "__main__":
    main()
