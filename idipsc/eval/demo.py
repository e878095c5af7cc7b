"""The README's main job: record door demonstrations, repair nice.asp, evaluate, emit C, compile, run."""

from __future__ import annotations

import math
import shutil
import subprocess
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from idipsc import interp, ir
from idipsc.backend.c import emit_c
from idipsc.demos.examples import Examples
from idipsc.demos.mcap_format import write_mcap
from idipsc.domain import InputSpec
from idipsc.eval import learn, plots
from idipsc.eval.report import Check, code_block, dump_json, write_markdown
from idipsc.eval.trials import Entry, Plan, evaluate, markdown, table
from idipsc.fileio import write_atomic
from idipsc.pipeline import load_policy

ProgressFactory = Callable[[str], Callable[[int, int], None] | None]
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
DOOR_EPISODES = 8
DOOR_ROUNDS = 2  # the paper's iterate step: deploy the repaired policy, record corrections, repair again
DOOR_TRIALS = 24
# The strict flags of the issue: the emitted C must be plain C99 without a single warning.
GCC_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2")


@dataclass
class DemoResult:
    out: Path
    report: Path
    demos: Path
    before: float
    after: float
    pngs: list[Path] = field(default_factory=list)
    c_lines: list[str] = field(default_factory=list)
    seconds: float = 0.0

    def summary_lines(self) -> list[str]:
        return [
            f"door success: nice.asp {100 * self.before:.0f}% → repaired {100 * self.after:.0f}%",
            *self.c_lines,
            f"demonstrations: {self.demos}",
            f"report: {self.report}",
            "pictures: " + ", ".join(str(p) for p in self.pngs),
            f"done in {self.seconds:.0f} s",
        ]


def starting_policy() -> str:
    """examples/nice.asp, or examples/door.asp without its door line when nice.asp is not there."""
    nice = EXAMPLES / "nice.asp"
    if nice.is_file():
        return nice.read_text(encoding="utf-8")
    lines = (EXAMPLES / "door.asp").read_text(encoding="utf-8").splitlines(keepends=True)
    return "".join(ln for ln in lines if "door_open" not in ln)


def run(
    out: Path,
    *,
    jobs: int = 2,
    seed: int = 0,
    progress: ProgressFactory = lambda label: None,
    note: Callable[[str], None] = lambda text: None,
) -> DemoResult:
    t0 = time.monotonic()
    out.mkdir(parents=True, exist_ok=True)
    note(f"recording {DOOR_EPISODES} door demonstrations …")
    spec = learn.DemoSpec("door", DOOR_EPISODES, seed * 1000 + 7, "door")
    demos = learn.record(spec, progress=progress("demonstrations"))
    before_text = starting_policy()
    write_atomic(out / "nice.asp", before_text)
    note(f"repairing nice.asp with {len(demos)} examples …")
    after_text, every = learn.iterate(before_text, demos, spec, DOOR_ROUNDS, path=str(out / "nice.asp"),
                                      timeout=120.0, jobs=jobs, progress=progress, note=note)
    write_atomic(out / "nice_door.asp", after_text)
    demos = every  # the first demonstrations and the corrections: written, and scored, together
    demo_path = out / "door_demos.mcap"
    write_mcap(demo_path, demos)
    sat = (learn.satisfaction(before_text, demos), learn.satisfaction(after_text, demos))
    note(f"evaluating both on {DOOR_TRIALS} door trials …")
    entries = [Entry("nice.asp", str(out / "nice.asp")), Entry("repaired", str(out / "nice_door.asp"))]
    ev = evaluate(
        entries, Plan(kind="door", seed=seed, trials=DOOR_TRIALS), jobs=jobs, progress=progress("door trials")
    )
    before, after = (ev.summary(e.name)["success"].mean for e in entries)
    pngs = [plots.rate_figure(ev, out, "demo_door_success"), *plots.metric_figures(ev, out, "demo_door")]
    c_lines = emit_and_run_c(out / "nice_door.asp", out, demos, note)
    checks = [
        Check(
            "the repaired policy succeeds more often on door trials",
            f"{100 * before:.0f}% → {100 * after:.0f}%",
            after > before,
        ),
        Check(
            "the repair raises satisfaction of the door demonstrations",
            f"{100 * sat[0]:.1f}% → {100 * sat[1]:.1f}%",
            sat[1] > sat[0],
        ),
    ]
    body = markdown(table(ev)) + "\n" + "\n".join(f"- {ln}" for ln in c_lines) + "\n"
    report = out / "demo.md"
    write_markdown(
        report,
        "demo: repairing nice.asp for a closed door",
        "Fig. doorTable: Nice-I 2% success on door trials, NiceDoor-I (repaired) 100%.",
        body,
        pngs,
        checks,
        [
            ("before: nice.asp", code_block(before_text, "asp")),
            ("after: nice_door.asp", code_block(after_text, "asp")),
        ],
    )
    dump_json(
        out / "demo.json",
        {
            **ev.to_json(),
            "satisfaction": {"before": sat[0], "after": sat[1]},
            "checks": [c.to_dict() for c in checks],
        },
    )
    return DemoResult(out, report, demo_path, before, after, pngs, c_lines, time.monotonic() - t0)


def _c_value(spec: InputSpec, value: object) -> str:
    """One input of a state as a C initializer (vectors and arrays as nested braces, %.17g doubles)."""
    if isinstance(value, list):
        return "{" + ", ".join(_c_value(spec, v) for v in value) + "}"
    if isinstance(value, bool):
        return "true" if value else "false"
    return f"{float(value)!r}" if math.isfinite(float(value)) else "0.0"  # type: ignore[arg-type]


def driver_source(name: str, policy: ir.Policy, cases: Sequence[tuple[str, dict[str, object]]]) -> str:
    """A C99 program that runs `NAME_step` on each (current action, state) and prints the next action."""
    lines = [
        f"/* A tiny driver for {name}.h: a few states from the demonstrations. */",
        "#include <stdio.h>",
        f'#include "{name}.h"',
        "",
        "int main(void) {",
        f"    static const {name}_state_t states[{len(cases)}] = {{",
    ]
    for _, state in cases:
        fields = ", ".join(f".{spec.name} = {_c_value(spec, state[spec.name])}" for spec in policy.domain.inputs)
        lines.append(f"        {{{fields}}},")
    lines.append("    };")
    currents = ", ".join(f"{name}_{prev}" for prev, _ in cases)
    lines += [
        f"    static const {name}_action_t current[{len(cases)}] = {{{currents}}};",
        "    int i;",
        f"    for (i = 0; i < {len(cases)}; i++) {{",
        f"        {name}_action_t next = {name}_step(current[i], &states[i], &{name}_default_params);",
        f'        printf("%s -> %s\\n", {name}_action_name(current[i]), {name}_action_name(next));',
        "    }",
        "    return 0;",
        "}",
        "",
    ]
    return "\n".join(lines)


def pick_cases(demos: Examples, k: int = 6) -> list[tuple[str, dict[str, object]]]:
    """A few demonstrated (previous action, state) pairs: the first switches, then the first steps."""
    actions = demos.domain.actions
    switches = [i for i in range(len(demos)) if demos.prev[i] != demos.next[i]]
    chosen = (switches + [i for i in range(len(demos)) if i not in set(switches)])[:k]
    return [(actions[int(demos.prev[i])], demos.state(i)) for i in sorted(chosen)]


def emit_and_run_c(policy_path: Path, out: Path, demos: Examples, note: Callable[[str], None]) -> list[str]:
    """Emit C, compile it and a driver with strict gcc flags, run it, and compare with the interpreter."""
    gcc = shutil.which("gcc")
    if gcc is None:
        return ["C: gcc not found, so the emitted C was not compiled"]
    note("emitting C, compiling it with strict flags and running a driver …")
    policy, _ = load_policy(policy_path)
    name = "nice_door"
    header, source = emit_c(policy, name=name)
    c_dir = out / "c"
    write_atomic(c_dir / f"{name}.h", header)
    write_atomic(c_dir / f"{name}.c", source)
    cases = pick_cases(demos)
    write_atomic(c_dir / "driver.c", driver_source(name, policy, cases))
    exe = c_dir / "driver"
    cmd = [
        gcc,
        *GCC_FLAGS,
        "-ffp-contract=off",
        "-o",
        str(exe),
        str(c_dir / "driver.c"),
        str(c_dir / f"{name}.c"),
        "-lm",
    ]
    comp = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if comp.returncode != 0:
        raise RuntimeError(f"gcc rejected the emitted C:\n{comp.stderr}")
    run = subprocess.run([str(exe)], capture_output=True, text=True, check=True, timeout=30)
    got = run.stdout.splitlines()
    want = [f"{prev} -> {interp.step(policy, prev, state)}" for prev, state in cases]
    agree = sum(g == w for g, w in zip(got, want, strict=False))
    return [
        f"C: {c_dir / name}.c compiled with gcc {' '.join(GCC_FLAGS)} (no warnings)",
        f"C: the driver chose the interpreter's action on {agree}/{len(want)} demonstrated states: " + "; ".join(got),
    ]
