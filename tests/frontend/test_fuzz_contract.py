"""Fuzzing `idipsc check` and `idipsc fmt` against the contract of docs/EXIT_CODES.md: programs generated from
the grammar and the example files, mutated byte by byte (inserted, deleted and flipped bytes, CR/LF
variants, invalid UTF-8, the inputs of issue 20), never exit 70, never print a traceback, never take 20 s,
exit 0, 1 or 3, and put every diagnostic at `file:line:col`. fmt never changes what a program means."""

from __future__ import annotations

import json
import re
import tempfile
import time
from pathlib import Path

from backend.program_strategies import programs as backend_programs
from click.testing import CliRunner, Result
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from idipsc.cli import main
from idipsc.printer import print_module

from .ast_strategies import programs as ast_programs

ROOT = Path(__file__).resolve().parents[2]
SEEDS = sorted({p.read_bytes() for folder in ("examples", "stdlib", "tests/data", "tests/golden")
                for p in (ROOT / folder).rglob("*.asp")})
LIMIT_S = 20.0
PROGRAM_STATUSES = (0, 1, 3)  # ok, program errors, a file not readable as text; never 2 (usage) nor 70 (a bug)
HEAD = re.compile(r"^(?P<file>.+?):(?P<line>\d+):(?P<col>\d+): (?:error|warning)\[[a-z-]+\]: ")
FUZZ = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                       HealthCheck.data_too_large])

# Pieces that broke the front end once (issue 20), spliced in anywhere.
CHUNKS = [
    b"1e99999999", b"1e-99999999", b"9" * 5000, b"0." + b"3" * 5000, b" ^ 1e400", b" ^ (1/0)", b"m^(1/0)",
    b"num[m^(1/0)]", b"km^999999", b"[" + b"9" * 5000 + b"]", b"(" * 3500, b")" * 3500, b"!" * 3500,
    b"-" * 3500, b" && door_open" * 3500, b" + 1 m" * 3500, b"\xff", b"\xed\xa0\x80", b"\xc3", b"\xe2\x82",
    b"\xef\xbb\xbf", "\u2028".encode(), b"\x85", b"\x0c", b"\x00", b"\r", b"\r\n", b"\n\r", b"/*", b"*/", b"//",
    b"??", b'"', b"'D", b'use "fuzz.asp";\n', b'use "nowhere.asp";\n', b'use "/dev/zero";\n', b"use socnav;\n",
    b"fn f(x: num[m]) -> num[m] = f(x);\n", b"fn t(x: num[m]) -> num[m] = x + x;\n", b"t(t(t(t(t(t(t(t(x))))))))",
]


def _line_ends(data: bytes, end: bytes) -> bytes:
    lines = data.replace(b"\r\n", b"\n").replace(b"\r", b"\n").split(b"\n")
    if end != b"mixed":
        return end.join(lines)
    ends = (b"\n", b"\r\n", b"\r")
    return b"".join(line + ends[i % 3] for i, line in enumerate(lines[:-1])) + lines[-1]


@st.composite
def mutated(draw: st.DrawFn, data: bytes) -> bytes:
    """`data` with a few bytes inserted, deleted, flipped or duplicated, a chunk spliced in, or its line
    ends changed."""
    out = bytearray(data)
    for _ in range(draw(st.integers(0, 4))):
        op = draw(st.sampled_from(["insert", "delete", "flip", "duplicate", "chunk", "chunk", "line-ends"]))
        i = draw(st.integers(0, len(out)))
        if op == "insert":
            out[i:i] = draw(st.binary(min_size=1, max_size=4))
        elif op == "delete":
            del out[i:i + draw(st.integers(1, 16))]
        elif op == "flip" and i < len(out):
            out[i] ^= 1 << draw(st.integers(0, 7))
        elif op == "duplicate":
            out[i:i] = out[i:i + draw(st.integers(1, 64))]
        elif op == "chunk":
            out[i:i] = draw(st.sampled_from(CHUNKS))
        elif op == "line-ends":
            out = bytearray(_line_ends(bytes(out), draw(st.sampled_from([b"\n", b"\r\n", b"\r", b"mixed"]))))
    return bytes(out)


def _generated() -> st.SearchStrategy[bytes]:
    """Well-formed programs from both grammar-driven generators, as file bytes."""
    return st.one_of(ast_programs(max_depth=2).map(lambda m: print_module(m).encode()),
                     backend_programs().map(lambda text: text.encode()))


def _invoke(*args: str) -> Result:
    start = time.monotonic()
    result = CliRunner().invoke(main, list(args))
    elapsed = time.monotonic() - start
    assert elapsed < LIMIT_S, (args, elapsed)
    assert result.exit_code in PROGRAM_STATUSES, (args, result.exit_code, result.output[-2000:])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    assert "Traceback" not in result.output and "internal error" not in result.output, result.output[-2000:]
    return result


def _placed_text(result: Result) -> None:
    """Every diagnostic of the text output starts `file:line:col: error[CODE]: ` (not note lines, source
    lines under a gutter, or summaries)."""
    for line in result.stderr.splitlines():
        if not line.startswith(" ") and re.search(r"^\S.*?(?:error|warning)\[[a-z-]+\]: ", line):
            assert HEAD.match(line), line


def _placed_json(result: Result, path: Path) -> None:
    doc = json.loads(result.stdout)
    assert doc["exit_code"] == result.exit_code
    lines = [json.loads(line) for line in result.stderr.splitlines()]
    assert lines == doc["diagnostics"]
    for d in lines:
        assert d["file"] is not None and d["line"] >= 1 and d["col"] >= 1, d
        assert d["file"] == str(path) or d["file"].startswith("<stdlib>/") or d["file"].endswith(".asp"), d


def holds_contract(data: bytes) -> None:
    """check (text and JSON) and fmt (--check, then in place) on `data` as a file keep the contract; when
    fmt rewrites the file, the program checks as it did and fmt has nothing left to do."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzz.asp"
        path.write_bytes(data)
        as_json = _invoke("check", "--format", "json", str(path))
        _placed_json(as_json, path)
        text = _invoke("check", str(path))
        _placed_text(text)
        assert text.exit_code == as_json.exit_code
        would = _invoke("fmt", "--check", str(path))
        assert path.read_bytes() == data  # --check changes nothing
        assert (would.exit_code == 3) == (text.exit_code == 3)  # both read the file the same way
        formatted = _invoke("fmt", str(path))
        _placed_text(formatted)
        if formatted.exit_code != 0:
            assert path.read_bytes() == data  # a file fmt refuses is left as it was
            return
        assert _invoke("fmt", "--check", str(path)).exit_code == 0
        assert _invoke("check", str(path)).exit_code == text.exit_code  # the same program


@FUZZ
@given(st.sampled_from(SEEDS).flatmap(mutated))
def test_mutated_files_keep_the_contract(data: bytes) -> None:
    holds_contract(data)


@settings(FUZZ, max_examples=20)
@given(_generated().flatmap(mutated))
def test_generated_programs_keep_the_contract(data: bytes) -> None:
    holds_contract(data)


@settings(FUZZ, max_examples=15)
@given(st.binary(max_size=400))
def test_random_bytes_keep_the_contract(data: bytes) -> None:
    holds_contract(data)


# The inputs of issue 20 and their kin: each once through every command that reads programs.
CORPUS = {
    "huge exponent": b"use socnav;\nfrom GoAlone { to Halt when norm(goal) < 1e99999999 m; }\n",
    "5000 digits": b"use socnav;\nfrom GoAlone { to Halt when norm(goal) < " + b"9" * 5000 + b" m; }\n",
    "unit divides by zero": b"use socnav;\ninput q: num[m^(1/0)];\n",
    "long chain": b"use socnav;\nfrom GoAlone { to Halt when " + b" && ".join([b"door_open"] * 5000) + b"; }\n",
    "deep parentheses": b"use socnav;\nfrom GoAlone { to Halt when " + b"(" * 5000 + b"door_open" +
                        b")" * 5000 + b"; }\n",
    "exponential fn": b"use socnav;\nfn t(x: num[m]) -> num[m] = x + x;\nfrom GoAlone { to Halt when " +
                      b"t(" * 40 + b"norm(goal)" + b")" * 40 + b" < 1 m; }\n",  # 2^40 nodes: too-large
    "CR only": b"use socnav;\r// a comment\rfrom GoAlone { to Halt when door_open; }\r",
    "lone surrogate": b"use socnav;\n// \xed\xa0\x80\n",
    "uses itself": b'use socnav;\nuse "fuzz.asp";\n',
    "huge C array": b"use socnav;\ninput big[60000]: vec[m];\nfrom GoAlone { to Halt when norm(big[0]) < 1 m; }\n",
}


def test_the_corpus_never_exits_70(tmp_path: Path) -> None:
    for name, data in CORPUS.items():
        holds_contract(data)
        path = tmp_path / "fuzz.asp"
        path.write_bytes(data)
        for target, out in (("python", "out.py"), ("c", "out")):
            result = CliRunner().invoke(main, ["emit", "-t", target, "-o", str(tmp_path / out), str(path)])
            assert result.exit_code in PROGRAM_STATUSES, (name, target, result.output[-2000:])
            assert "internal error" not in result.output, (name, result.output[-2000:])
