"""Synthesis benchmark: seconds and feature counts beside the pips C++ tool's figures (BASELINE.md).

Run: /work/venv/bin/python bench/bench_synth.py [--quick]
The socnav problem is 5,000 examples of random hallway states labelled by examples/door.asp with 1% label
noise (a hand-written rule set; the simulator's recorder is not needed).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "synth"))

from synthgen import random_socnav  # noqa: E402

from idipsc.analysis.localize import localize  # noqa: E402
from idipsc.analysis.vector import decide  # noqa: E402
from idipsc.demos.examples import Examples  # noqa: E402
from idipsc.pipeline import compile_file, load_policy  # noqa: E402
from idipsc.synth import ldips  # noqa: E402
from idipsc.synth import params as P  # noqa: E402
from idipsc.synth.enumerate import FeatureSet, build_features  # noqa: E402

PIPS = Path(__file__).resolve().parents[1] / "tests" / "data" / "pips"  # bundled, see its README
# pips `ldips-l3` on the same files (BASELINE.md): (seconds, features) per feature depth
PIPS_NICE = {2: (0.49, 136), 3: (1.16, 1747)}
PIPS_TOY = (0.05, 4)


def _synth(examples: Examples, depth: int, jobs: int = 1) -> tuple[float, FeatureSet, str, float]:
    start, cpu = time.perf_counter(), time.process_time()
    fs = build_features(examples, depth=depth)
    t_feat = time.perf_counter() - start
    rules, _, _ = ldips.synthesize_policy(examples, fs, ldips.Options(jobs=jobs))
    text = ldips.policy_text(examples.domain, rules, "// bench\n")
    seconds = time.perf_counter() - start
    # CPU seconds too: on a shared machine the wall clock mostly measures the other jobs
    cpu = time.process_time() - cpu
    comp = compile_file("bench.asp", text=text)
    assert comp.ok and comp.policy is not None
    sat = localize(comp.policy, examples).satisfaction
    print(f"    features {t_feat:.2f} s; {fs.enumerated} enumerated, {len(fs)} after pruning; "
          f"satisfaction {sat:.4f}; CPU {cpu:.2f} s (load average {os.getloadavg()[0]:.1f})")
    return seconds, fs, text, sat


def _fast_vs_z3(examples: Examples, fs: FeatureSet, n_features: int) -> None:
    """The single-atom threshold problems of one transition: the sort-and-scan path against z3 alone."""
    counts = np.bincount(examples.prev * 10 + examples.next, minlength=100)
    counts[[a * 11 for a in range(10)]] = 0  # not the stays
    key = int(np.argmax(counts))
    src, dst = divmod(key, 10)
    reach = examples.prev == src
    pos, neg = reach & (examples.next == dst), reach & (examples.next != dst)
    values = fs.values[:n_features][:, reach]
    w = examples.weight[reach]
    p, n = pos[reach], neg[reach]
    start = time.perf_counter()
    fit = P.best_atoms(values, w * p, w * n)
    fast = time.perf_counter() - start
    start = time.perf_counter()
    z3_scores = [max(P.single_atom_z3(values[i], op, p, n, w, timeout=60).score for op in ("<", ">"))
                 for i in range(n_features)]
    slow = time.perf_counter() - start
    agree = sum(abs(z - f) < 1e-9 or z > f for z, f in zip(z3_scores, fit.score, strict=True))
    print(f"    fast path vs z3 only on {n_features} features x {int(reach.sum())} examples "
          f"({examples.domain.actions[src]} -> {examples.domain.actions[dst]}): "
          f"{fast * 1e3:.1f} ms vs {slow:.2f} s (x{slow / max(fast, 1e-9):.0f}); z3 >= scan on {agree}")


def socnav_examples(n: int, seed: int) -> Examples:
    policy, _ = load_policy(ROOT / "examples" / "door.asp")
    ex = random_socnav(n, seed)
    nxt = decide(policy, ex)
    rng = np.random.default_rng(seed + 1)
    flip = rng.random(n) < 0.01
    return replace(ex, next=np.where(flip, rng.integers(0, len(ex.domain.actions), n), nxt).astype(np.int64))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true", help="depth 2 only, smaller z3 comparison")
    parser.add_argument("--jobs", type=int, default=1)
    args = parser.parse_args()
    depths = (2,) if args.quick else (2, 3)
    from idipsc.demos.pips import read_pips

    toy = read_pips(PIPS / "examples" / "toy.json")
    print("toy.json (100 examples)")
    secs, fs, _, _ = _synth(toy, 2)
    print(f"  depth 2: {secs:.2f} s  (pips {PIPS_TOY[0]} s, ratio x{secs / PIPS_TOY[0]:.1f})")

    nice = read_pips(PIPS / "experiments" / "nice_dipr" / "merged.json")
    print(f"nice_dipr/merged.json ({len(nice)} examples, all timesteps; pips: 42 windowed)")
    for depth in depths:
        secs, fs, _, _ = _synth(nice, depth, args.jobs)
        ps, pf = PIPS_NICE[depth]
        print(f"  depth {depth}: {secs:.2f} s  (pips {ps} s on 42 windowed examples, ratio x{secs / ps:.1f}); "
              f"{len(fs)} features (pips {pf})")
    _fast_vs_z3(nice, fs, 5 if args.quick else 10)

    socnav = socnav_examples(5000, seed=1)
    print(f"socnav, {len(socnav)} examples labelled by examples/door.asp with 1% noise")
    for depth in depths:
        secs, fs, _, _ = _synth(socnav, depth, args.jobs)
        print(f"  depth {depth}: {secs:.2f} s (target at depth 2: <= 30 s)")
    _fast_vs_z3(socnav, fs, 2 if args.quick else 4)


if __name__ == "__main__":
    main()
