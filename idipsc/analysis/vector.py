"""Vectorized evaluation of IR expressions over all examples at once, bit-for-bit equal to idipsc.interp."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from functools import cache
from typing import assert_never, cast

import numpy as np
import numpy.typing as npt

from idipsc import ir
from idipsc.demos.examples import BoolArray, Examples, IntArray
from idipsc.interp import HoleError
from idipsc.prims import TWO_PI, exponent_value, ieee_cos, ieee_pow, ieee_sin, p_angle

# Values while evaluating: a num or bool is an array of shape (n,) or a 0-d array (a constant or a
# parameter, broadcast only at the end); a vec is its two component arrays, which keeps every operation a
# plain elementwise ufunc on contiguous data instead of strided slices of an (n, 2) array.
Num = npt.NDArray[np.float64]
Vec = tuple[Num, Num]
Value = Num | BoolArray | Vec


def _exact_ufunc(fast: Callable[..., Num], ref: Callable[..., float],
                 sample: list[Num]) -> Callable[..., Num]:
    """numpy's transcendental function if it gives libm's results here, else the reference one elementwise.

    numpy may dispatch sin, cos, arctan2 and power to SIMD code (SVML on AVX-512 machines) that differs
    from libm, which the interpreter uses, in the last ulp. We check a fixed sample with the awkward values
    once per process; if numpy disagrees anywhere we fall back to calling the reference on each element
    (correct, slower), so "vectorized equals interpreted" holds on every machine.
    """
    with np.errstate(all="ignore"):
        got = np.asarray(fast(*sample), dtype=np.float64)
    want = np.array([ref(*(float(s[i]) for s in sample)) for i in range(len(sample[0]))], dtype=np.float64)
    finite = ~np.isnan(want)
    if np.array_equal(got, want, equal_nan=True) and np.array_equal(np.signbit(got[finite]),
                                                                    np.signbit(want[finite])):
        return fast
    slow = np.frompyfunc(ref, len(sample), 1)

    def elementwise(*args: Num) -> Num:
        return np.asarray(slow(*args), dtype=np.float64)

    return elementwise


def _sample(k: int) -> list[Num]:
    rng = np.random.default_rng(20261213 + k)
    special = np.array([0.0, -0.0, 1.0, -1.0, 0.5, math.pi, -math.pi, 1e-300, -1e300, math.inf, -math.inf,
                        math.nan])
    return [np.concatenate([np.repeat(special, len(special)) if i == 0 else np.tile(special, len(special)),
                            rng.normal(0.0, 10.0, 4096), rng.uniform(-1e6, 1e6, 1024)]) for i in range(k)]


def _np_sin(x: Num) -> Num:
    return np.sin(x)


def _np_cos(x: Num) -> Num:
    return np.cos(x)


def _np_atan2(y: Num, x: Num) -> Num:
    return np.arctan2(y, x)


def _np_pow(x: Num, k: Num) -> Num:
    # Arrays of at least one dimension, never scalars: numpy turns `x ** 2.0` and `power(x, 0.5)` into x*x
    # and sqrt(x) for a scalar (0-d) exponent, which differ from libm's pow (the interpreter's math.pow) in
    # the last ulp and on -0.0/-inf (a constant base such as `(-0.0) ^ (1/2)` is 0-d too: sqrt gave -0.0).
    shape = np.broadcast(x, k).shape
    base = np.array(np.broadcast_to(x, shape), dtype=np.float64, ndmin=1)
    exponent = np.array(np.broadcast_to(k, shape), dtype=np.float64, ndmin=1)
    return np.power(base, exponent).reshape(shape)


def _atan2_ref(y: float, x: float) -> float:
    return p_angle((x, y))


@cache
def _transcendental(name: str) -> Callable[..., Num]:
    match name:
        case "sin":
            return _exact_ufunc(_np_sin, ieee_sin, _sample(1))
        case "cos":
            return _exact_ufunc(_np_cos, ieee_cos, _sample(1))
        case "atan2":
            return _exact_ufunc(_np_atan2, _atan2_ref, _sample(2))
        case "pow":
            # the exponents a policy writes: small integers and simple fractions
            base = _sample(1)[0]
            ks = np.resize(np.array([2.0, 3.0, -1.0, -2.0, 0.5, -0.5, 1.5, 1 / 3, 4.0, 0.0, 1.0]), len(base))
            return _exact_ufunc(_np_pow, ieee_pow, [base, ks])
    raise AssertionError(name)


def _num(x: float) -> Num:
    return np.asarray(x, dtype=np.float64)


def _input(examples: Examples, ref: ir.InputRef) -> Value:
    raw = examples.inputs[ref.name]
    if ref.index is not None:
        raw = raw[:, ref.index]
    if ref.type.kind == "vec":
        return (np.ascontiguousarray(raw[:, 0], dtype=np.float64),
                np.ascontiguousarray(raw[:, 1], dtype=np.float64))
    if ref.type.kind == "bool":
        return np.asarray(raw, dtype=np.bool_)
    return np.asarray(raw, dtype=np.float64)


def _div(a: Num, b: Num) -> Num:
    # IEEE division is what ieee_div spells out by hand: x/±0 is ±inf with the product of the signs, 0/0 NaN.
    return np.divide(a, b)


def _wrap(d: Num) -> Num:
    # `+ 0.0` turns ceil's -0.0 into 0.0: wrap_angle goes through math.ceil's int, which has no signed zero
    wrapped = d - TWO_PI * (np.ceil((d - math.pi) / TWO_PI) + 0.0)
    return np.where(np.isfinite(d), wrapped, math.nan)


def _prim(name: str, args: list[Value]) -> Value:
    match name:
        case "abs":
            return np.fabs(_as_num(args[0]))
        case "sq":
            x = _as_num(args[0])
            return x * x
        case "sqrt":
            # np.sqrt is IEEE sqrt: NaN below zero, sqrt(-0.0) = -0.0, exactly as ieee_sqrt.
            return np.sqrt(_as_num(args[0]))
        case "min":
            a, b = _as_num(args[0]), _as_num(args[1])
            return np.where(a <= b, a, b)
        case "max":
            a, b = _as_num(args[0]), _as_num(args[1])
            return np.where(a >= b, a, b)
        case "norm":
            x, y = _as_vec(args[0])
            return np.sqrt(x * x + y * y)
        case "dot":
            (ax, ay), (bx, by) = _as_vec(args[0]), _as_vec(args[1])
            return ax * bx + ay * by
        case "cross":
            (ax, ay), (bx, by) = _as_vec(args[0]), _as_vec(args[1])
            return ax * by - ay * bx
        case "dist":
            (ax, ay), (bx, by) = _as_vec(args[0]), _as_vec(args[1])
            dx, dy = ax - bx, ay - by
            return np.sqrt(dx * dx + dy * dy)
        case "angle":
            x, y = _as_vec(args[0])
            return _transcendental("atan2")(y, x)
        case "angle_diff":
            return _wrap(_as_num(args[0]) - _as_num(args[1]))
        case "sin" | "cos":
            return _transcendental(name)(_as_num(args[0]))
    raise AssertionError(f"no vectorized form of primitive {name!r}")


def _as_num(v: Value) -> Num:
    assert not isinstance(v, tuple)
    return cast(Num, v)


def _as_vec(v: Value) -> Vec:
    assert isinstance(v, tuple)
    return v


def _eval(e: ir.Expr, ex: Examples, params: Mapping[str, float], memo: dict[int, Value] | None = None,
          ) -> Value:
    # Inlined `fn` helpers share argument subtrees: evaluating each node object once (by identity, the
    # nodes outlive the call) turns a tree that repeats `hit(v)` ten times into one evaluation of it.
    if memo is None:
        memo = {}
    got = memo.get(id(e))
    if got is None:
        got = memo[id(e)] = _eval_node(e, ex, params, memo)
    return got


def _eval_node(e: ir.Expr, ex: Examples, params: Mapping[str, float], memo: dict[int, Value]) -> Value:
    match e:
        case ir.Const(value=value):
            if isinstance(value, tuple):
                return (_num(value[0]), _num(value[1]))
            if isinstance(value, bool):
                return np.asarray(value, dtype=np.bool_)
            return _num(value)
        case ir.InputRef():
            return _input(ex, e)
        case ir.ParamRef(name=name):
            if name not in params:
                raise HoleError(f"parameter {name!r} has no value")
            return _num(float(params[name]))
        case ir.PredHole():
            raise HoleError("the policy has a predicate hole `??`")
        case ir.Neg(operand=operand):
            v = _eval(operand, ex, params, memo)
            if isinstance(v, tuple):
                return (-v[0], -v[1])
            return -_as_num(v)
        case ir.Not(operand=operand):
            return np.logical_not(_eval(operand, ex, params, memo))
        case ir.Arith(op=op, left=left, right=right):
            return _arith(op, _eval(left, ex, params, memo), _eval(right, ex, params, memo))
        case ir.Pow(base=base, exponent=k):
            return _transcendental("pow")(_as_num(_eval(base, ex, params, memo)), _num(exponent_value(k)))
        case ir.Compare(op=op, left=left, right=right):
            return _compare(op, _eval(left, ex, params, memo), _eval(right, ex, params, memo))
        case ir.Logic(op=op, left=left, right=right):
            a, b = _eval(left, ex, params, memo), _eval(right, ex, params, memo)
            return np.logical_and(a, b) if op == "&&" else np.logical_or(a, b)
        case ir.Component(operand=operand, axis=axis):
            return _as_vec(_eval(operand, ex, params, memo))[axis]
        case ir.MakeVec(x=x, y=y):
            return (_as_num(_eval(x, ex, params, memo)), _as_num(_eval(y, ex, params, memo)))
        case ir.Prim(name=name, args=args):
            return _prim(name, [_eval(a, ex, params, memo) for a in args])
        case _:
            assert_never(e)


def _arith(op: str, a: Value, b: Value) -> Value:
    if isinstance(a, tuple) and isinstance(b, tuple):
        return (a[0] + b[0], a[1] + b[1]) if op == "+" else (a[0] - b[0], a[1] - b[1])
    if isinstance(a, tuple):
        s = _as_num(b)
        return (a[0] * s, a[1] * s) if op == "*" else (_div(a[0], s), _div(a[1], s))
    if isinstance(b, tuple):
        s = _as_num(a)
        return (s * b[0], s * b[1])
    x, y = _as_num(a), _as_num(b)
    if op == "+":
        return x + y
    if op == "-":
        return x - y
    if op == "*":
        return x * y
    return _div(x, y)


def _compare(op: str, a: Value, b: Value) -> BoolArray:
    assert not isinstance(a, tuple) and not isinstance(b, tuple)
    match op:
        case "==":
            return np.equal(a, b)
        case "!=":
            return np.not_equal(a, b)
        case "<":
            return np.less(a, b)
        case "<=":
            return np.less_equal(a, b)
        case ">":
            return np.greater(a, b)
    return np.greater_equal(a, b)


def _values(policy_or_none: ir.Policy | None, params: Mapping[str, float] | None) -> dict[str, float]:
    defaults = policy_or_none.default_params() if policy_or_none is not None else {}
    return {**defaults, **(params or {})}


def eval_expr(e: ir.Expr, examples: Examples, params: Mapping[str, float] | None = None, *,
              memo: dict[int, Value] | None = None) -> npt.NDArray[np.float64] | BoolArray:
    """The value of `e` on every example: shape (n,) for num (float64) and bool, (n, 2) for vec.

    Raises HoleError if `e` contains a predicate hole or a parameter without a value, even inside a branch
    that the interpreter's short-circuit `&&`/`||` would skip (there is no "skip" over whole columns).
    """
    n = len(examples)
    with np.errstate(all="ignore"):
        v = _eval(e, examples, params or {}, memo)
    if isinstance(v, tuple):
        return np.stack([np.broadcast_to(v[0], (n,)), np.broadcast_to(v[1], (n,))], axis=1)
    dtype = np.bool_ if e.type.kind == "bool" else np.float64
    return np.ascontiguousarray(np.broadcast_to(v, (n,)), dtype=dtype)


# Examples evaluated at once by rule_values when no memo is asked for: bounds the subexpression values kept.
CHUNK = 1 << 16


def rule_values(policy: ir.Policy, examples: Examples, params: Mapping[str, float] | None = None, *,
                memo: dict[int, Value] | None = None) -> dict[int, BoolArray]:
    """Each rule's predicate on every example, keyed by the rule's index in `policy.rules`; `memo` (for the
    same examples and params only) keeps every subexpression's value for evaluating parts of them later."""
    values = _values(policy, params)
    n = len(examples)
    if memo is None and n > CHUNK:
        # Every subexpression's value is kept while the rules are evaluated (a float array per feature):
        # over a million examples that is most of a check's memory, so long inputs go a chunk at a time.
        parts = [rule_values(policy, examples.subset(np.arange(lo, min(n, lo + CHUNK))), params)
                 for lo in range(0, n, CHUNK)]
        return {i: np.concatenate([part[i] for part in parts]) for i in range(len(policy.rules))}
    out: dict[int, BoolArray] = {}
    memo = {} if memo is None else memo  # shared: `from A, B` blocks give several rules the very same predicate
    for i, rule in enumerate(policy.rules):
        pred = eval_expr(rule.pred, examples, values, memo=memo)
        assert pred.dtype == np.bool_
        out[i] = cast(BoolArray, pred)
    return out


def transition_table(policy: ir.Policy, values: Mapping[int, BoolArray], n: int) -> npt.NDArray[np.int16]:
    """T[i, a]: the action the policy picks at example i when the current action is a (index into actions).

    Built from the rules' values: the rules of each source are applied last to first, so that the first
    line whose predicate holds is the one left standing (first-match semantics).
    """
    actions = policy.domain.actions
    index = {a: k for k, a in enumerate(actions)}
    table = np.empty((n, len(actions)), dtype=np.int16)
    table[:] = np.arange(len(actions), dtype=np.int16)
    for i in reversed(range(len(policy.rules))):
        rule = policy.rules[i]
        col = index[rule.source]
        table[:, col] = np.where(values[i], np.int16(index[rule.target]), table[:, col])
    return table


def decide(policy: ir.Policy, examples: Examples, params: Mapping[str, float] | None = None,
           prev: IntArray | None = None) -> IntArray:
    """The next action (index into domain.actions) on every example, open loop: the current action is
    `prev` (default: the demonstrated previous action); the first matching `to` line wins, else stay."""
    current = examples.prev if prev is None else prev
    values = rule_values(policy, examples, params)
    return decide_from(policy, values, current)


def decide_from(policy: ir.Policy, values: Mapping[int, BoolArray], current: IntArray) -> IntArray:
    """`decide` from precomputed rule values (the form synthesis and repair call in their inner loops)."""
    actions = policy.domain.actions
    index = {a: k for k, a in enumerate(actions)}
    out = np.asarray(current, dtype=np.int64).copy()
    for i in reversed(range(len(policy.rules))):
        rule = policy.rules[i]
        fire = (current == index[rule.source]) & values[i]
        out[fire] = index[rule.target]
    return out


__all__ = ["Value", "decide", "decide_from", "eval_expr", "rule_values", "transition_table"]
