"""Deep nesting: 1,000 levels of parentheses (and of operators) parse, check, print and interpret without
a RecursionError."""

from __future__ import annotations

import sys
from pathlib import Path

from click.testing import CliRunner

from idipsc.cli import main
from idipsc.interp import step
from idipsc.ir_print import format_policy
from idipsc.parse import parse_module
from idipsc.pipeline import compile_file
from idipsc.printer import format_text
from idipsc.recursion import deep_recursion

DEPTH = 1000
STATE: dict[str, object] = {
    "goal": (1.0, 0.0), "target": (0.0, 0.0), "robot_vel": (0.0, 0.0), "human_pos": [(100.0, 0.0)] * 3,
    "human_vel": [(0.0, 0.0)] * 3, "human_present": [False] * 3, "door_open": True, "door_pos": (0.0, 0.0)}


def _program(pred: str) -> str:
    return f"use socnav;\nfrom GoAlone {{\n    to Halt when {pred};\n}}\n"


def test_parentheses_parse_check_print_and_interpret() -> None:
    assert sys.getrecursionlimit() <= 5000  # the test means something only under a modest limit
    text = _program("(" * DEPTH + "norm(goal) < 2 m" + ")" * DEPTH)
    comp = compile_file("deep.asp", text)
    assert comp.ok, comp.diagnostics
    assert comp.policy is not None
    assert step(comp.policy, "GoAlone", STATE) == "Halt"
    assert format_text(text) == text
    with deep_recursion():  # dataclass equality recurses once per level
        assert parse_module(format_text(text)) == parse_module(text)


def test_parentheses_around_every_operand() -> None:
    """1,000 nested `(1 m + (…))`: a deep IR, not only deep parentheses."""
    text = _program("(1 cm + " * DEPTH + "0 m" + ")" * DEPTH + " > norm(goal)")
    comp = compile_file("deep.asp", text)
    assert comp.ok, comp.diagnostics
    assert comp.policy is not None
    assert format_text(text) == text
    assert format_policy(comp.policy).count("0.01 m") == DEPTH
    assert step(comp.policy, "GoAlone", STATE) == "Halt"  # 1000 × 1 cm = 10 m > 1 m
    assert step(comp.policy, "GoAlone", {**STATE, "goal": (11.0, 0.0)}) == "GoAlone"


def test_deep_unary_and_long_chains() -> None:
    minus = _program("-" * DEPTH + "norm(goal) < 1 m")  # 1000 negations: an even count, so +norm(goal)
    comp = compile_file("deep.asp", minus)
    assert comp.ok, comp.diagnostics
    with deep_recursion():
        assert parse_module(format_text(minus)) == parse_module(minus)
    nots = _program("!" * (DEPTH + 1) + "door_open")
    comp = compile_file("deep.asp", nots)
    assert comp.ok and comp.policy is not None
    assert step(comp.policy, "GoAlone", STATE) == "GoAlone"  # an odd number of `!`: false
    chain = _program(" && ".join(["door_open"] * DEPTH))
    comp = compile_file("deep.asp", chain)
    assert comp.ok and comp.policy is not None
    assert step(comp.policy, "GoAlone", STATE) == "Halt"
    formatted = format_text(chain)
    assert formatted.count("\n") == 3 + DEPTH  # `use`, `from`, `}` and one line per operand
    assert format_text(formatted) == formatted


def test_cli_on_a_deep_file(tmp_path: Path) -> None:
    path = tmp_path / "deep.asp"
    path.write_text(_program("(" * DEPTH + "door_open" + ")" * DEPTH))
    runner = CliRunner()
    result = runner.invoke(main, ["check", str(path)])
    assert result.exit_code == 0, result.output
    result = runner.invoke(main, ["check", "--dump-after", "lower", str(path)])
    assert result.exit_code == 0 and "GoAlone -> Halt when door_open" in result.stdout
    result = runner.invoke(main, ["fmt", "--check", str(path)])
    assert result.exit_code == 0, result.output
