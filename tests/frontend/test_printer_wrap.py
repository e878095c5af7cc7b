"""Long conditions: `fmt` breaks them to fit 100 columns, outermost operators first, and wrap_condition lays
one out for splicing into a file at a given column."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from idipsc import ast
from idipsc.diagnostics import ProgramError
from idipsc.domain import SOCNAV
from idipsc.parse import parse_module
from idipsc.printer import WIDTH, format_text, print_expr, print_module, wrap_condition

from .ast_strategies import binop, comments, unop

PROPERTY = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _program(pred: str, target: str = "Halt") -> str:
    return f"use socnav;\nfrom GoAlone {{\n    to {target} when {pred};\n}}\n"


# ---------------------------------------------------------------------------------------------- strategies

_VEC = [ast.Index(ast.Name(n), ast.Num(str(i))) for n in ("human_pos", "human_vel") for i in range(3)] + \
    [ast.Name(n) for n in ("goal", "target", "robot_vel", "door_pos")]
_POS = [v for v in _VEC if "vel" not in print_expr(v)]
_NAME = st.from_regex(r"[a-z][a-z0-9_]{0,23}", fullmatch=True).filter(
    lambda s: s not in {"to", "when", "from", "use", "true", "false", "fn", "param", "input", "num", "vec", "bool",
                        "domain", "action", "extern"})


@st.composite
def atoms(draw: st.DrawFn) -> ast.Expr:
    """A comparison or a bool input, at most 65 columns: what synthesis and people write."""
    kind = draw(st.sampled_from(["norm", "x", "dist", "bool", "cross"]))
    if kind == "bool":
        name = ast.Index(ast.Name("human_present"), ast.Num(str(draw(st.integers(0, 2)))))
        return draw(st.sampled_from([ast.Name("door_open"), name]))
    if kind == "norm":
        left: ast.Expr = ast.Call("norm", (draw(st.sampled_from(_POS)),))
    elif kind == "x":
        a, b = draw(st.sampled_from(_VEC)), draw(st.sampled_from(_VEC))
        left = ast.Field(ast.Paren(binop("-", a, b)), draw(st.sampled_from(["x", "y"])))
    elif kind == "dist":
        left = ast.Call("dist", (draw(st.sampled_from(_POS)), draw(st.sampled_from(_POS))))
    else:
        left = ast.Call("abs", (ast.Call("cross", (draw(st.sampled_from(_POS)), draw(st.sampled_from(_POS)))),))
    right = ast.Name(draw(_NAME)) if draw(st.booleans()) else ast.Num(str(draw(st.integers(0, 99))), "m")
    return binop(draw(st.sampled_from(["<", "<=", ">", ">="])), left, right)


def _combine(kids: st.SearchStrategy[ast.Expr]) -> st.SearchStrategy[ast.Expr]:
    return st.one_of(
        st.builds(lambda a, b: binop("&&", a, b), kids, kids),
        st.builds(lambda a, b: binop("||", a, b), kids, kids),
        st.builds(lambda a: ast.Paren(a), kids),
        st.builds(lambda a: unop("!", a), kids),
    )


# Any shape: a line longer than the width has nothing left to break at.
CONDITIONS = st.recursive(atoms(), _combine, max_leaves=24)


def _chain(operands: st.SearchStrategy[ast.Expr]) -> st.SearchStrategy[ast.Expr]:
    def join(items: list[ast.Expr], ops: list[str]) -> ast.Expr:
        out = items[0]
        for op, item in zip(ops, items[1:], strict=False):
            out = binop(op, out, item)
        return out

    return st.builds(join, st.lists(operands, min_size=1, max_size=8), st.lists(st.sampled_from(["&&", "||"]),
                                                                                   min_size=7, max_size=7))


def _grouped(e: ast.Expr, bang: bool) -> ast.Expr:
    return unop("!", ast.Paren(e)) if bang else ast.Paren(e)


# Chains of chains, two groups deep: every line fits, since every atom fits at its column.
NESTED = _chain(st.one_of(atoms(), st.builds(_grouped, _chain(st.one_of(atoms(), st.builds(
    _grouped, _chain(atoms()), st.booleans()))), st.booleans())))


def _unbreakable(line: str) -> bool:
    """A line with no `&&`/`||` left in it: one operand, longer than its room."""
    return " && " not in line and " || " not in line


def _same(text: str, pred: ast.Expr) -> bool:
    return parse_module(_program(text)).decls[1].rules[0].pred == pred  # type: ignore[union-attr]


# ---------------------------------------------------------------------------------------------- fmt


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])  # big programs
@given(NESTED, st.sampled_from(["Halt", "Pass", "Follow", "GoAlone"]))
def test_long_conditions_fit_in_100_columns_and_reparse(pred: ast.Expr, target: str) -> None:
    module = parse_module(_program(print_expr(pred), target))
    out = print_module(module)
    assert all(len(line) <= WIDTH for line in out.splitlines()), out
    assert parse_module(out) == module
    assert format_text(out) == out


@PROPERTY
@given(CONDITIONS, st.sampled_from(["Halt", "GoAlone"]))
def test_any_condition_is_broken_wherever_it_can_be(pred: ast.Expr, target: str) -> None:
    module = parse_module(_program(print_expr(pred), target))
    out = print_module(module)
    assert all(len(line) <= WIDTH or _unbreakable(line) for line in out.splitlines()), out
    assert parse_module(out) == module
    assert format_text(out) == out


def test_outermost_operators_break_first() -> None:
    near = " && ".join(f"norm(human_pos[{i}]) < near_enough_{i}" for i in range(3))
    out = format_text(_program(f"{near} || door_open && norm(door_pos) < 1 m"))
    assert out.splitlines()[2:6] == [
        "    to Halt when norm(human_pos[0]) < near_enough_0",
        "              && norm(human_pos[1]) < near_enough_1",
        "              && norm(human_pos[2]) < near_enough_2",
        "              || door_open && norm(door_pos) < 1 m;",  # fits: its `&&` stays on the line
    ]


def test_a_group_too_long_breaks_inside_its_parentheses_lined_up_after_them() -> None:
    inner = " || ".join(f"norm(human_pos[{i}]) < near_enough_{i}" for i in range(3))
    out = format_text(_program(f"!door_open && !({inner})"))
    assert out.splitlines()[2:6] == [
        "    to Halt when !door_open",
        "              && !(norm(human_pos[0]) < near_enough_0",
        "                || norm(human_pos[1]) < near_enough_1",
        "                || norm(human_pos[2]) < near_enough_2);",
    ]


def test_a_comparison_too_long_breaks_before_its_operator() -> None:
    atom = ("abs(cross(human_vel[0], human_pos[1] + human_pos[2] - human_pos[0]))"
            " > go_alone_halt_human0_vel_human1_cross")
    out = format_text(_program(f"door_open && {atom}"))
    assert out.splitlines()[2:5] == [
        "    to Halt when door_open",
        "              && abs(cross(human_vel[0], human_pos[1] + human_pos[2] - human_pos[0]))",
        "                     > go_alone_halt_human0_vel_human1_cross;",
    ]
    assert format_text(out) == out


def test_an_operand_that_nothing_can_break_stays_whole() -> None:
    """No break point: the line stays as it is (as 1,000 nested parentheses do, tests/frontend/test_deep.py)."""
    text = _program("norm(" + " + ".join(["human_pos[0]"] * 12) + ") < 1 m")
    assert format_text(text) == text


def test_comment_at_the_end_of_a_long_line_does_not_keep_a_column_past_the_width() -> None:
    pred = " && ".join(f"norm(human_pos[{i}]) < {i} m" for i in range(5))
    out = format_text(f"use socnav;\nfrom GoAlone {{\n    to Halt when {pred}; // why\n}}\n")
    assert "              && norm(human_pos[4]) < 4 m;  // why" in out.splitlines()


# ---------------------------------------------------------------------------------------------- wrap_condition


@PROPERTY
@given(st.one_of(NESTED, CONDITIONS), st.integers(0, 24), st.integers(100, 140), st.integers(0, 2))
def test_wrap_condition_fits_and_reparses(pred: ast.Expr, indent: int, width: int, tail: int) -> None:
    text = print_expr(pred)
    out = wrap_condition(text, indent, width, tail)
    lines = out.split("\n")
    assert out == out.strip() and not out.endswith(";")
    columns = [indent + len(lines[0]), *map(len, lines[1:])]
    columns[-1] += tail
    assert all(c <= width or _unbreakable(line) for c, line in zip(columns, lines, strict=True)), out
    assert _same(out, pred)
    assert wrap_condition(pred, indent, width, tail) == out  # the AST lays out alike


@PROPERTY
@given(CONDITIONS)
def test_spliced_at_its_column_the_condition_is_what_fmt_prints(pred: ast.Expr) -> None:
    head = "    to Halt when "
    text = _program(wrap_condition(print_expr(pred), len(head)))
    assert format_text(text) == text


def test_wrap_condition_contract() -> None:
    cond = " && ".join(f"norm(human_pos[{i}]) < near_enough_{i}" for i in range(3))
    assert wrap_condition(cond, 17) == (
        "norm(human_pos[0]) < near_enough_0\n"
        "              && norm(human_pos[1]) < near_enough_1\n"
        "              && norm(human_pos[2]) < near_enough_2")
    assert wrap_condition("door_open&&norm(goal)<1 m", 17) == "door_open && norm(goal) < 1 m"  # canonical spacing
    assert wrap_condition("(door_open)", 0) == "(door_open)"  # parentheses as written
    # the `;` after the condition counts: 99 columns of code and a `;` fit, 100 do not
    atom = "norm(goal) < " + "x" * (99 - 17 - len("door_open && norm(goal) < "))
    assert "\n" not in wrap_condition(f"door_open && {atom}", 17)
    assert "\n" in wrap_condition(f"door_open && {atom}x", 17)


def test_wrap_condition_keeps_every_comment_and_leaves_the_semicolon_code() -> None:
    cond = ("norm(human_pos[0]) < near_enough_0 /* first */\n && norm(human_pos[1]) < near_enough_1"
            " && norm(human_pos[2]) < near_enough_2 // last")
    out = wrap_condition(cond, 17)
    assert out == (
        "norm(human_pos[0]) < near_enough_0 /* first */\n"
        "              && norm(human_pos[1]) < near_enough_1\n"
        "              // last\n"
        "              && norm(human_pos[2]) < near_enough_2")
    text = _program(out)
    assert [c.text for c in parse_module(text).comments] == ["/* first */", "// last"]
    assert format_text(text) == text


def test_wrap_condition_refuses_what_is_not_one_condition() -> None:
    with pytest.raises(ProgramError):
        wrap_condition("door_open &&", 17)
    with pytest.raises(ValueError):
        wrap_condition("door_open; to Pass when door_open", 17)


@given(comments())
def test_a_comment_alone_before_the_condition_stays_before_it(comment: str) -> None:
    out = wrap_condition(f"{comment}\ndoor_open", 17)
    text = _program(out)
    assert [c.text.strip() for c in parse_module(text).comments] == [comment.strip()]
    assert _same(out, ast.Name("door_open"))


def test_socnav_names_used_here_exist() -> None:
    names = {spec.name for spec in SOCNAV.inputs}
    assert {"human_pos", "human_vel", "goal", "target", "robot_vel", "door_pos", "door_open",
            "human_present"} <= names
