"""Dropping one operand of a predicate's `&&`/`||`: every way, the atoms each saves, the params it orphans."""

from __future__ import annotations

from idipsc import ast
from idipsc.parse import parse_module
from idipsc.printer import print_expr
from idipsc.synth.simplify import atoms, drops, module_atoms, module_names

HEAD = """use socnav;
param a: m = 1 m;
param b: m = 2 m;
param c: m/s = 0.2 m/s;
"""


def _pred(cond: str) -> ast.Expr:
    module = parse_module(HEAD + f"from GoAlone {{ to Halt when {cond}; }}\n")
    block = next(d for d in module.decls if isinstance(d, ast.FromBlock))
    return block.rules[0].pred


def _texts(cond: str) -> list[tuple[str, str, int]]:
    return [(print_expr(d.pred), print_expr(d.dropped), d.atoms) for d in drops(_pred(cond))]


def test_each_operand_of_each_logic_node_can_go() -> None:
    got = _texts("(norm(goal) < a && !door_open) || robot_vel.x < c")
    assert got == [
        ("robot_vel.x < c", "norm(goal) < a && !door_open", 1),
        ("norm(goal) < a && !door_open", "robot_vel.x < c", 1),
        ("!door_open || robot_vel.x < c", "norm(goal) < a", 1),
        ("norm(goal) < a || robot_vel.x < c", "!door_open", 1),
    ]


def test_parentheses_of_the_logic_go_and_those_inside_atoms_stay() -> None:
    got = dict((rest, gone) for rest, gone, _ in _texts("((goal + target).y < a || norm(goal) > b) && !door_open"))
    assert "(goal + target).y < a && !door_open" in got
    assert got["(goal + target).y < a || norm(goal) > b"] == "!door_open"


def test_a_dropped_operand_saves_its_comparisons() -> None:
    atoms = {gone: n for _, gone, n in _texts("(norm(goal) < a && norm(goal) > b) || door_open")}
    assert atoms["norm(goal) < a && norm(goal) > b"] == 2
    assert atoms["door_open"] == 1  # a boolean input is an atom too


def test_an_atom_alone_has_nothing_to_drop() -> None:
    assert drops(_pred("norm(goal) < a")) == []


def test_the_names_a_module_reads() -> None:
    rules = "from GoAlone { to Halt when near() && robot_vel.x < c; }\n"
    module = parse_module(HEAD + "fn near() -> bool = norm(goal) < b;\n" + rules)
    names = module_names(module)
    assert {"b", "c", "goal", "robot_vel"} <= names
    assert "a" not in names  # declared, read by nothing: a drop that leaves it so removes it


def test_protected_atoms_are_never_dropped() -> None:
    pred = _pred("(norm(goal) < a && !door_open) || robot_vel.x < c")
    assert atoms(pred) == {"norm(goal) < a", "!door_open", "robot_vel.x < c"}  # a negated input is one atom
    kept = {print_expr(d.dropped) for d in drops(pred, frozenset({"norm(goal) < a"}))}
    assert kept == {"robot_vel.x < c", "!door_open"}  # every drop that would take `norm(goal) < a` is gone


def test_a_module_s_atoms_are_those_of_its_lines_and_fns() -> None:
    fn = "fn near() -> bool = norm(goal) < b;\n"
    module = parse_module(HEAD + fn + "from GoAlone { to Halt when near() || door_open; }\n")
    assert module_atoms(module) == {"norm(goal) < b", "near()", "door_open"}
