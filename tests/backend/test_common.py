"""The shared lowering: scalars, folding and sharing keep the interpreter's results; names and comments."""

from __future__ import annotations

import inspect
import math
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from idipsc import interp, ir, prims
from idipsc.backend.c import C_RESERVED, emit_c
from idipsc.backend.common import Graph, Guard, In, Num, Par, apply, children, comment_text, lower_policy, mangle_all
from idipsc.backend.python import PY_RESERVED, emit_python, load_module
from idipsc.diagnostics import ProgramError
from idipsc.pipeline import compile_file
from idipsc.recursion import deep_recursion

from .c_harness import GCC, STRICT, run_gcc
from .program_strategies import constants, programs, states


def _scalar_value(g: Graph, i: int, state: Mapping[str, Any], params: Mapping[str, float]) -> float | bool:
    """A direct evaluator of the scalar graph, to test the lowering apart from any printer."""
    if i in g.values:
        return g.values[i]
    node = g.nodes[i]
    if isinstance(node, In):
        raw = state[node.name]
        for k in (node.index, node.axis):
            raw = raw if k is None else raw[k]
        return bool(raw) if node.kind == "bool" else float(raw)
    if isinstance(node, Par):
        return float(params[node.name])
    return apply(node, [_scalar_value(g, c, state, params) for c in children(node)])


def _policy(text: str) -> ir.Policy:
    with tempfile.TemporaryDirectory() as tmp:
        comp = compile_file(Path(tmp) / "t.asp", text=text)
    assert comp.ok and comp.policy is not None, comp.diagnostics
    return comp.policy


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.data_too_large])
@given(data=st.data())
def test_lowered_blocks_choose_as_the_interpreter(data: st.DataObject) -> None:
    """Splitting vectors, folding, dropping lines and sharing subexpressions keep every decision."""
    policy = _policy(data.draw(programs()))
    prog = lower_policy(policy, share_leaves=True)
    g = prog.graph
    params = policy.default_params()
    blocks = {a: b for b in prog.blocks for a in b.actions}
    for state in data.draw(st.lists(states(policy.domain, constants(policy)), min_size=1, max_size=10)):
        for current in policy.domain.actions:
            got = current
            for step in blocks[current].steps if current in blocks else ():
                if isinstance(step, Guard) and (step.cond is None or _scalar_value(g, step.cond, state, params)):
                    got = step.target
                    break
            assert got == interp.step(policy, current, state)


def test_folding_uses_the_interpreters_arithmetic() -> None:
    policy = _policy("action A, B; param k: 1 = 2;\n"
                     "from A { to B when sin(30 deg) + 1 / 0 * 0 != 0.1 + 0.2 && 1 / -0.0 < 0 && k > 1; }")
    prog = lower_policy(policy, share_leaves=False)
    (block,) = prog.blocks
    (test,) = block.steps
    assert isinstance(test, Guard) and test.cond is not None
    # What is left is `k > 1`: every constant part folded, with NaN (inf * 0) and -0.0 as IEEE has them.
    assert prog.graph.nodes[prog.graph.nodes[test.cond].a] == Par("k")  # type: ignore[union-attr]


def test_negative_zero_is_a_constant_of_its_own() -> None:
    g = Graph()
    assert g.num(0.0) != g.num(-0.0)
    assert g.num(math.nan) == g.num(math.nan)
    assert Num(-0.0) != Num(0.0)


def test_lines_after_a_true_one_and_false_lines_are_dropped() -> None:
    policy = _policy("action A, B, C; input x: num;\n"
                     "from A { to B when false; to C when x > 1; to B when true; to C when x < 0; }")
    (block,) = lower_policy(policy, share_leaves=False).blocks
    assert [(s.target, s.cond is None) for s in block.steps if isinstance(s, Guard)] == [("C", False), ("B", True)]


def test_a_recurring_subexpression_is_computed_once() -> None:
    policy = _policy("use socnav; param near: m = 2 m;\n"
                     "from GoAlone { to Halt when norm(human_pos[0]) < near && door_open;"
                     " to Pass when norm(human_pos[0]) < near || norm(human_pos[0]) > 3 * near; }")
    _, source = emit_c(policy, name="t")
    assert source.count("sqrt(") == 1
    assert emit_python(policy, name="t").count("math.sqrt(") == 1


def test_holes_and_empty_domains_are_refused() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        comp = compile_file(Path(tmp) / "h.asp", text="use socnav; from GoAlone { to Halt when ??; }")
    assert comp.policy is not None
    for emit in (lambda p: emit_c(p, name="h"), lambda p: emit_python(p, name="h")):
        with pytest.raises(ProgramError) as info:
            emit(comp.policy)
        assert info.value.diagnostics[0].code == "has-holes"
    with pytest.raises(ProgramError):
        emit_python(_policy("input x: num;"), name="e")


def test_mangling_is_deterministic_and_keeps_names_apart() -> None:
    names = ["int", "int_", "_Bool", "u_Bool", "x", "NULL"]
    c = mangle_all(names, C_RESERVED)
    assert c == {"int": "int__", "int_": "int_", "_Bool": "u_Bool_", "u_Bool": "u_Bool", "x": "x", "NULL": "NULL_"}
    assert list(c) == names and len(set(c.values())) == len(names)
    py = mangle_all(["lambda", "lambda_", "None", "mro", "int"], PY_RESERVED)
    assert py == {"lambda": "lambda__", "lambda_": "lambda_", "None": "None_", "mro": "mro_", "int": "int"}


@pytest.mark.parametrize("text", ["a */ b", "/* x", "x ??/\ny", 'q"""\\', "naïve\u2028x\r\n"])
def test_comment_text_cannot_end_or_open_a_comment(text: str) -> None:
    safe = comment_text(text)
    assert all(" " <= ch <= "~" for ch in safe)
    for bad in ("*/", "/*", "??", '"', "\\"):
        assert bad not in safe


def test_deep_expressions_are_cut_into_locals(tmp_path: Path) -> None:
    """A right-nested expression 250 deep: Python refuses more than 200 nested parentheses."""
    expr = "x"
    for i in range(250):
        expr = f"(1 - {expr})" if i % 2 else f"(x * 0.5 - {expr})"
    policy = _policy(f"action A, B; input x: num;\nfrom A {{ to B when {expr} > 0.25; }}\n")
    module = load_module(emit_python(policy, name="deep"), "deep")
    with deep_recursion():
        for x in (0.1, 0.3, -2.0, 7.0):
            assert module.step("A", {"x": x}).value == interp.step(policy, "A", {"x": x})
    if GCC is not None:
        header, source = emit_c(policy, name="deep")
        (tmp_path / "deep.h").write_text(header)
        (tmp_path / "deep.c").write_text(source)
        run_gcc([*STRICT, "-c", "deep.c"], tmp_path)


def test_emitted_python_helpers_are_the_reference_ones() -> None:
    """The helpers in the emitted module are idipsc.prims' own text, and TWO_PI the same double."""
    policy = _policy("action A, B; input a: num[rad]; input x: num;\n"
                     "from A { to B when angle_diff(a, 1 rad) > 0 rad && x / x < min(x, 2) ^ 0.5; }")
    text = emit_python(policy, name="h")
    module = load_module(text, "h")
    assert module.TWO_PI == prims.TWO_PI
    for helper in (prims.wrap_angle, prims.ieee_div, prims.p_min, prims.ieee_pow):
        assert inspect.getsource(helper) in text
    assert "import idipsc" not in text and "from idipsc" not in text
