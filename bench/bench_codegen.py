"""Benchmark: ns per decision of examples/door.asp as compiled C, as emitted Python, and interpreted.

Run: /work/venv/bin/python bench/bench_codegen.py [--states 1000000] [--dict-states 1000]
     [--python-decisions 200000] [--interp-decisions 20000] [--repeat 5] [--policy examples/door.asp]
One run measures all three on hallway states drawn once (seed 0). The C driver loops over `--states`
pre-generated states read from a file, timed in C with clock_gettime (best of `--repeat` passes). The
emitted Python and the interpreter step over the same first `--dict-states` states in their dict form, in
turn (best of `--repeat`): few enough to stay in cache, as a state built just before its decision is on a
robot or in the simulator (100,000 distinct dicts would mostly measure memory latency, and that for the
emitted Python more than for the slower interpreter). A second C row times the first `--dict-states`
states alone, in cache, to tell the policy's own cost from the memory traffic of 10^6 states (168 bytes
each for socnav). Each decision gets its own current action (the actions in turn). Before timing, all
three are checked to choose the same actions on those states.
Targets: C at most 50 ns per decision; emitted Python at least 20x faster than the interpreter.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
import numpy.typing as npt

from idipsc import interp, ir
from idipsc.backend.c import emit_c, state_layout
from idipsc.backend.python import emit_python, load_module
from idipsc.pipeline import load_policy

C_TARGET_NS = 50.0
PY_TARGET_RATIO = 20.0
CFLAGS = ["-std=c99", "-O2", "-fno-fast-math", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror", "-pedantic"]

DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "{name}.h"

/* usage: driver STATES_FILE N REPEAT CHECK_N ROUNDS: prints the first CHECK_N decisions, then the ns
   per decision of the best of REPEAT timings of ROUNDS passes over the N states */
int main(int argc, char **argv)
{{
    if (argc != 6) return 2;
    long n = atol(argv[2]), check = atol(argv[4]), rounds = atol(argv[5]);
    int repeat = atoi(argv[3]);
    {name}_state_t *states = malloc((size_t)n * sizeof *states);
    FILE *f = fopen(argv[1], "rb");
    if (states == NULL || f == NULL || fread(states, sizeof *states, (size_t)n, f) != (size_t)n) return 3;
    fclose(f);
    for (long i = 0; i < check; i++)
        printf("%d\n", (int){name}_step(({name}_action_t)(i % {n_actions}), &states[i], &{name}_default_params));
    double best = 1e300;
    unsigned long sum = 0;
    for (int r = 0; r < repeat; r++) {{
        struct timespec t0, t1;
        int current = 0;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        for (long k = 0; k < rounds; k++) {{
            for (long i = 0; i < n; i++) {{
                sum += (unsigned long){name}_step(({name}_action_t)current, &states[i], &{name}_default_params);
                current = current + 1 == {n_actions} ? 0 : current + 1;  /* the actions in turn, no modulo */
            }}
        }}
        clock_gettime(CLOCK_MONOTONIC, &t1);
        double ns = (double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec);
        if (ns < best) best = ns;
    }}
    printf("ns %.3f checksum %lu\n", best / (double)n / (double)rounds, sum);
    free(states);
    return 0;
}}
"""


def hallway_states(policy: ir.Policy, n: int, seed: int) -> npt.NDArray[np.void]:
    """n socnav-like states as one array whose rows have the layout of NAME_state_t (numpy's aligned
    structured dtype is the C struct layout of these fields)."""
    rng = np.random.default_rng(seed)
    fields = state_layout(policy, "bench")
    dtype = np.dtype([(fields[s.name], "?" if s.kind == "bool" else "f8",
                       (*(() if s.size is None else (s.size,)), *((2,) if s.kind == "vec" else ())))
                      for s in policy.domain.inputs], align=True)
    out = np.zeros(n, dtype)
    for s in policy.domain.inputs:
        shape = out[fields[s.name]].shape
        if s.kind == "bool":
            out[fields[s.name]] = rng.random(shape) < 0.6
        else:
            out[fields[s.name]] = rng.uniform(-1.0, 6.0, shape) if s.kind == "vec" else rng.uniform(-5, 5, shape)
    if "human_present" in fields and "human_pos" in fields:
        absent = ~out[fields["human_present"]]
        out[fields["human_pos"]][absent] = (100.0, 0.0)  # an empty slot, as the simulator fills it
        out[fields["human_vel"]][absent] = (0.0, 0.0)
    return out


def as_dicts(policy: ir.Policy, rows: npt.NDArray[np.void]) -> list[dict[str, object]]:
    fields = state_layout(policy, "bench")
    return [{s.name: row[fields[s.name]].tolist() for s in policy.domain.inputs} for row in rows]


def mean_ns(step: Callable[[str, Mapping[str, object]], object], cases: list[tuple[str, dict[str, object]]],
            decisions: int) -> float:
    """The mean time of one decision over about `decisions` decisions."""
    rounds = max(1, decisions // len(cases))
    t0 = time.perf_counter_ns()
    for _ in range(rounds):
        for current, state in cases:
            step(current, state)
    return (time.perf_counter_ns() - t0) / (rounds * len(cases))


def run_c(policy: ir.Policy, rows: npt.NDArray[np.void], repeat: int, check: int,
          hot: int) -> tuple[float, float, list[str]]:
    """ns per decision over all `rows` (streamed from memory) and over the first `hot` (in cache), and the
    first `check` decisions."""
    gcc = shutil.which("gcc")
    if gcc is None:
        sys.exit("bench_codegen: gcc is needed")
    with tempfile.TemporaryDirectory(prefix="idipsc-bench-") as tmp:
        work = Path(tmp)
        header, source = emit_c(policy, name="bench")
        (work / "bench.h").write_text(header)
        (work / "bench.c").write_text(source)
        (work / "driver.c").write_text(DRIVER.format(name="bench", n_actions=len(policy.domain.actions)))
        subprocess.run([gcc, *CFLAGS, "-o", "driver", "driver.c", "bench.c", "-lm"], cwd=work, check=True)
        rows.tofile(work / "states.bin")
        driver = [str(work / "driver"), str(work / "states.bin")]
        proc = subprocess.run([*driver, str(len(rows)), str(repeat), str(check), "1"], capture_output=True,
                              text=True, check=True)
        rounds = max(1, len(rows) // hot)
        in_cache = subprocess.run([*driver, str(hot), str(repeat), "0", str(rounds)], capture_output=True,
                                  text=True, check=True)
    lines = proc.stdout.split("\n")
    decisions = [policy.domain.actions[int(x)] for x in lines[:check]]
    return float(lines[check].split()[1]), float(in_cache.stdout.split()[1]), decisions


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--policy", type=Path, default=Path(__file__).resolve().parents[1] / "examples" / "door.asp")
    ap.add_argument("--states", type=int, default=1_000_000)
    ap.add_argument("--dict-states", type=int, default=1_000)
    ap.add_argument("--python-decisions", type=int, default=200_000)
    ap.add_argument("--interp-decisions", type=int, default=20_000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    policy, _ = load_policy(args.policy)
    actions = policy.domain.actions
    rows = hallway_states(policy, args.states, seed=0)
    n_dict = min(args.dict_states, args.states)
    cases = [(actions[i % len(actions)], s) for i, s in enumerate(as_dicts(policy, rows[:n_dict]))]
    module = load_module(emit_python(policy, name="bench"), "bench")
    c_ns, c_hot_ns, c_decisions = run_c(policy, rows, args.repeat, n_dict, n_dict)

    want = [interp.step(policy, a, s) for a, s in cases]
    assert [module.step(a, s).value for a, s in cases] == want, "emitted Python disagrees"
    assert c_decisions == want, "compiled C disagrees"

    # Interleaved, so that a busy machine slows both alike; the best run of each counts.
    py_ns = int_ns = float("inf")
    for _ in range(args.repeat):
        py_ns = min(py_ns, mean_ns(module.step, cases, args.python_decisions))
        int_ns = min(int_ns, mean_ns(lambda a, s: interp.step(policy, a, s), cases, args.interp_decisions))
    print(f"{args.policy.name}: ns per decision, best of {args.repeat} (C: {args.states:,} states; emitted "
          f"Python and interpreter: {n_dict:,} dict states, {args.python_decisions:,} and "
          f"{args.interp_decisions:,} decisions)")
    print(f"{'backend':<24}{'ns/decision':>14}{'vs interpreter':>18}")
    rows_out = (("C (gcc -O2)", c_ns), (f"  C, {n_dict:,} in cache", c_hot_ns), ("emitted Python", py_ns),
                ("interpreter", int_ns))
    for label, ns in rows_out:
        print(f"{label:<24}{ns:>14.1f}{int_ns / ns:>17.0f}x")
    c_ok, py_ok = c_ns <= C_TARGET_NS, int_ns / py_ns >= PY_TARGET_RATIO
    print(f"targets: C <= {C_TARGET_NS:.0f} ns: {'met' if c_ok else 'MISSED'}; emitted Python >= "
          f"{PY_TARGET_RATIO:.0f}x the interpreter: {'met' if py_ok else 'MISSED'} ({int_ns / py_ns:.1f}x)")


if __name__ == "__main__":
    main()
