"""Printer round trips: print → parse is the identity, `fmt` is idempotent, and comments survive it."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from idipsc import ast
from idipsc.diagnostics import render
from idipsc.parse import parse_module
from idipsc.pipeline import compile_file
from idipsc.printer import WIDTH, format_text, print_expr, print_module

from .ast_strategies import binop, comments, programs, unop

ROOT = Path(__file__).resolve().parents[2]
SOURCES = sorted([*ROOT.glob("examples/*.asp"), *ROOT.glob("stdlib/*.asp")])
PROPERTY = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _comment_texts(text: str) -> list[str]:
    return [c.text.strip() for c in parse_module(text).comments]


@PROPERTY
@given(programs())
def test_generated_programs_are_well_dimensioned(module: ast.Module) -> None:
    """The strategy's claim, checked: its programs compile without errors (so round trips cover real code)."""
    comp = compile_file("generated.asp", print_module(module))
    assert comp.ok, "\n".join(render(d, comp.sources) for d in comp.diagnostics)


@PROPERTY
@given(programs())
def test_print_then_parse_is_the_identity(module: ast.Module) -> None:
    assert parse_module(print_module(module)) == module


@PROPERTY
@given(programs())
def test_fmt_is_idempotent(module: ast.Module) -> None:
    text = print_module(module)
    assert format_text(text) == text
    assert format_text(format_text(text)) == text


@PROPERTY
@given(programs(), st.data())
def test_comments_survive_fmt(module: ast.Module, data: st.DataObject) -> None:
    lines = print_module(module).splitlines()
    out: list[str] = []
    inserted: list[str] = []
    for line in lines:
        if data.draw(st.integers(0, 3)) == 0:  # a comment on its own line, before this one
            c = data.draw(comments())
            indent = data.draw(st.sampled_from(["", "    ", "  "]))
            out.append(indent + c)
            inserted.append(c)
        if data.draw(st.integers(0, 3)) == 0:  # a trailing comment at the end of this line
            c = data.draw(comments())
            line = line + data.draw(st.sampled_from([" ", "  ", "    "])) + c
            inserted.append(c)
        out.append(line)
    if data.draw(st.booleans()):
        c = data.draw(comments())
        out.append(c)
        inserted.append(c)
    text = "\n".join(out) + "\n"
    formatted = format_text(text)
    assert parse_module(formatted) == module
    assert _comment_texts(formatted) == [c.strip() for c in inserted]
    assert format_text(formatted) == formatted


@pytest.mark.parametrize("path", SOURCES, ids=[str(p.relative_to(ROOT)) for p in SOURCES])
def test_examples_and_stdlib_round_trip(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    module = parse_module(text, str(path))
    formatted = format_text(text, str(path))
    assert parse_module(formatted, str(path)) == module
    assert _comment_texts(formatted) == _comment_texts(text)
    assert format_text(formatted, str(path)) == formatted
    assert print_module(module) == formatted  # without the source text, node positions place comments alike


@pytest.mark.parametrize("name", sorted(p.name for p in (ROOT / "examples").glob("*.asp")))
def test_own_examples_are_formatted(name: str) -> None:
    text = (ROOT / "examples" / name).read_text(encoding="utf-8")
    assert format_text(text) == text


def test_layout() -> None:
    text = ("use socnav; param near: m = 2.0 m; from GoAlone, Follow { to Halt when norm(goal) < near;"
            " to Pass when door_open; }")
    assert format_text(text) == (
        "use socnav;\nparam near: m = 2.0 m;\nfrom GoAlone, Follow {\n"
        "    to Halt when norm(goal) < near;\n    to Pass when door_open;\n}\n")


def test_long_predicates_break_before_operators() -> None:
    conj = " && ".join(f"norm(human_pos[{i % 3}]) > {i} m" for i in range(6))
    text = f"use socnav;\nfrom GoAlone {{\n    to Halt when {conj} || door_open;\n}}\n"
    out = format_text(text).splitlines()
    assert out[2] == "    to Halt when norm(human_pos[0]) > 0 m"
    assert out[3] == "              && norm(human_pos[1]) > 1 m"
    assert out[-2] == "              || door_open;"
    assert all(len(line) <= WIDTH for line in out)


def test_blank_lines_are_kept_but_collapsed() -> None:
    text = "use socnav;\n\n\n\nparam a: m = 1 m;\nparam b: m = 2 m;\nfrom GoAlone {\n\n    to Halt when a < b;\n\n}\n"
    assert format_text(text) == (
        "use socnav;\n\nparam a: m = 1 m;\nparam b: m = 2 m;\nfrom GoAlone {\n    to Halt when a < b;\n}\n")


def test_trailing_comments_keep_their_column_when_there_is_room() -> None:
    text = "use socnav;        // the domain\nparam a:   m = 1 m;   // x\nparam long_name_here: m = 1 m; // y\n"
    assert format_text(text) == (
        "use socnav;        // the domain\nparam a: m = 1 m;     // x\nparam long_name_here: m = 1 m; // y\n")
    assert format_text("param a: m = 1 m;// tight\n") == "param a: m = 1 m;  // tight\n"


def test_comment_inside_a_predicate_stays_between_its_operands() -> None:
    text = "use socnav;\nfrom GoAlone {\n    to Halt when door_open // why\n        && norm(goal) < 1 m;\n}\n"
    assert format_text(text) == (
        "use socnav;\nfrom GoAlone {\n    to Halt when door_open // why\n"
        "              && norm(goal) < 1 m;\n}\n")


def test_printer_adds_parentheses_that_synthesized_asts_lack() -> None:
    """ASTs built by synthesis have no Paren nodes: the printer keeps their meaning."""
    a, b, c = ast.Name("a"), ast.Name("b"), ast.Name("c")
    assert print_expr(ast.BinOp("*", ast.BinOp("+", a, b), c)) == "(a + b) * c"
    assert print_expr(ast.BinOp("-", a, ast.BinOp("-", b, c))) == "a - (b - c)"
    assert print_expr(ast.BinOp("&&", ast.BinOp("||", a, b), c)) == "(a || b) && c"
    assert print_expr(ast.BinOp("<", ast.BinOp("<", a, b), c)) == "(a < b) < c"
    assert print_expr(ast.Field(ast.UnOp("-", a), "x")) == "(-a).x"
    assert print_expr(ast.BinOp("^", ast.BinOp("^", a, b), c)) == "(a ^ b) ^ c"
    assert print_expr(ast.UnOp("-", ast.UnOp("-", a))) == "- -a"
    assert print_expr(binop("-", a, unop("-", b))) == "a - -b"
    assert print_expr(ast.BinOp("/", ast.Num("2", "m"), a)) == "2 m / a"  # `2 m/a` would be one unit
