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
