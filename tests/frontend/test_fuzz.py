"""Fuzzing: random bytes and random mutations of the examples give diagnostics, never an exception, and
the CLI never prints a traceback; whatever still parses formats to the same program."""

from __future__ import annotations

import re
import tempfile
from pathlib import Path

from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from idipsc.cli import main
from idipsc.diagnostics import ProgramError
from idipsc.parse import parse_module
from idipsc.pipeline import compile_file
from idipsc.printer import format_text
from idipsc.recursion import deep_recursion

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = {p.name: p.read_text(encoding="utf-8") for p in sorted((ROOT / "examples").glob("*.asp"))}
TOKEN = re.compile(r"\s+|//[^\n]*|/\*.*?\*/|[A-Za-z_][A-Za-z0-9_]*|\d+(?:\.\d*)?(?:[eE][+-]?\d+)?|\S", re.S)
FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def mutants(draw: st.DrawFn) -> str:
    """An example with a few characters or tokens deleted, duplicated or swapped."""
    text = draw(st.sampled_from(sorted(EXAMPLES.values())))
    for _ in range(draw(st.integers(1, 4))):
        by_token = draw(st.booleans())
        units = TOKEN.findall(text) if by_token else list(text)
        if len(units) < 2:
            break
        i = draw(st.integers(0, len(units) - 1))
        j = draw(st.integers(0, len(units) - 1))
        op = draw(st.sampled_from(["delete", "duplicate", "swap", "insert"]))
        if op == "delete":
            del units[i]
        elif op == "duplicate":
            units.insert(i, units[i])
        elif op == "swap":
            units[i], units[j] = units[j], units[i]
        else:
            units.insert(i, draw(st.sampled_from([*"(){};,.:=<>!&|+-*/^[]?'\"@#\n ", "??", "//", "/*"])))
        text = "".join(units)
    return text


def _compiles_to_diagnostics(text: str) -> None:
    comp = compile_file("fuzz.asp", text)  # must not raise
    if not comp.ok:
        assert any(d.is_error for d in comp.diagnostics)


@FUZZ
@given(st.binary(max_size=300))
def test_random_bytes(data: bytes) -> None:
    _compiles_to_diagnostics(data.decode("utf-8", errors="replace"))
    _compiles_to_diagnostics(data.decode("latin-1"))


@FUZZ
@given(st.text(alphabet=st.sampled_from(list("abmsx019 .;:=(){}[]<>!&|+-*/^?'\"\n")), max_size=200))
def test_random_token_soup(text: str) -> None:
    _compiles_to_diagnostics("use socnav;\n" + text)
    _compiles_to_diagnostics("from GoAlone { to Halt when " + text)


@FUZZ
@given(mutants())
def test_mutated_examples(text: str) -> None:
    _compiles_to_diagnostics(text)
    try:
        module = parse_module(text)
    except ProgramError:
        return
    formatted = format_text(text)  # whatever parses formats to the same program, comments kept
    with deep_recursion():
        assert parse_module(formatted) == module
    assert [c.text.strip() for c in parse_module(formatted).comments] == [c.text.strip() for c in module.comments]
    assert format_text(formatted) == formatted


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.one_of(mutants().map(lambda t: t.encode("utf-8")), st.binary(max_size=200)))
def test_cli_never_prints_a_traceback(data: bytes) -> None:
    runner = CliRunner()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzz.asp"
        path.write_bytes(data)
        for args in (["check", str(path)], ["check", "--format", "json", str(path)], ["fmt", "--check", str(path)],
                     ["fmt", str(path)]):
            result = runner.invoke(main, args)
            assert result.exit_code in (0, 1, 3), (args, result.output)  # 3: not UTF-8 (docs/EXIT_CODES.md)
            assert "Traceback" not in result.output and "internal error" not in result.output
