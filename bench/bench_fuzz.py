"""Benchmark of issue 20's contract: bad input never crashes, hangs or loses data.

Runs, in-process through the real CLI (click's runner, as `idipsc` would):
- generated programs (tests/backend/program_strategies.py, driven by a seeded random; half of them then
  damaged byte by byte) through `idipsc check PROGRAM`;
- damaged demonstration files of every format (byte damage, truncation, values of the wrong type, files
  joined together; written by the real `mcap` library) through `idipsc check POLICY FILE`;
and prints, per set, the count of each exit status, the contract violations (exit 70, a traceback, a status
outside the contract, over 20 s), the slowest input (saved for a rerun) and the process's peak memory. Last,
it writes 1,000,000 socnav examples as JSON lines and measures `idipsc check` on them in a subprocess: time
and peak memory, of the whole check and of reading alone.

    python bench/bench_fuzz.py [--programs 2000] [--files 500] [--big 1000000] [--out DIR]

Program crashes are another engineer's: this benchmark only reports them.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import random
import resource
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "tests"), str(ROOT / "bench")]

from backend.program_strategies import NAME_POOL, RandomChooser, program_text  # noqa: E402
from bench_demos import socnav_demos  # noqa: E402
from click.testing import CliRunner  # noqa: E402
from mcap.writer import Writer  # noqa: E402

from idipsc.cli import main as idipsc  # noqa: E402
from idipsc.cli.import_pips import DEFAULT_OBSTACLES  # noqa: E402
from idipsc.demos.jsonl import jsonl_text, write_jsonl  # noqa: E402
from idipsc.demos.mcap_format import mcap_bytes  # noqa: E402
from idipsc.demos.schema import FORMAT, SCHEMA_NAME, TOPIC, schema_bytes  # noqa: E402
from idipsc.domain import SOCNAV  # noqa: E402
from idipsc.pips_import import import_pips  # noqa: E402

LIMIT_S = 20.0
NICE = ROOT / "examples" / "nice.asp"
PIPS = ROOT / "tests" / "data" / "pips"
ROS2 = ROOT / "tests" / "data" / "ros2"


@dataclass
class Tally:
    """Exit statuses of one set of inputs, its violations of the contract and its slowest input."""

    name: str
    allowed: tuple[int, ...]
    codes: Counter[int] = field(default_factory=Counter)
    violations: list[tuple[str, str]] = field(default_factory=list)
    slowest: tuple[float, str] = (0.0, "")
    count: int = 0

    def run(self, args: list[str], label: str, keep: Callable[[str], None]) -> None:
        began = time.perf_counter()
        result = CliRunner().invoke(idipsc, args)
        took = time.perf_counter() - began
        self.count += 1
        self.codes[result.exit_code] += 1
        problem = None
        if result.exit_code not in self.allowed:
            problem = f"exit {result.exit_code}"
        elif result.exception is not None and not isinstance(result.exception, SystemExit):
            problem = f"exception {result.exception!r}"
        elif "Traceback" in result.stderr:
            problem = "a traceback"
        elif took > LIMIT_S:
            problem = f"{took:.1f} s"
        if problem is not None:
            self.violations.append((label, problem))
            keep(f"violation-{len(self.violations)}")
        if took > self.slowest[0]:
            self.slowest = (took, label)
            keep("slowest")

    def report(self) -> str:
        codes = ", ".join(f"{code}: {n}" for code, n in sorted(self.codes.items()))
        lines = [f"{self.name}: {self.count} inputs; exit {codes}",
                 f"  contract violations: {len(self.violations)}"
                 + "".join(f"\n    {label}: {why}" for label, why in self.violations[:10]),
                 f"  slowest: {self.slowest[0]:.3f} s ({self.slowest[1]})",
                 f"  process peak memory so far: {peak_mb():.0f} MB"]
        return "\n".join(lines)


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KB on Linux


# ---- damage ---------------------------------------------------------------------------------------

def mutate(rng: random.Random, data: bytes) -> bytes:
    """A few bytes overwritten, inserted or deleted."""
    out = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        if not out:
            break
        i = rng.randrange(len(out))
        op = rng.randrange(3)
        if op == 0:
            out[i] = rng.randrange(256)
        elif op == 1:
            out.insert(i, rng.randrange(256))
        else:
            del out[i]
    return bytes(out)


def json_value(rng: random.Random, depth: int = 0) -> object:
    """A JSON value of any type, the awkward ones often."""
    pick = rng.randrange(9 if depth < 2 else 7)
    if pick == 7:
        return [json_value(rng, depth + 1) for _ in range(rng.randint(0, 3))]
    if pick == 8:
        return {rng.choice(["state", "prev", "value", "x"]): json_value(rng, depth + 1)}
    return [None, True, rng.choice([math.nan, math.inf, -math.inf, 1e308, -0.0, 5e-324]),
            rng.choice([0, -1, 2**63, 10**400]), rng.choice(["", "abc", "GoAlone", "\u2028"]),
            rng.uniform(-1e3, 1e3), rng.choice([[], {}])][pick]


def saver(where: Path, data: bytes) -> Callable[[str], None]:
    """Keeps `data` as `where` with a tag before its extension (the slowest input, a violation)."""
    def keep(tag: str) -> None:
        (where.parent / f"{where.stem}-{tag}{where.suffix}").write_bytes(data)
    return keep


def _leaf_paths(value: object, at: tuple[object, ...] = ()) -> Iterator[tuple[object, ...]]:
    if at:
        yield at
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _leaf_paths(v, (*at, k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _leaf_paths(v, (*at, i))


def retype(rng: random.Random, value: object) -> object:
    """`value` with one to three parts replaced by JSON values of another type, or deleted."""
    out = copy.deepcopy(value)
    for _ in range(rng.randint(1, 3)):
        paths = list(_leaf_paths(out))
        if not paths:
            break
        path = rng.choice(paths)
        parent: Any = out
        for step in path[:-1]:
            parent = parent[step]
        if isinstance(parent, dict) and rng.random() < 0.3:
            del parent[path[-1]]
        else:
            parent[path[-1]] = json_value(rng)
    return out


def damaged_text(rng: random.Random, text: str, records: Callable[[], object],
                 render: Callable[[object], str]) -> tuple[str, bytes]:
    """One way of damaging a JSON-based file: bytes, a truncation, or values of the wrong type."""
    kind = rng.choice(["bytes", "truncated", "retyped", "retyped"])
    if kind == "bytes":
        return kind, mutate(rng, text.encode())
    if kind == "truncated":
        return kind, text.encode()[: rng.randrange(len(text))]
    return kind, render(retype(rng, records())).encode()


# ---- the sets -------------------------------------------------------------------------------------

def programs(n: int, seed: int, out: Path) -> Tally:
    tally = Tally(f"programs through `idipsc check PROGRAM` ({n}, half damaged)", (0, 1, 3))
    path = out / "program.asp"
    for i in range(n):
        rng = random.Random(seed + i)
        text = program_text(RandomChooser(rng), rng.sample(NAME_POOL, len(NAME_POOL))).encode()
        if i % 2:
            text = mutate(rng, text)
        path.write_bytes(text)
        tally.run(["check", str(path)], f"program seed {seed + i}{' damaged' if i % 2 else ''}",
                  saver(out / "program.asp", text))
    return tally


def _lines_text(value: object) -> str:
    return "\n".join(json.dumps(r) for r in value) + "\n" if isinstance(value, list) else json.dumps(value)


# A label on the service events of rosbag2's own test bag (tests/data/ros2/only_services.mcap).
SERVICE_MAP = """domain = "socnav"
[label]
topic = "/add_two_ints/_service_event"
field = "request[0].a"
[label.actions]
1 = "GoAlone"
2 = "GoAlone"
3 = "Halt"
4 = "Halt"
5 = "GoAlone"
6 = "GoAlone"
[inputs]
robot_vel = { topic = "/add_two_ints/_service_event", fields = ["request[0].a", "request[0].b"] }
door_open = { value = true }
goal = { value = [8.0, 0.0] }
target = { value = [1.0, 0.0] }
human_pos = { value = [[100.0, 0.0], [100.0, 0.0], [100.0, 0.0]] }
human_vel = { value = [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]] }
human_present = { value = [false, false, false] }
door_pos = { value = [100.0, 0.0] }
"""


def _mcap_with(bodies: list[object]) -> bytes:
    """A file of the real writer whose demonstration messages are these JSON values."""
    path = Path(tempfile.mkstemp(suffix=".mcap")[1])
    with path.open("wb") as f:
        w = Writer(f)
        w.start()
        w.add_metadata("idips", {"format": FORMAT, "domain": "socnav"})
        cid = w.register_channel(TOPIC, "json", w.register_schema(SCHEMA_NAME, "jsonschema", schema_bytes(SOCNAV)))
        for i, body in enumerate(bodies):
            w.add_message(cid, log_time=i * 10**8, data=json.dumps(body).encode(), publish_time=i * 10**8,
                          sequence=i)
        w.finish()  # type: ignore[no-untyped-call]
    data = path.read_bytes()
    path.unlink()
    return data


def demo_files(fmt: str, n: int, seed: int, out: Path, pips_policy: Path) -> Tally:
    """`n` damaged files of one format through `idipsc check POLICY FILE`."""
    tally = Tally(f"{fmt}: damaged files through `idipsc check POLICY FILE` ({n})", (0, 3))
    ext = {"mcap": ".mcap", "jsonl": ".jsonl", "pips": ".json", "ros2": ".mcap"}[fmt]
    path = out / f"damaged{ext}"
    examples = socnav_demos(40, seed=seed)
    bases = {c: mcap_bytes(examples, compression=c) for c in ("zstd", "lz4", "none")}
    jsonl = jsonl_text(examples)
    lines = [json.loads(line) for line in jsonl.splitlines()]
    steps = json.loads((PIPS / "experiments" / "nice_dipr" / "merged.json").read_text())[:12]
    (out / "services.toml").write_text(SERVICE_MAP)
    bags = [(ROS2 / "test_bag_for_seek_0.mcap", ROS2 / "seek.toml"), (ROS2 / "only_services.mcap",
                                                                     out / "services.toml")]
    for i in range(n):
        rng = random.Random(seed * 7919 + i)
        args_extra: list[str] = []
        policy = NICE
        if fmt == "mcap":
            kind = rng.choice(["bytes", "bytes", "truncated", "retyped"])
            base = bases[rng.choice(sorted(bases))]
            if kind == "retyped":
                bodies = retype(rng, lines[1:6])
                assert isinstance(bodies, list)  # only parts below the top are replaced
                data = _mcap_with(bodies)
            else:
                data = mutate(rng, base) if kind == "bytes" else base[: rng.randrange(len(base))]
        elif fmt == "jsonl":
            kind, data = damaged_text(rng, jsonl, lambda: lines, _lines_text)
            if rng.random() < 0.1:
                kind, data = "joined", data + jsonl.encode()  # `cat a.jsonl b.jsonl`
        elif fmt == "pips":
            kind, data = damaged_text(rng, json.dumps(steps), lambda: steps, json.dumps)
            policy = pips_policy if i % 2 else NICE  # its own domain, and mapped onto socnav
        else:
            bag, mapping = bags[i % len(bags)]
            if i % 3 == 2:  # the mapping damaged, the bag whole
                kind, data = "mapping", bag.read_bytes()
                (out / "damaged.toml").write_bytes(mutate(rng, mapping.read_bytes()))
                mapping = out / "damaged.toml"
            else:
                kind, data = "bytes", mutate(rng, bag.read_bytes())
            args_extra = ["--mapping", str(mapping)]
        path.write_bytes(data)
        tally.run(["check", str(policy), str(path), *args_extra], f"{fmt} #{i} ({kind})",
                  saver(out / f"{fmt}{ext}", data))
    return tally


# ---- a million examples ---------------------------------------------------------------------------

def _child_peak(args: list[str]) -> tuple[int, float, float]:
    """Exit status, seconds and peak memory (MB) of a subprocess."""
    began = time.perf_counter()
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)  # its own resource usage, peak memory included
    proc.returncode = os.waitstatus_to_exitcode(status)
    return proc.returncode, time.perf_counter() - began, usage.ru_maxrss / 1024


def million(n: int, out: Path) -> str:
    path = out / "big.jsonl"
    began = time.perf_counter()
    write_jsonl(path, socnav_demos(n))
    wrote = time.perf_counter() - began
    code, took, peak = _child_peak([sys.executable, "-c", "from idipsc.cli import main; main()", "check",
                                    str(NICE), str(path)])
    read = ("from idipsc.demos.load import load_demos; from idipsc.domain import SOCNAV; "
            f"load_demos({str(path)!r}, SOCNAV)")
    rcode, rtook, rpeak = _child_peak([sys.executable, "-c", read])
    size = path.stat().st_size
    path.unlink()
    return (f"{n:,}-example JSON lines ({size / 1e6:.0f} MB, written in {wrote:.0f} s):\n"
            f"  `idipsc check examples/nice.asp big.jsonl`: exit {code}, {took:.0f} s, peak memory {peak:.0f} MB\n"
            f"  reading it alone (load_demos): exit {rcode}, {rtook:.0f} s, peak memory {rpeak:.0f} MB")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--programs", type=int, default=2000, help="generated programs (default 2000)")
    ap.add_argument("--files", type=int, default=500, help="damaged files per format (default 500)")
    ap.add_argument("--big", type=int, default=1_000_000, help="examples of the big JSON-lines file (0: skip)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None, help="where the slowest inputs and violations are kept")
    args = ap.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="idipsc-fuzz-"))
    out.mkdir(parents=True, exist_ok=True)
    print(f"inputs kept in {out}")
    began = time.perf_counter()
    print(programs(args.programs, args.seed, out).report(), flush=True)
    pips_policy = out / "pips-srtr.asp"
    pips_policy.write_text(import_pips(PIPS / "experiments" / "nice_srtr" / "srtr", obstacles=DEFAULT_OBSTACLES))
    for fmt in ("mcap", "jsonl", "pips", "ros2"):
        print(demo_files(fmt, args.files, args.seed, out, pips_policy).report(), flush=True)
    print(f"fuzzing took {time.perf_counter() - began:.0f} s")
    if args.big:
        print(million(args.big, out))


if __name__ == "__main__":
    main()
