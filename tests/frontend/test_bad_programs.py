"""Issue 20, classes 1-5: bad program text never crashes, hangs or loses data. Each class has the example
the fuzz run found and others of the same kind; each ends in a diagnostic at its place and an exit status
of docs/EXIT_CODES.md, within the 20 s a command may take."""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from click.testing import CliRunner, Result

from idipsc.cli import main
from idipsc.diagnostics import Diagnostic
from idipsc.parse import MAX_DEPTH
from idipsc.pipeline import compile_file
from idipsc.printer import format_text
from idipsc.recursion import deep_recursion

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data"
LIMIT_S = 20.0  # no command may take longer on any input (the contract of issue 20)


def run(*args: str) -> Result:
    start = time.monotonic()
    result = CliRunner().invoke(main, list(args))
    assert time.monotonic() - start < LIMIT_S, args
    assert "Traceback" not in result.output and "internal error" not in result.output, result.output
    assert result.exit_code != 70, result.output
    return result


def write(tmp_path: Path, text: str | bytes, name: str = "bad.asp") -> Path:
    path = tmp_path / name
    path.write_bytes(text.encode("utf-8") if isinstance(text, str) else text)
    return path


def diagnostics(result: Result) -> list[dict[str, object]]:
    """The JSON lines a `check --format json` run wrote on stderr."""
    return [json.loads(line) for line in result.stderr.splitlines() if line.startswith("{")]


def check_json(path: Path) -> tuple[int, list[dict[str, object]]]:
    result = run("check", "--format", "json", str(path))
    return result.exit_code, diagnostics(result)


def rule(pred: str, decls: str = "") -> str:
    return f"use socnav;\n{decls}from GoAlone {{\n    to Halt when {pred};\n}}\n"


def assert_one(path: Path, code: str, line: int, col: int | None = None, status: int = 1) -> dict[str, object]:
    """`check` of `path` exits `status` with a `code` diagnostic at line (and column) of `path`; `fmt` does not
    crash on it either and never changes a file that does not check."""
    before = path.read_bytes()
    status_got, diags = check_json(path)
    assert status_got == status, diags
    hits = [d for d in diags if d["code"] == code]
    assert hits, diags
    d = hits[0]
    assert (d["file"], d["line"]) == (str(path), line), d
    if col is not None:
        assert d["col"] == col, d
    fmt = run("fmt", "--check", str(path))
    assert fmt.exit_code in (0, 1, 3) and path.read_bytes() == before
    return d


# ------------------------------------------------------------------------------------------ 1. numbers


PRED_COL = len("    to Halt when ") + 1  # the column where a rule's predicate starts


@pytest.mark.parametrize(("pred", "code", "at"), [
    ("norm(goal) < 1e99999999 m", "bad-number", "1e"),  # hung: 10^99999999 as an exact rational
    ("norm(goal) < 1e" + "9" * 5000 + " m", "bad-number", "1e"),  # an exponent int() refuses to read
    ("norm(goal) < " + "7" * 5000 + " m", "bad-number", "7"),  # exit 70: int() refuses 4,300 digits
    ("norm(goal) < 0." + "3" * 5000 + " m", "bad-number", "0."),
    ("norm(goal) < 1e306 km", "bad-number", "1e"),
    ("norm(goal) ^ 1e99999999 < 1 m", "bad-exponent", "1e"),
    ("norm(goal) ^ 0.5e-400 < 1 m", "bad-exponent", "0.5"),
    ("norm(goal) ^ (1/0) < 1 m", "bad-exponent", "(1/0)"),
    ("norm(goal) < 1 m^99999999999", "bad-unit", "m^"),
    ("norm(goal) < 1 km^999999", "bad-unit", "km"),  # a scale of 10^2999997
    ("norm(goal) < 1 m^" + "1" * 5000, "bad-unit", "m^"),
    ("((norm(goal) ^ 100000) ^ 100000) ^ 100000 > 1 m", "too-large", "(norm"),  # m^(10^10) inside
    ("sqrt(" * 40 + "norm(goal)" + ")" * 40 + " > 1 m", "too-large", None),  # m^(1/2^40)
])
def test_numbers_are_bounded(tmp_path: Path, pred: str, code: str, at: str | None) -> None:
    assert_one(write(tmp_path, rule(pred)), code, 3, None if at is None else PRED_COL + pred.index(at))


@pytest.mark.parametrize(("decl", "code", "col"), [
    ("input q: num[m^(1/0)];\n", "bad-unit", 14),  # exit 70: Fraction(1, 0)
    ("input q: num[m^" + "9" * 5000 + "];\n", "bad-unit", 14),
    ("input q: num[m^(2/" + "9" * 5000 + ")];\n", "bad-unit", 14),
    ("input q: num[((m^999999)^999999)^999999];\n", "bad-unit", None),
    ("input q[" + "9" * 5000 + "]: num;\n", "bad-index", 9),  # int() of the size
    ("input q[70000]: num;\n", "bad-index", 9),
    ("param p: m = 1e99999999 m;\n", "bad-number", 14),
])
def test_declarations_are_bounded(tmp_path: Path, decl: str, code: str, col: int | None) -> None:
    assert_one(write(tmp_path, rule("door_open", decl)), code, 2, col)


def test_tiny_and_huge_literals_that_are_doubles(tmp_path: Path) -> None:
    """Far below the smallest double is 0 (not a hang); 1e308 and a 1000-digit literal are fine."""
    path = write(tmp_path, rule(f"norm(goal) < 1e-99999999 m || norm(goal) < 1e308 m || norm(goal) < 0.{'1' * 999} m"))
    assert check_json(path) == (0, [])


# ------------------------------------------------------------------------------------------ 2. size and depth

DEEP = 20_000  # far past MAX_DEPTH (the parser stops there), within the 512 KiB of a program file


@pytest.mark.parametrize("pred", [
    "(" * DEEP + "door_open" + ")" * DEEP,
    "!" * DEEP + "door_open",
    "-" * DEEP + "norm(goal) < 1 m",
    " && ".join(["door_open"] * DEEP),
    "norm(goal) < " + " + ".join(["1 m"] * DEEP),
    "abs(" * DEEP + "norm(goal)" + ")" * DEEP + " < 1 m",
])
def test_deep_nesting_is_too_deep_at_its_place(tmp_path: Path, pred: str) -> None:
    d = assert_one(write(tmp_path, rule(pred)), "too-deep", 3)
    assert str(MAX_DEPTH) in str(d["message"])


def test_deep_unit_expressions(tmp_path: Path) -> None:
    assert_one(write(tmp_path, rule("door_open", "input q: num[" + "*".join(["m"] * DEEP) + "];\n")), "too-deep", 2)


def test_just_under_the_limit_every_pass_works(tmp_path: Path) -> None:
    """2,990 levels (near MAX_DEPTH): check, fmt (which compares trees, recursing in C too), dump and emit."""
    n = MAX_DEPTH - 10
    assert sys.getrecursionlimit() <= 5000  # the passes raise it themselves
    for pred in ("norm(goal) < " + " + ".join(["1 m"] * n), "!" * n + "door_open"):
        path = write(tmp_path, rule(pred))
        assert run("check", "--dump-after", "lower", str(path)).exit_code == 0
        assert run("fmt", str(path)).exit_code == 0
        assert run("emit", "-t", "python", str(path)).exit_code == 0


def _cpu(fn: Callable[[], object]) -> float:
    """CPU seconds of the best of three runs (CPU time: other processes on the machine do not count)."""
    best = float("inf")
    for _ in range(3):
        start = time.process_time()
        fn()
        best = min(best, time.process_time() - start)
    return best


def _checks(text: str) -> Callable[[], object]:
    def go() -> object:
        comp = compile_file("linear.asp", text)
        assert comp.ok, comp.diagnostics[:3]
        return comp
    return go


@pytest.mark.parametrize("make", [
    # `+` asked every level whether its operands hold a `??` by walking them: quadratic
    lambda n: rule("norm(goal) < " + " + ".join(["1 m"] * n)),
    lambda n: rule(" && ".join(["norm(goal) < ??"] * n)),  # every `??` scanned the params before it
], ids=["sum", "holes"])
def test_long_programs_check_in_linear_time(make: Callable[[int], str]) -> None:
    """4 times the size takes about 4 times the time (it took 10 to 16 times: quadratic)."""
    small, large = _cpu(_checks(make(500))), _cpu(_checks(make(2000)))
    assert large < 8 * max(small, 0.01), (small, large)


@pytest.mark.parametrize(("decls", "pred", "code"), [
    # each helper calls the one before twice: 2^40 nodes, which hung
    ("fn f0(x: num[m]) -> num[m] = x + 1 m;\n" + "".join(
        f"fn f{i + 1}(x: num[m]) -> num[m] = f{i}(x) + f{i}(x);\n" for i in range(40)),
     "f40(norm(goal)) < 1 m", "too-large"),
    # arguments are shared, not copied: three steps a level, but a tree of 2^40 nodes
    ("fn t(x: num[m]) -> num[m] = x + x;\n", "t(" * 40 + "norm(goal)" + ")" * 40 + " < 1 m", "too-large"),
    # a helper that fails is tried again at each of its 2^40 calls unless the work is bounded
    ("fn f0(x: num[m]) -> num[m] = x + 1 s;\n" + "".join(
        f"fn f{i + 1}(x: num[m]) -> num[m] = f{i}(x + 0 m) + f{i}(x + 0 m);\n" for i in range(40)),
     "f40(norm(goal)) < 1 m", "too-large"),
    # bodies of 2,000 levels each, one inside the other: deeper than any pass may recurse
    ("fn h1(x: num[m]) -> num[m] = " + "(1 m + " * 1000 + "x" + ")" * 1000 + ";\n"
     "fn h2(x: num[m]) -> num[m] = " + "(1 m + " * 1000 + "h1(x)" + ")" * 1000 + ";\n",
     "h2(norm(goal)) < 1 m", "too-deep"),
])
def test_inlining_is_bounded(tmp_path: Path, decls: str, pred: str, code: str) -> None:
    """Past a bound: the diagnostic at the outermost call (a rule's, or a helper's own, checked once),
    naming the helpers it went through."""
    path = write(tmp_path, rule(pred, decls))
    status, diags = check_json(path)
    assert status == 1
    hits = [d for d in diags if d["code"] == code]
    assert hits and all(d["file"] == str(path) and int(str(d["line"])) >= 2 for d in hits), diags
    assert all(str(n).startswith("through ") for d in hits for n in d["notes"][:1]), hits  # type: ignore[index]


def test_inlining_many_small_calls_is_fine(tmp_path: Path) -> None:
    """The bounds leave room: 2,000 nested calls of a small helper, 300 rules calling helpers."""
    decls = "fn inc(x: num[m]) -> num[m] = x + 1 m;\nfn near(p: vec[m]) -> bool = norm(p) < 2 m;\n"
    path = write(tmp_path, rule("inc(" * 2000 + "norm(goal)" + ")" * 2000 + " > 1 m" +
                                ";\n    to Pass when near(human_pos[0])" * 300, decls))
    assert check_json(path) == (0, [])


def test_fmt_compares_deep_trees(tmp_path: Path) -> None:
    """fmt parses its output back and compares the trees, which recursed past the limit (exit 70)."""
    n = MAX_DEPTH - 10
    text = rule("(" * n + "door_open" + ")" * n)
    assert format_text(text) == text
    path = write(tmp_path, text.replace("    to", "  to"))
    assert run("fmt", str(path)).exit_code == 0
    assert path.read_text() == text


# ------------------------------------------------------------------------------------------ 3. line endings

PROGRAMS = {
    "ok": "// a policy\nuse socnav;   // the hallway\n/* thresholds\n   below */\nparam near: m = 2 m;\n\n"
          "from GoAlone {\n    to Halt when norm(goal) < near; // close\n    // own line\n"
          "    to Pass when door_open;\n}\n",
    "errors": "use socnav;\n// a comment\n/* a block\n   comment */ param near: m = 2 m;\nfrom GoAlone {\n"
              "    to Halt when norm(goal) < near + 1 s;   // E\n    to Pass when frob(goal);\n}\n"
              "param bad: m = 1 s;\n",
    "missing semicolon": "use socnav;\n// c\nparam a: m = 1 m   // no ;\nparam b: m = 2 m;\n",
    "unknown token": "use socnav;\n\n/* x\n*/ param a: m = 1 m;\nparam b: m = 2 @;\n",
    "use": "use socnav;\n\n// next\nuse \"nowhere.asp\";\n",
    "end of file": "use socnav;\nfrom GoAlone {\n    to Halt when\n",
}


def _variants(text: str) -> dict[str, bytes]:
    lines = text.split("\n")
    mixed = "".join(line + ("\n", "\r\n", "\r")[i % 3] for i, line in enumerate(lines[:-1])) + lines[-1]
    return {"lf": text.encode(), "crlf": text.replace("\n", "\r\n").encode(),
            "cr": text.replace("\n", "\r").encode(), "mixed": mixed.encode()}


@pytest.mark.parametrize("name", sorted(PROGRAMS))
def test_line_endings_mean_the_same_everywhere(tmp_path: Path, name: str) -> None:
    """`\\n`, `\\r\\n` and `\\r`: the same diagnostics at the same lines and columns, the same text from fmt and
    from --dump-after parse. A CR-only file was one long comment line to check and several lines to fmt."""
    seen: dict[str, tuple[object, ...]] = {}
    for variant, data in _variants(PROGRAMS[name]).items():
        (tmp_path / variant).mkdir()
        path = write(tmp_path / variant, data, "p.asp")
        result = run("check", "--format", "json", str(path))
        diags = sorted((d["code"], d["line"], d["col"], d["end_line"], d["end_col"]) for d in diagnostics(result))
        text = run("check", str(path))
        carets = [line for line in text.stderr.splitlines() if line.startswith("   ") and "|" in line]
        dump = run("check", "--dump-after", "parse", str(path)).stdout.splitlines()[:-1]
        formatted = run("fmt", str(path)).exit_code == 0  # a file that does not parse stays as it was
        seen[variant] = (result.exit_code, diags, carets, dump, path.read_bytes() if formatted else None)
    assert seen["lf"] == seen["crlf"] == seen["cr"] == seen["mixed"], seen


def test_cr_only_file_is_not_one_comment(tmp_path: Path) -> None:
    path = write(tmp_path, b"use socnav;\r// a comment\rfrom GoAlone { to Halt when door_open; }\r")
    comp = compile_file(path)
    assert comp.ok and comp.policy is not None and len(comp.policy.rules) == 1
    assert run("fmt", str(path)).exit_code == 0
    assert path.read_bytes() == b"use socnav;\n// a comment\nfrom GoAlone {\n    to Halt when door_open;\n}\n"


def test_line_breaks_python_knows_but_the_lexer_does_not(tmp_path: Path) -> None:
    """A form feed or U+2028 in a comment is no line break: carets stay on the line the number names."""
    path = write(tmp_path, "use socnav;\n// a\x0cb\u2028c\x85d\nparam p: m = 1 s;\n")
    result = run("check", str(path))
    assert f"{path}:3:14: error[param-dim]" in result.stderr
    assert "   3 | param p: m = 1 s;" in result.stderr


# ------------------------------------------------------------------------------------------ 4. text

# The second line of a file: its bytes, what the message says, the column (in characters) and the offset
# in the line of the first bad byte.
BAD_BYTES = {
    "latin-1": (b"param caf\xe9: m = 1 m;\n", "0xe9", 10, 9),
    "lone surrogate": (b"param a: m = 1 m; // \xed\xa0\x80\n", "surrogate", 22, 21),
    "stray continuation": (b"param a: m = 1 m; /* \x80 */\n", "0x80", 22, 21),
    "overlong": (b"// \xc0\xaf\n", "0xc0", 4, 3),
    "truncated at the end": (b"// \xe2\x82", "0xe2", 4, 3),
    "after other UTF-8": ("// éé ".encode() + b"\xff\n", "0xff", 7, 8),  # é is 2 bytes, 1 column
}


@pytest.mark.parametrize("name", sorted(BAD_BYTES))
def test_invalid_utf8_is_exit_3_at_its_byte(tmp_path: Path, name: str) -> None:
    second, what, col, at = BAD_BYTES[name]
    data = b"use socnav;\r\n" + second
    path = write(tmp_path, data)
    offset = len(data) - len(second) + at
    d = assert_one(path, "bad-encoding", 2, col, status=3)
    assert what in str(d["message"]) and f"offset {offset}" in str(d["message"])
    for args in (["fmt", str(path)], ["fmt", "--check", str(path)], ["emit", "-t", "python", str(path)]):
        assert run(*args).exit_code == 3
    assert path.read_bytes() == data  # fmt left it as it was


def test_a_used_file_that_is_not_utf8(tmp_path: Path) -> None:
    write(tmp_path, b"action A, B;\n// caf\xe9\n", "lib.asp")
    main_file = write(tmp_path, 'use "lib.asp";\nfrom A { to B when true; }\n', "main.asp")
    status, diags = check_json(main_file)
    assert status == 3
    (d,) = [d for d in diags if d["code"] == "bad-encoding"]
    assert (d["file"], d["line"], d["col"]) == (str(tmp_path / "lib.asp"), 2, 7)
    assert d["related"] == [{"note": "used here", "file": str(main_file), "line": 1, "col": 1}]


def test_check_goes_on_past_an_unreadable_file(tmp_path: Path) -> None:
    """Every file is reported; the status is that of the unreadable one (3 over 1)."""
    latin = write(tmp_path, b"// \xe9\n", "latin.asp")
    dims = write(tmp_path, rule("norm(goal) < 1 s"), "dims.asp")
    result = run("check", str(latin), str(dims))
    assert result.exit_code == 3
    assert "error[bad-encoding]" in result.stderr and "error[dim-mismatch]" in result.stderr


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_a_fifo_is_not_read(tmp_path: Path) -> None:
    """A FIFO named like a program would block the read forever: refused at once (exit 3)."""
    fifo = tmp_path / "pipe.asp"
    os.mkfifo(fifo)
    result = run("check", str(fifo))
    assert result.exit_code == 3 and "not a regular file" in result.stderr
    write(tmp_path, 'use "pipe.asp";\n', "uses.asp")
    assert check_json(tmp_path / "uses.asp")[0] == 1  # a `use` of it names no program: use-not-found


# ------------------------------------------------------------------------------------------ 5. use


def _use_error(path: Path, code: str) -> dict[str, object]:
    status, diags = check_json(path)
    assert status == 1, diags
    hits = [d for d in diags if d["code"] == code]
    assert hits, diags
    return hits[0]


def test_a_file_that_uses_itself(tmp_path: Path) -> None:
    path = write(tmp_path, "use socnav;\n\nuse \"bad.asp\";\n")
    d = _use_error(path, "use-cycle")
    assert (d["file"], d["line"], d["col"]) == (str(path), 3, 1)
    assert "bad.asp -> bad.asp" in str(d["message"])


def test_a_cycle_of_files() -> None:
    d = _use_error(DATA / "cycle" / "a.asp", "use-cycle")
    assert d["line"] == 2 and str(d["file"]).endswith("_b.asp")  # at the `use` that closes it


@pytest.mark.skipif(sys.platform == "win32", reason="symbolic links")
def test_a_file_that_uses_itself_through_a_symlink(tmp_path: Path) -> None:
    path = write(tmp_path, "use socnav;\nuse \"link.asp\";\n", "self.asp")
    (tmp_path / "link.asp").symlink_to("self.asp")
    d = _use_error(path, "use-cycle")
    assert (d["file"], d["line"]) == (str(path), 2)
    assert any("link.asp" in str(n) for n in d["notes"])  # type: ignore[attr-defined]
    # and through a directory link that points back up: d/up/d/up/… is the same file again
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "up").symlink_to("..")
    loop = write(tmp_path, "use socnav;\nuse \"d/up/d/up/d/up/dirloop.asp\";\n", "dirloop.asp")
    assert _use_error(loop, "use-cycle")["line"] == 2


@pytest.mark.skipif(sys.platform == "win32", reason="symbolic links")
def test_a_symlink_loop(tmp_path: Path) -> None:
    """a.asp -> b.asp -> a.asp: resolving it raised RuntimeError (exit 70)."""
    (tmp_path / "a.asp").symlink_to("b.asp")
    (tmp_path / "b.asp").symlink_to("a.asp")
    path = write(tmp_path, "use socnav;\nuse \"a.asp\";\n", "main.asp")
    d = _use_error(path, "use-not-found")
    assert (d["line"], d["col"]) == (2, 1) and "loop" in str(d["message"])
    assert run("check", str(tmp_path / "a.asp")).exit_code == 2  # on the command line: no such file


@pytest.mark.parametrize(("target", "why"), [
    ("sub", "directory"),
    ("/dev/zero", "regular"),  # was read forever
    ("a\x00b", "null"),  # exit 70: ValueError from the path
    ("x" * 5000 + ".asp", ""),  # a name too long for the file system
])
def test_a_use_of_something_that_is_no_program(tmp_path: Path, target: str, why: str) -> None:
    if target.startswith("/dev") and not Path(target).exists():
        pytest.skip("no /dev/zero")
    (tmp_path / "sub").mkdir()
    path = write(tmp_path, f"use socnav;\nuse \"{target}\";\n")
    d = _use_error(path, "use-not-found")
    assert (d["line"], d["col"]) == (2, 1) and why.lower() in str(d["message"]).lower()


def test_compile_file_never_raises_on_these(tmp_path: Path) -> None:
    """The library entry point (what repair, synth and teach call) keeps the contract too."""
    texts = [rule("(" * DEEP + "door_open" + ")" * DEEP), rule("norm(goal) < 1e99999999 m"),
             "use socnav;\rfrom GoAlone { to Halt when door_open; }\r", "use \"nowhere\x00\";"]
    for text in texts:
        with deep_recursion():
            comp = compile_file(tmp_path / "lib.asp", text)
        errors: list[Diagnostic] = [d for d in comp.diagnostics if d.is_error]
        assert all(d.span is not None and d.span.line >= 1 for d in errors), errors
