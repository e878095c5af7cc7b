"""Benchmark: simulated seconds per wall-clock second and 60 s trials per minute in a 10-human hallway."""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from idipsc.sim.runner import Policy, go_alone, load_policy, run_trial
from idipsc.sim.scenarios import Scenario, staged, trial_scenario
from idipsc.sim.world import World

ROOT = Path(__file__).resolve().parent.parent
TARGET = 50.0  # × real time per core, with a compiled policy


def physics_only(scenarios: list[Scenario]) -> float:
    """The world alone: humans and contacts stepping, the robot commanded to stand (no state, no policy)."""
    sim = 0.0
    for sc in scenarios:
        world = World(sc)
        for _ in range(round(sc.time_limit * 10)):
            world.step(np.zeros(2))
        sim += world.t
    return sim


def with_policy(policy: Policy, scenarios: list[Scenario]) -> float:
    """The whole loop of `idipsc sim`: state every step, the policy, the controller, metrics."""
    return sum(run_trial(policy, sc, stop_at_goal=False).result.duration for sc in scenarios)


def measure(label: str, run: Callable[[], float], rows: list[tuple[str, float, float, float]]) -> None:
    w0, c0 = time.perf_counter(), time.process_time()
    sim = run()
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    rows.append((label, sim / wall, sim / cpu, 60.0 * wall / sim))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--trials", type=int, default=4, help="60 s trials per case")
    ap.add_argument("--humans", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--policy", default=str(ROOT / "examples" / "nice.asp"), help="the compiled policy to time")
    args = ap.parse_args()

    crowd = [trial_scenario("hallway", args.seed, k, args.humans) for k in range(args.trials)]
    empty = [staged() for _ in range(args.trials)]
    rows: list[tuple[str, float, float, float]] = []
    measure("physics only (baseline)", lambda: physics_only(crowd), rows)
    measure("empty hallway, goalone", lambda: with_policy(go_alone, empty), rows)
    measure(f"{args.humans} humans, goalone (callable)", lambda: with_policy(go_alone, crowd), rows)
    measure(f"{args.humans} humans, nice oracle (Python)", lambda: with_policy(load_policy("nice"), crowd), rows)
    compiled: Policy | None = None
    try:
        compiled = load_policy(args.policy)
    except Exception as exc:  # the backend is another issue's work; report, do not fail the benchmark
        print(f"(compiled policy {args.policy} not timed: {exc})")
    if compiled is not None:
        name = Path(args.policy).name
        measure(f"{args.humans} humans, {name} (emitted Python)", lambda: with_policy(compiled, crowd), rows)

    print(f"{args.trials} trials of 60 s each per case, one process")
    print(f"{'case':44s} {'× real time':>12s} {'× per CPU s':>12s} {'trials/min':>11s}")
    for label, rt_wall, rt_cpu, sec_per_trial in rows:
        print(f"{label:44s} {rt_wall:12.1f} {rt_cpu:12.1f} {60.0 / sec_per_trial:11.1f}")
    base = rows[0][2]
    last = rows[-1]
    print(f"policy loop overhead over physics alone: {100 * (base / last[2] - 1):.0f}% (CPU time)")
    verdict = "meets" if last[2] >= TARGET else "misses"
    print(f"target ≥ {TARGET:.0f}× real time per core with a compiled policy: {verdict} ({last[2]:.1f}×)")


if __name__ == "__main__":
    main()
