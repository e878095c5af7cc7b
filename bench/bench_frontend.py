"""Benchmark: parse, resolve and check a generated 5,000-line socnav policy (target: under 2 s in total).

Run: /work/venv/bin/python bench/bench_frontend.py [--lines 5000] [--repeat 5] [--seed 0]
Figures are medians of `--repeat` runs in one process (after one warm-up run, so the grammar is compiled
and the stdlib read). Two baselines measured in the same process put them in proportion: lark's parse of
the same text alone (no AST building), and the front end on a 500-line policy scaled by the line ratio.
"""

from __future__ import annotations

import argparse
import itertools
import os
import random
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from lark import Lark

from idipsc.dims import lower
from idipsc.parse import parse_module
from idipsc.pipeline import compile_file
from idipsc.printer import format_text
from idipsc.recursion import deep_recursion
from idipsc.resolve import resolve_file
from idipsc.resources import grammar_text

TARGET_S = 2.0
ACTIONS = ("GoAlone", "Halt", "Follow", "Pass")


def _atom(rng: random.Random, lengths: list[str], speeds: list[str], fns: list[str]) -> str:
    i, j = rng.randrange(3), rng.randrange(3)
    op = rng.choice(["<", "<=", ">", ">="])
    length, speed = rng.choice(lengths), rng.choice(speeds)
    return rng.choice([
        f"norm(human_pos[{i}]) {op} {length}",
        f"(human_pos[{i}] - human_pos[{j}]).x {op} {length}",
        f"(robot_vel - human_vel[{i}]).x {op} {speed}",
        f"dist(human_pos[{i}], goal) {op} {length} + 30 cm",
        f"dot(robot_vel, human_pos[{i}]) / norm(human_pos[{i}]) {op} {speed}",
        f"abs(angle_diff(angle(human_pos[{i}]), angle(goal))) {op} {rng.randrange(5, 90)} deg",
        f"norm(door_pos) {op} {length} * 2",
        f"{rng.choice(fns)}(human_pos[{i}], human_vel[{i}]) {op} {rng.choice([1, 2, 3])} s",
        "!door_open",
        f"human_present[{i}]",
        f"!human_present[{j}]",
    ])


def generate(lines: int, seed: int) -> str:
    """A policy of about `lines` lines in the canonical layout: params, helpers, and many blocks."""
    rng = random.Random(seed)
    n_params = max(4, lines // 25)
    head = ["// A generated policy for bench/bench_frontend.py: realistic predicates, many blocks.", "use socnav;",
            ""]
    lengths, speeds = [], []
    for k in range(n_params):
        if k % 3 == 2:
            speeds.append(f"v{k}")
            head.append(f"param v{k}: m/s = {rng.uniform(-1, 2):.2f} m/s;  // closing speed threshold {k}")
        else:
            lengths.append(f"d{k}")
            head.append(f"param d{k}: m = {rng.randrange(20, 500)} cm;")
    fns = []
    for k in range(max(2, lines // 500)):
        fns.append(f"ttc{k}")
        head.append(f"fn ttc{k}(p: vec[m], v: vec[m/s]) -> num[s] = norm(p) / max(norm(v - robot_vel), "
                    f"{k + 1} cm/s);")
    head.append("")
    out = "\n".join(head) + "\n"
    block = 0
    while out.count("\n") < lines:
        sources = rng.sample(ACTIONS, rng.choice([1, 1, 2]))
        rules = []
        for _ in range(rng.randrange(2, 7)):
            atoms = [_atom(rng, lengths, speeds, fns) for _ in range(rng.randrange(1, 6))]
            pred = atoms[0]
            for a in atoms[1:]:
                pred += rng.choice([" && ", " && ", " || "]) + a
            rules.append(f"    to {rng.choice(ACTIONS)} when {pred};")
        text = f"// block {block}\nfrom {', '.join(sources)} {{\n" + "\n".join(rules) + "\n}\n"
        out += format_text(text) + "\n"  # count lines as `fmt` lays them out (long rules take several)
        block += 1
    return format_text(out)


def _median(fn: Callable[[int], object], repeat: int) -> tuple[float, float]:
    """Median wall-clock and CPU seconds of `fn(run)` (CPU time is what a loaded, shared machine inflates
    least). Run 0 is a warm-up."""
    fn(0)
    wall, cpu = [], []
    for run in range(1, repeat + 1):
        t0, c0 = time.perf_counter(), time.process_time()
        fn(run)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu)


def measure(text: str, path: Path, repeat: int) -> dict[str, tuple[float, float]]:
    """Each run sees a new text (a comment line differs), so parse_module's cache never answers for the
    policy; the stdlib modules stay cached, as in any process that compiles more than once."""
    path.write_text(text, encoding="utf-8")

    counter = itertools.count()

    def variant(_run: int) -> str:
        return f"{text}// variant {next(counter)}\n"  # unique across stages too

    with deep_recursion():
        parse = _median(lambda run: parse_module(variant(run), str(path)), repeat)
        resolve = _median(lambda run: resolve_file(path, variant(run)), repeat)
        resolved = resolve_file(path, text)
        check = _median(lambda run: lower(resolved), repeat)
        total = _median(lambda run: compile_file(path, variant(run)), repeat)
        plain = Lark(grammar_text(), parser="lalr", lexer="contextual")  # lark building its own tree
        lark_only = _median(lambda run: plain.parse(variant(run)), repeat)
    return {"parse": parse, "resolve": resolve, "check": check, "total": total, "lark": lark_only}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lines", type=int, default=5000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    big = generate(args.lines, args.seed)
    small = generate(args.lines // 10, args.seed)
    comp = compile_file("bench.asp", big)
    if not comp.ok:
        print("the generated policy does not check:", comp.diagnostics[:3], file=sys.stderr)
        return 1
    assert comp.policy is not None
    n_big, n_small = big.count("\n"), small.count("\n")
    with tempfile.TemporaryDirectory() as tmp:
        b = measure(big, Path(tmp) / "big.asp", args.repeat)
        s = measure(small, Path(tmp) / "small.asp", args.repeat)
        fmt = _median(lambda run: format_text(f"{big}// fmt run {run}\n"), args.repeat)
    scale = n_big / n_small
    scaled = (s["total"][0] * scale, s["total"][1] * scale)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"generated policy: {n_big} lines, {len(comp.policy.params)} params, {len(comp.policy.rules)} rules; "
          f"median of {args.repeat} runs; load average {load:.1f} on {os.cpu_count()} CPUs")
    print(f"{'stage':<30}{'wall s':>9}{'CPU s':>9}{'CPU ms/kline':>14}")
    rows = [("parse (text → AST)", b["parse"]), ("parse + resolve (+ stdlib)", b["resolve"]),
            ("check (dims → typed IR)", b["check"]), ("total: compile_file", b["total"]),
            ("baseline: lark parse alone", b["lark"]),
            (f"baseline: {n_small} lines × {scale:.1f}", scaled), ("fmt (parse + print)", fmt)]
    for name, (wall, cpu) in rows:
        print(f"{name:<30}{wall:>9.3f}{cpu:>9.3f}{1000 * cpu / (n_big / 1000):>14.1f}")
    total_wall, total_cpu = b["total"]
    verdict = "met" if total_cpu < TARGET_S else "MISSED"
    print(f"target: parse + resolve + check under {TARGET_S:.0f} s of CPU: {verdict} ({total_cpu:.2f} s CPU, "
          f"{total_wall:.2f} s wall; {total_cpu / b['lark'][1]:.2f}× lark's parse alone, "
          f"{total_cpu / scaled[1]:.2f}× the scaled small run)")
    return 0 if total_cpu < TARGET_S else 1


if __name__ == "__main__":
    sys.exit(main())
