"""Generated programs and states: the interpreter, the emitted Python and the compiled C choose alike."""

from __future__ import annotations

import math
import random
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, note, settings
from hypothesis import strategies as st

from idipsc import interp, ir
from idipsc.backend.common import mangle_all
from idipsc.backend.python import PY_RESERVED, emit_python, load_module
from idipsc.diagnostics import render
from idipsc.pipeline import compile_file

from .c_harness import GCC, CPolicy
from .program_strategies import NAME_POOL, RandomChooser, constants, param_values, program_text, programs, states

pytestmark = pytest.mark.skipif(GCC is None, reason="needs gcc")


def _compile(text: str, workdir: Path) -> ir.Policy:
    path = workdir / "gen.asp"
    comp = compile_file(path, text=text)
    errors = [render(d, {str(path): text}) for d in comp.diagnostics if d.is_error]
    assert comp.ok and comp.policy is not None, "the strategy made a bad program:\n" + "\n".join(errors)
    return comp.policy


def _check(data: st.DataObject, n_states: int, with_params: bool) -> None:
    text = data.draw(programs(), label="program")
    with tempfile.TemporaryDirectory(prefix="idipsc-diff-") as tmp:
        policy = _compile(text, Path(tmp))
        py = load_module(emit_python(policy, name="gen"), "gen")
        c = CPolicy(policy, "gen", Path(tmp))  # built once, called for every state below
        consts = constants(policy)
        py_names = mangle_all([p.name for p in policy.params], PY_RESERVED)
        param_sets: list[Mapping[str, float] | None] = [None]
        if with_params and policy.params:
            param_sets.append(data.draw(param_values(policy, consts), label="params"))
        for params in param_sets:
            py_params = (py.DEFAULT if params is None else
                         py.Params(**{py_names[k]: v for k, v in params.items()}))
            c_params = None if params is None else c.make_params(params)
            for state in data.draw(st.lists(states(policy.domain, consts), min_size=1, max_size=n_states),
                                   label="states"):
                c_state = c.make_state(state)
                for current in policy.domain.actions:
                    want = interp.step(policy, current, state, params)
                    got_py = py.step(current, state, py_params).value
                    got_c = c.step(current, c_state, c_params)
                    if not want == got_py == got_c:
                        note(f"state={state!r} params={params!r} current={current}")
                    assert got_py == want, "emitted Python disagrees with the interpreter"
                    assert got_c == want, "compiled C disagrees with the interpreter"


_SETTINGS: dict[str, Any] = {
    "deadline": None,
    "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
}


@settings(max_examples=25, **_SETTINGS)
@given(data=st.data())
def test_generated_programs_agree(data: st.DataObject) -> None:
    _check(data, n_states=25, with_params=True)


@pytest.mark.slow
@settings(max_examples=300, **_SETTINGS)
@given(data=st.data())
def test_generated_programs_agree_long(data: st.DataObject) -> None:
    _check(data, n_states=40, with_params=True)


def test_strategy_reaches_every_construct() -> None:
    """The generator makes what it claims: every primitive and operator, helpers, arrays, params, odd names.

    Driven by a seeded random here (hypothesis favours small choices, which is right for finding and
    shrinking failures but makes coverage a matter of luck)."""
    words = ("norm(", "dist(", "dot(", "cross(", "angle(", "angle_diff(", "sin(", "cos(", "sqrt(", "sq(",
             "abs(", "min(", "max(", "^", "vec(", ".x", ".y", " + ", " - ", " * ", " / ", "-(", "fn ", "param ",
             "]: ", "&&", "||", "!", "==", "!=", "<=", ">=", "true", "NULL", "_Bool")
    rng = random.Random(0)
    texts = [program_text(RandomChooser(rng), rng.sample(NAME_POOL, len(NAME_POOL))) for _ in range(200)]
    assert [w for w in words if not any(w in t for t in texts)] == []
    with tempfile.TemporaryDirectory() as tmp:
        for text in texts[:40]:  # and they check
            _compile(text, Path(tmp))


def test_special_values_reach_every_backend() -> None:
    """A hand-picked program on negative zero, NaN and overflow, beside the random ones."""
    text = """
action A, B, C;
input v: vec[m];
input x: num;
param k: 1 = -0.0;
from A { to B when 1 rad / angle_diff(x, 0) < 0; to C when angle(-v) < 0 rad; }
from B { to C when x * 1e300 * 1e300 > 1e308 || min(x, k) != min(x, k); to A when (x ^ 2) != x * x; }
"""
    with tempfile.TemporaryDirectory() as tmp:
        policy = _compile(text, Path(tmp))
        py = load_module(emit_python(policy, name="special"), "special")
        c = CPolicy(policy, "special", Path(tmp))
        for x in (0.0, -0.0, math.nan, math.inf, -math.inf, 1e-300, 3.0, 0.1):
            for v in ([0.0, 0.0], [-0.0, 0.0], [0.0, -0.0], [-0.0, -0.0], [math.nan, 1.0]):
                state = {"v": v, "x": x}
                for current in policy.domain.actions:
                    want = interp.step(policy, current, state)
                    assert py.step(current, state).value == want, (state, current)
                    assert c.step(current, state) == want, (state, current)
