"""IR helpers that passes share."""

from __future__ import annotations

from idipsc import ir
from idipsc.pipeline import compile_file


def _pred(text: str) -> ir.Expr:
    comp = compile_file("p.asp", text=f"use socnav;\nfrom GoAlone {{\n    to Halt when {text};\n}}\n")
    assert comp.ok and comp.policy is not None, comp.diagnostics
    return comp.policy.rules[0].pred


def test_atom_count_counts_the_leaves_logic_combines() -> None:
    assert ir.atom_count(_pred("door_open")) == 1
    assert ir.atom_count(_pred("!door_open")) == 1
    assert ir.atom_count(_pred("norm(door_pos) < 1.0 m && !(door_open || human_present[0])")) == 3
    assert ir.atom_count(_pred("(norm(door_pos) < 1.0 m || door_open) && human_pos[0].x > 2.0 m")) == 3


def test_walk_visits_every_subexpression_in_source_order() -> None:
    comp = compile_file("w.asp", text="use socnav;\nparam d: m = 1 m;\n"
                                      "from GoAlone { to Halt when !door_open && norm(door_pos) < d + 0.5 m; }\n")
    assert comp.policy is not None
    pred = comp.policy.rules[0].pred
    names = [x.name for x in ir.walk(pred) if isinstance(x, ir.InputRef | ir.ParamRef)]
    assert names == ["door_open", "door_pos", "d"]
    assert next(ir.walk(pred)) is pred and all(c in list(ir.walk(pred)) for c in ir.children(pred))


def test_walk_needs_no_recursion_for_a_deep_condition() -> None:
    e: ir.Expr = ir.Const(True, ir.BOOL)
    for _ in range(50_000):
        e = ir.Not(e)
    assert sum(1 for _ in ir.walk(e)) == 50_001
