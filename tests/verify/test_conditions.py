"""Conditions that can never hold, or always do, under a policy's assumptions (what repair refuses to write)."""

from __future__ import annotations

from pathlib import Path

import pytest

from idipsc import ir
from idipsc.pipeline import compile_file
from idipsc.verify.conditions import constant_lines, constant_truth

CART = """domain cart;
action Cruise, Stop;
input gap: num[m];
input blocked: bool;
assume gap >= 0 m;
from Cruise {{
    to Stop when {cond};
}}
"""


def _policy(tmp_path: Path, cond: str, name: str = "c.asp") -> ir.Policy:
    path = tmp_path / name
    path.write_text(CART.format(cond=cond))
    comp = compile_file(path)
    assert comp.ok and comp.policy is not None, comp.diagnostics
    return comp.policy


@pytest.mark.parametrize(("cond", "truth"), [
    ("gap < -1 m", False),            # a threshold below what the assumptions let the input reach
    ("gap >= 0 m || blocked", True),
    ("blocked && !blocked", False),
    ("gap * gap < 0 m^2", False),
    ("gap < 2 m", None),              # a real condition: it holds in some states and not in others
    ("blocked || gap > 10 m", None),
])
def test_constant_truth_under_the_assumptions(tmp_path: Path, cond: str, truth: bool | None) -> None:
    policy = _policy(tmp_path, cond)
    assert constant_truth(policy, policy.rules[0].pred) is truth


def test_only_lines_the_change_wrote_are_asked(tmp_path: Path) -> None:
    before = _policy(tmp_path, "gap < -1 m", "before.asp")
    assert [(r.target, t) for r, t in constant_lines(before)] == [("Stop", False)]
    assert constant_lines(before, before) == []  # an unchanged line is not the change's doing
    after = _policy(tmp_path, "gap < 1.5 m", "after.asp")
    assert constant_lines(after, before) == []
