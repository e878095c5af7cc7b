"""Seconds for `idipsc repair`: examples/door.asp against door demonstrations, and SRTR on pips' nice_srtr.

Run: /work/venv/bin/python bench/bench_repair.py [--n 2000] [--repeat 3]
The door demonstrations come from the simulator's hand-written `door` oracle (idipsc.sim.oracles) over
random socnav states; the pips figures are set beside tests/data/pips/BASELINE.md's as ratios.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
from socnav_states import random_socnav_inputs

from idipsc.demos.examples import Examples
from idipsc.domain import SOCNAV
from idipsc.synth.idips import Options, RepairResult, repair

ROOT = Path(__file__).resolve().parents[1]
DOOR = ROOT / "examples" / "door.asp"
PIPS = ROOT / "tests" / "data" / "pips"
DOOR_LINE = "    to Halt   when !door_open && norm(door_pos) < door_stop;\n"
PIPS_SRTR_SECONDS = 0.17  # BASELINE.md: `srtr` on nice_srtr/merged.json with the shipped dipsl3 sketches
PIPS_DIPR_SECONDS = 0.20  # BASELINE.md: `dipr` on nice_dipr/merged.json with the same sketches


def oracle_demos(n: int, seed: int, *, by_policy: bool = False) -> Examples:
    """`n` random hallway states, each with a random previous action, labelled by the simulator's door
    oracle, or (`by_policy`) by examples/door.asp itself."""
    from idipsc.sim.oracles import make_oracle

    rng = np.random.default_rng(seed)
    inputs = random_socnav_inputs(rng, n)
    prev = rng.integers(0, len(SOCNAV.actions), n).astype(np.int64)
    ex = Examples(
        SOCNAV,
        inputs,
        prev,
        prev.copy(),
        np.arange(n, dtype=np.int64) // 50,
        (np.arange(n) % 50) * 0.1,
        np.ones(n),
        ("oracle:door",) * n,
    )
    if by_policy:
        from idipsc.analysis.vector import decide
        from idipsc.pipeline import load_policy

        ex.next[:] = decide(load_policy(DOOR)[0], ex)
        return ex
    oracle = make_oracle("door")
    nxt = [SOCNAV.actions.index(oracle(SOCNAV.actions[int(prev[i])], ex.state(i))) for i in range(n)]
    ex.next[:] = np.asarray(nxt, dtype=np.int64)
    return ex


# Wall-clock seconds, with this process's CPU seconds beside them: on a loaded machine (other jobs on the
# same 2 cores) the CPU time is the better estimate of what an idle machine's wall clock would show.
_CPU: list[float] = []


def timed(fn, repeat: int) -> tuple[float, RepairResult]:  # type: ignore[no-untyped-def]
    times, cpus, res = [], [], None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        res = fn()
        times.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    assert res is not None
    _CPU.append(statistics.median(cpus))
    return statistics.median(times), res


def cpu() -> str:
    return f" (cpu {_CPU[-1]:.2f} s)" if _CPU else ""


def pips_runs(repeat: int) -> None:
    """SRTR and predicate repair of the shipped nice/dipsl3 policy, on all timesteps and windowed (k = 3)."""
    import sys

    from idipsc.demos.window import window
    from idipsc.pipeline import compile_file
    from idipsc.pips_import import import_pips
    from idipsc.pips_translate import ObstacleInput

    sys.path.insert(0, str(ROOT / "tests" / "repair"))
    from repair_pips_data import pips_examples  # the obstacle-list workaround the tests use

    text = import_pips(PIPS / "experiments" / "nice" / "dipsl3", obstacles=ObstacleInput("human_states", 10))
    path = "/tmp/idipsc-bench-dipsl3.asp"
    comp = compile_file(path, text=text)
    assert comp.ok and comp.policy is not None, comp.diagnostics
    runs = (("srtr", "nice_srtr", True, PIPS_SRTR_SECONDS), ("dipr", "nice_dipr", False, PIPS_DIPR_SECONDS))
    for name, folder, params_only, pips_s in runs:
        full = pips_examples(PIPS / "experiments" / folder / "merged.json", comp.policy.domain)
        for label, demos in (("all timesteps", full), ("windowed k=3", window(full, 3, rest=0.0))):
            opts = Options(params_only=params_only, timeout=300)
            secs, res = timed(lambda d=demos, o=opts: repair(path, text, d, None, o), repeat)  # type: ignore[misc]
            fixed = sum(1 for s in res.scores if s.before is not None and s.before < 1 and s.after == 1)
            print(
                f"{name} {folder}/merged.json, {label} ({len(demos)} examples): {secs:.2f} s{cpu()} vs pips "
                f"{pips_s} s (ratio {secs / pips_s:.1f}x wall, {_CPU[-1] / pips_s:.1f}x cpu); "
                f"satisfaction {res.before.satisfaction:.3f} → "
                f"{res.after.satisfaction:.3f} (always stay {res.after.baseline_stay:.3f}); lines below "
                f"--min-score {len(res.before.faulty)} → {len(res.after.faulty)}; lines brought to 1: {fixed}; "
                f"changes {len(res.changes)}"
            )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    door = DOOR.read_text(encoding="utf-8")
    no_cond = door.replace("when door_open && norm(human_pos[0]) > near;", "when norm(human_pos[0]) > near;")
    cases = (
        ("door.asp without its door line", door.replace(DOOR_LINE, ""), "door.asp", True),
        ("door.asp without `door_open &&` on Halt → GoAlone", no_cond, "door.asp", True),
        ("door.asp as shipped", door, "the simulator's door", False),
        ("door.asp without its door line", door.replace(DOOR_LINE, ""), "the simulator's door", False),
    )
    for label, text, oracle, by_policy in cases:
        demos = oracle_demos(args.n, 1, by_policy=by_policy)
        secs, res = timed(lambda t=text, d=demos: repair(str(DOOR), t, d, None, Options()), args.repeat)  # type: ignore[misc]
        print(
            f"repair {label} on {len(demos)} examples labelled by {oracle}: {secs:.2f} s{cpu()} (target <= 5 s); "
            f"satisfaction {res.before.satisfaction:.3f} → {res.after.satisfaction:.3f}; "
            f"{len(res.changes)} changes; min-score reached: {res.reached}"
        )
    pips_runs(args.repeat)


if __name__ == "__main__":
    main()
