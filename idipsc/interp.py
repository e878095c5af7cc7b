"""The reference interpreter: the meaning of a policy that every other evaluator is tested against."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, assert_never

from idipsc import ir
from idipsc.prims import PRIMS, Vec, exponent_value, ieee_div, ieee_pow
from idipsc.recursion import deep_recursion

Value = float | bool | Vec


class HoleError(ValueError):
    """The policy still has a hole (`??`) where a value is needed."""


def _state_value(state: Mapping[str, object], ref: ir.InputRef) -> Value:
    raw: Any = state[ref.name]  # JSON-shaped: a number, a bool, [x, y], or a list of those
    if ref.index is not None:
        raw = raw[ref.index]
    if ref.type.kind == "vec":
        return (float(raw[0]), float(raw[1]))
    if ref.type.kind == "bool":
        return bool(raw)
    return float(raw)


def evaluate(e: ir.Expr, state: Mapping[str, object], params: Mapping[str, float]) -> Value:
    """The value of one expression in a state (the dict of DEMOS.md) with the given parameter values."""
    match e:
        case ir.Const(value=value):
            return value
        case ir.InputRef():
            return _state_value(state, e)
        case ir.ParamRef(name=name):
            if name not in params:
                raise HoleError(f"parameter {name!r} has no value")
            return float(params[name])
        case ir.PredHole():
            raise HoleError("the policy has a predicate hole `??`")
        case ir.Neg(operand=operand):
            v = evaluate(operand, state, params)
            if isinstance(v, tuple):
                return (-v[0], -v[1])
            return -float(v)
        case ir.Not(operand=operand):
            return not evaluate(operand, state, params)
        case ir.Arith(op=op, left=left, right=right):
            return _arith(op, evaluate(left, state, params), evaluate(right, state, params))
        case ir.Pow(base=base, exponent=k):
            return ieee_pow(_num(evaluate(base, state, params)), exponent_value(k))
        case ir.Compare(op=op, left=left, right=right):
            a, b = evaluate(left, state, params), evaluate(right, state, params)
            return _compare(op, a, b)
        case ir.Logic(op="&&", left=left, right=right):
            return bool(evaluate(left, state, params)) and bool(evaluate(right, state, params))
        case ir.Logic(op="||", left=left, right=right):
            return bool(evaluate(left, state, params)) or bool(evaluate(right, state, params))
        case ir.Logic():
            raise AssertionError(e.op)
        case ir.Component(operand=operand, axis=axis):
            v = evaluate(operand, state, params)
            assert isinstance(v, tuple)
            return v[axis]
        case ir.MakeVec(x=x, y=y):
            return (_num(evaluate(x, state, params)), _num(evaluate(y, state, params)))
        case ir.Prim(name=name, args=args):
            return PRIMS[name](*(evaluate(a, state, params) for a in args))
        case _:
            assert_never(e)


def _num(v: Value) -> float:
    assert not isinstance(v, tuple), "the checker lets only numbers reach here"
    return float(v)


def _arith(op: str, a: Value, b: Value) -> Value:
    if isinstance(a, tuple) and isinstance(b, tuple):
        if op == "+":
            return (a[0] + b[0], a[1] + b[1])
        return (a[0] - b[0], a[1] - b[1])
    if isinstance(a, tuple):
        s = _num(b)
        return (a[0] * s, a[1] * s) if op == "*" else (ieee_div(a[0], s), ieee_div(a[1], s))
    if isinstance(b, tuple):
        s = _num(a)
        return (s * b[0], s * b[1])
    x, y = _num(a), _num(b)
    if op == "+":
        return x + y
    if op == "-":
        return x - y
    if op == "*":
        return x * y
    return ieee_div(x, y)


def _compare(op: str, a: Value, b: Value) -> bool:
    if op == "==":
        return a == b
    if op == "!=":
        return a != b
    x, y = _num(a), _num(b)
    if op == "<":
        return x < y
    if op == "<=":
        return x <= y
    if op == ">":
        return x > y
    return x >= y


def step(policy: ir.Policy, current: str, state: Mapping[str, object],
         params: Mapping[str, float] | None = None) -> str:
    """The next action: the first `to` line out of `current` whose predicate holds, else `current`."""
    rule = explain(policy, current, state, params)
    return current if rule is None else rule.target


def explain(policy: ir.Policy, current: str, state: Mapping[str, object],
            params: Mapping[str, float] | None = None) -> ir.Rule | None:
    """The rule that fires (None when the action stays), for reports that say why."""
    values = policy.default_params() if params is None else {**policy.default_params(), **params}
    with deep_recursion():
        for rule in policy.rules:
            if rule.source == current and evaluate(rule.pred, state, values):
                return rule
    return None


__all__ = ["HoleError", "Value", "evaluate", "explain", "step"]
