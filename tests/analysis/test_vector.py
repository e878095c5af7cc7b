"""The vectorized evaluator agrees bit for bit with the reference interpreter."""

from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from analysis_support import build_examples
from hypothesis import given, settings
from hypothesis import strategies as st

from idipsc import interp, ir
from idipsc.analysis.vector import decide, eval_expr, rule_values
from idipsc.demos.examples import Examples
from idipsc.domain import Domain, InputSpec
from idipsc.interp import HoleError
from idipsc.pipeline import load_policy
from idipsc.units import LENGTH

ROOT = Path(__file__).resolve().parents[2]
NUM, VEC, BOOL = ir.Type("num"), ir.Type("vec", LENGTH), ir.BOOL

SPECIAL = [0.0, -0.0, 1.0, -1.0, 0.5, math.pi, -math.pi, 2 * math.pi, 1e-310, 1e308, -1e308, math.inf,
           -math.inf, math.nan]
floats = st.one_of(st.sampled_from(SPECIAL), st.floats(-10.0, 10.0), st.floats(allow_nan=True))
finite = st.one_of(st.sampled_from([0.0, -0.0, 1.0, 2.0, 100.0]), st.floats(-20.0, 20.0))


def same(got: np.ndarray, want: np.ndarray) -> bool:
    """Equal values, NaN equal to NaN, and the same sign of every zero."""
    if got.shape != want.shape or got.dtype != want.dtype:
        return False
    if got.dtype == np.bool_:
        return bool(np.array_equal(got, want))
    nan = np.isnan(want)
    return bool(np.array_equal(got, want, equal_nan=True)
                and np.array_equal(np.signbit(got[~nan]), np.signbit(want[~nan])))


def interpreted(e: ir.Expr, ex: Examples, params: dict[str, float]) -> np.ndarray:
    values = [interp.evaluate(e, ex.state(i), params) for i in range(len(ex))]
    if e.type.kind == "vec":
        return np.array(values, dtype=np.float64).reshape(len(ex), 2)
    return np.array(values, dtype=np.bool_ if e.type.kind == "bool" else np.float64)


# ------------------------------------------------------------------------------------ generated expressions
GEN = Domain("gen", ("A", "B"), (
    InputSpec("a", "num", LENGTH), InputSpec("b", "num", LENGTH), InputSpec("u", "vec", LENGTH),
    InputSpec("v", "vec", LENGTH), InputSpec("w", "vec", LENGTH, 2), InputSpec("f", "bool"),
    InputSpec("g", "bool", size=2),
))


def num_leaf() -> st.SearchStrategy[ir.Expr]:
    return st.one_of(
        st.builds(lambda x: ir.Const(x, NUM), floats),
        st.sampled_from([ir.InputRef("a", None, NUM), ir.InputRef("b", None, NUM), ir.ParamRef("p", NUM)]),
    )


def vec_leaf() -> st.SearchStrategy[ir.Expr]:
    return st.one_of(
        st.builds(lambda x, y: ir.Const((x, y), VEC), floats, floats),
        st.sampled_from([ir.InputRef("u", None, VEC), ir.InputRef("v", None, VEC), ir.InputRef("w", 0, VEC),
                         ir.InputRef("w", 1, VEC)]),
    )


EXPONENTS = [Fraction(2), Fraction(3), Fraction(-1), Fraction(-2), Fraction(1, 2), Fraction(-1, 2),
             Fraction(3, 2), Fraction(1, 3), Fraction(0)]


def nums(depth: int) -> st.SearchStrategy[ir.Expr]:
    if depth == 0:
        return num_leaf()
    n, v = nums(depth - 1), vecs(depth - 1)
    return st.one_of(
        num_leaf(),
        st.builds(lambda x: ir.Neg(x, NUM), n),
        st.builds(lambda op, x, y: ir.Arith(op, x, y, NUM), st.sampled_from("+-*/"), n, n),
        st.builds(lambda x, k: ir.Pow(x, k, NUM), n, st.sampled_from(EXPONENTS)),
        st.builds(lambda x, ax: ir.Component(x, ax, NUM), v, st.sampled_from([0, 1])),
        st.builds(lambda name, x: ir.Prim(name, (x,), NUM),
                  st.sampled_from(["abs", "sq", "sqrt", "sin", "cos"]), n),
        st.builds(lambda name, x, y: ir.Prim(name, (x, y), NUM),
                  st.sampled_from(["min", "max", "angle_diff"]), n, n),
        st.builds(lambda name, x: ir.Prim(name, (x,), NUM), st.sampled_from(["norm", "angle"]), v),
        st.builds(lambda name, x, y: ir.Prim(name, (x, y), NUM),
                  st.sampled_from(["dot", "cross", "dist"]), v, v),
    )


def vecs(depth: int) -> st.SearchStrategy[ir.Expr]:
    if depth == 0:
        return vec_leaf()
    n, v = nums(depth - 1), vecs(depth - 1)
    return st.one_of(
        vec_leaf(),
        st.builds(lambda x: ir.Neg(x, VEC), v),
        st.builds(lambda op, x, y: ir.Arith(op, x, y, VEC), st.sampled_from("+-"), v, v),
        st.builds(lambda op, x, s: ir.Arith(op, x, s, VEC), st.sampled_from("*/"), v, n),
        st.builds(lambda s, x: ir.Arith("*", s, x, VEC), n, v),
        st.builds(lambda x, y: ir.MakeVec(x, y, VEC), n, n),
    )


def bools(depth: int) -> st.SearchStrategy[ir.Expr]:
    leaf = st.one_of(st.builds(lambda b: ir.Const(b, BOOL), st.booleans()),
                     st.sampled_from([ir.InputRef("f", None, BOOL), ir.InputRef("g", 0, BOOL),
                                      ir.InputRef("g", 1, BOOL)]))
    if depth == 0:
        return leaf
    n, b = nums(depth - 1), bools(depth - 1)
    return st.one_of(
        leaf,
        st.builds(lambda op, x, y: ir.Compare(op, x, y), st.sampled_from(["<", "<=", ">", ">=", "==", "!="]),
                  n, n),
        st.builds(lambda op, x, y: ir.Compare(op, x, y), st.sampled_from(["==", "!="]), b, b),
        st.builds(ir.Not, b),
        st.builds(lambda op, x, y: ir.Logic(op, x, y), st.sampled_from(["&&", "||"]), b, b),
    )


def gen_state() -> st.SearchStrategy[dict[str, object]]:
    vec = st.tuples(floats, floats).map(list)
    return st.fixed_dictionaries({
        "a": floats, "b": floats, "u": vec, "v": vec, "w": st.tuples(vec, vec).map(list),
        "f": st.booleans(), "g": st.tuples(st.booleans(), st.booleans()).map(list),
    })


@settings(max_examples=200, deadline=None)
@given(e=st.one_of(nums(3), vecs(3), bools(3)), states=st.lists(gen_state(), min_size=1, max_size=8),
       p=floats)
def test_generated_expressions_agree(e: ir.Expr, states: list[dict[str, object]], p: float) -> None:
    ex = build_examples(GEN, states, ["A"] * len(states), ["A"] * len(states))
    assert same(eval_expr(e, ex, {"p": p}), interpreted(e, ex, {"p": p}))


@pytest.mark.parametrize("k", [Fraction(1, 2), Fraction(3, 2), Fraction(2), Fraction(1, 3), Fraction(-1, 2)])
@pytest.mark.parametrize("x", [-0.0, 0.0, -math.inf, math.inf, -1.0, 4.0])
def test_a_constant_power_is_libms(x: float, k: Fraction) -> None:
    """A constant base is a 0-d array, for which numpy computes `x ^ 0.5` as sqrt(x): -0.0 for -0.0, where
    the interpreter's pow gives 0.0 (found by hypothesis as `(0, 0) * (-0.0) ^ (1/2)`)."""
    e = ir.Pow(ir.Const(x, NUM), k, NUM)
    ex = build_examples(GEN, [{"a": 0.0, "b": 0.0, "u": [0.0, 0.0], "v": [0.0, 0.0], "w": [[0.0, 0.0]] * 2,
                               "f": True, "g": [True, False]}] * 2, ["A", "A"], ["A", "A"])
    assert same(np.broadcast_to(eval_expr(e, ex, {"p": 0.0}), (2,)).astype(np.float64),
                interpreted(e, ex, {"p": 0.0}))


@pytest.mark.parametrize("name", ["abs", "sq", "sqrt", "sin", "cos", "min", "max", "angle_diff", "norm",
                                  "angle", "dot", "cross", "dist"])
def test_every_primitive_on_special_values(name: str) -> None:
    """All pairs of awkward values, for each primitive and for every operator on them."""
    xs, ys = np.meshgrid(np.array(SPECIAL), np.array(SPECIAL))
    xs, ys = xs.ravel(), ys.ravel()
    states = [{"a": x, "b": y, "u": [x, y], "v": [y, x], "w": [[x, x], [y, y]], "f": True, "g": [True, False]}
              for x, y in zip(xs.tolist(), ys.tolist(), strict=True)]
    ex = build_examples(GEN, states, ["A"] * len(states), ["A"] * len(states))
    a, b = ir.InputRef("a", None, NUM), ir.InputRef("b", None, NUM)
    u, v = ir.InputRef("u", None, VEC), ir.InputRef("v", None, VEC)
    arity = {"norm": (u,), "angle": (u,), "dot": (u, v), "cross": (u, v), "dist": (u, v),
             "min": (a, b), "max": (a, b), "angle_diff": (a, b)}
    e = ir.Prim(name, arity.get(name, (a,)), NUM)
    assert same(eval_expr(e, ex), interpreted(e, ex, {}))
    for op in "+-*/":
        e2 = ir.Arith(op, a, b, NUM)
        assert same(eval_expr(e2, ex), interpreted(e2, ex, {}))
    for k in EXPONENTS:
        e3 = ir.Pow(a, k, NUM)
        assert same(eval_expr(e3, ex), interpreted(e3, ex, {}))


def test_holes_and_missing_params_raise() -> None:
    ex = build_examples(GEN, [], [], [])
    with pytest.raises(HoleError):
        eval_expr(ir.Compare("<", ir.ParamRef("q", NUM), ir.Const(1.0, NUM)), ex, {})
    with pytest.raises(HoleError):
        eval_expr(ir.Logic("&&", ir.Const(False, BOOL), ir.PredHole(0)), ex, {})


def test_shapes_and_dtypes() -> None:
    states = [{"a": 1.0, "b": 2.0, "u": [1.0, 2.0], "v": [0.0, 0.0], "w": [[0, 0], [1, 1]], "f": False,
               "g": [False, True]}] * 3
    ex = build_examples(GEN, states, ["A"] * 3, ["A"] * 3)
    assert eval_expr(ir.Const(2.5, NUM), ex).tolist() == [2.5] * 3
    assert eval_expr(ir.Const((1.0, -1.0), VEC), ex).shape == (3, 2)
    assert eval_expr(ir.Const(True, BOOL), ex).dtype == np.bool_
    assert eval_expr(ir.InputRef("w", 1, VEC), ex).tolist() == [[1.0, 1.0]] * 3


# ---------------------------------------------------------------------------------- examples/door.asp
@pytest.fixture(scope="module")
def door() -> ir.Policy:
    policy, _ = load_policy(ROOT / "examples" / "door.asp")
    return policy


def socnav_state() -> st.SearchStrategy[dict[str, object]]:
    vec = st.tuples(finite, finite).map(list)
    three = st.tuples(vec, vec, vec).map(list)
    return st.fixed_dictionaries({
        "goal": vec, "target": vec, "robot_vel": vec, "human_pos": three, "human_vel": three,
        "human_present": st.tuples(st.booleans(), st.booleans(), st.booleans()).map(list),
        "door_open": st.booleans(), "door_pos": vec,
    })


@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_door_policy_agrees_with_interpreter(door: ir.Policy, data: st.DataObject) -> None:
    states = data.draw(st.lists(socnav_state(), min_size=1, max_size=12))
    actions = door.domain.actions
    prev = data.draw(st.lists(st.sampled_from(actions), min_size=len(states), max_size=len(states)))
    params = data.draw(st.fixed_dictionaries({"near": finite, "gap": finite}))
    ex = build_examples(door.domain, states, prev, prev)
    got = decide(door, ex, params)
    want = [actions.index(interp.step(door, prev[i], ex.state(i), params)) for i in range(len(ex))]
    assert got.tolist() == want
    values = rule_values(door, ex, params)
    merged = {**door.default_params(), **params}
    for i, rule in enumerate(door.rules):
        assert values[i].tolist() == [bool(interp.evaluate(rule.pred, ex.state(j), merged))
                                      for j in range(len(ex))]


def test_decide_with_explicit_prev(door: ir.Policy) -> None:
    state = {"goal": [8, 0], "target": [1, 0], "robot_vel": [1, 0], "human_pos": [[1, 0], [5, 0], [100, 0]],
             "human_vel": [[0, 0]] * 3, "human_present": [True, True, False], "door_open": True,
             "door_pos": [9, 0]}
    ex = build_examples(door.domain, [state, state], ["GoAlone", "GoAlone"], ["GoAlone", "GoAlone"])
    acts = door.domain.actions
    # GoAlone: human 1 m ahead, next human 4 m behind it, closing speed 1 m/s > 0: Pass
    assert [acts[i] for i in decide(door, ex)] == ["Pass", "Pass"]
    prev = np.array([acts.index("Halt"), acts.index("Follow")])
    assert [acts[i] for i in decide(door, ex, prev=prev)] == ["Halt", "Follow"]


def test_long_inputs_are_evaluated_a_chunk_at_a_time_with_the_same_values(monkeypatch: pytest.MonkeyPatch
                                                                          ) -> None:
    from idipsc.analysis import vector
    from idipsc.domain import SOCNAV

    policy, _ = load_policy(ROOT / "examples" / "nice.asp")
    rng = np.random.default_rng(5)
    n = 1000
    inputs = {spec.name: (rng.random((n, *spec.shape)) < 0.5 if spec.kind == "bool"
                          else rng.normal(0.0, 4.0, (n, *spec.shape)))
              for spec in SOCNAV.inputs}
    zeros = np.zeros(n, dtype=np.int64)
    ex = Examples(SOCNAV, inputs, rng.integers(0, 4, n), zeros, zeros, np.zeros(n), np.ones(n), ("x",) * n)
    whole = rule_values(policy, ex)
    monkeypatch.setattr(vector, "CHUNK", 77)  # chunks that end anywhere, the last one short
    chunked = rule_values(policy, ex)
    assert whole.keys() == chunked.keys()
    for i in whole:
        np.testing.assert_array_equal(whole[i], chunked[i])
