"""Counterexamples on the interpreter: states from z3 models, their replay, and the encoding's self-check."""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import z3

from idipsc import interp, ir
from idipsc.domain import Domain
from idipsc.verify.encode import Encoder, InputVar, input_var_name
from idipsc.verify.floats import Floats, conj
from idipsc.verify.solver import solve, to_double

State = dict[str, object]


@dataclass(frozen=True)
class Replay:
    """What the interpreter does from `source` in `state`: the rule that fires (None: it stays) and the
    action it chooses, whether the assumptions and the property's `when` hold, and so whether it violates."""

    source: str
    state: State
    rule: ir.Rule | None
    chosen: str
    assumed: bool
    when: bool
    violates: bool


def state_of(model: z3.ModelRef, enc: Encoder, domain: Domain) -> State:
    """The state (DEMOS.md's JSON shape, SI units) a model describes; inputs the formula does not read are
    0 (or false)."""
    values: dict[str, float | bool] = {}
    for name, var in enc.inputs.items():
        if var.kind == "bool":
            values[name] = z3.is_true(model.eval(z3.Bool(name), model_completion=True))
        else:
            values[name] = to_double(model.eval(z3.Real(name), model_completion=True))
    return assemble(domain, values)


def assemble(domain: Domain, values: Mapping[str, float | bool]) -> State:
    state: State = {}
    for spec in domain.inputs:
        def one(index: int | None, kind: str = spec.kind, name: str = spec.name) -> object:
            if kind == "bool":
                return bool(values.get(input_var_name(name, index, None), False))
            if kind == "num":
                return float(values.get(input_var_name(name, index, None), 0.0))
            return [float(values.get(input_var_name(name, index, axis), 0.0)) for axis in (0, 1)]

        state[spec.name] = one(None) if spec.size is None else [one(i) for i in range(spec.size)]
    return state


def _holds(e: ir.Expr, state: State, params: Mapping[str, float]) -> bool:
    return interp.evaluate(e, state, params) is True


def replay(policy: ir.Policy, prop: ir.Property, source: str, state: State) -> Replay:
    params = policy.default_params()
    assumed = all(_holds(a.pred, state, params) for a in policy.assumptions)
    when = _holds(prop.pred, state, params)
    rule = interp.explain(policy, source, state, params)
    chosen = source if rule is None else rule.target
    breaks = chosen == prop.target if prop.mode == "never" else chosen != prop.target
    return Replay(source, state, rule, chosen, assumed, when, assumed and when and breaks)


def replay_signed(policy: ir.Policy, prop: ir.Property, source: str, state: State) -> Replay:
    """The replay of `state`, or, if it does not violate, of the first state with one of its zeros made
    -0.0 that does: the solver does not track the sign of a zero, which `x / 0` turns into an infinity's."""
    first = replay(policy, prop, source, state)
    if first.violates:
        return first
    for name, path in _number_paths(policy.domain):
        x = _get(state[name], path)
        if x == 0.0:
            trial = replay(policy, prop, source, _with(state, name, path, -x))  # 0.0 <-> -0.0
            if trial.violates:
                return trial
    return first


def _plainer(x: float) -> list[float]:
    """Values to try instead of x, plainest first: 0, ±1, ±10, … up to x's size, then x to 1-3 digits."""
    if x == 0.0:
        return []
    sign = 1.0 if x > 0 else -1.0
    out = [0.0] + [sign * 10.0**k for k in range(7) if 10.0**k < abs(x)]
    for digits in (1, 2, 3):
        y = float(f"{x:.{digits}g}")
        if math.isfinite(y) and y != x and y not in out:
            out.append(y)
    return out


def simplified(policy: ir.Policy, prop: ir.Property, r: Replay) -> Replay:
    """The counterexample with each number replaced by the plainest value that keeps it one (same source,
    same action chosen), one input component at a time in the domain's order: z3 picks values such as
    1.7976931348623157e+308 for inputs the violation does not care about."""
    best = r
    for name, path in _number_paths(policy.domain):
        for candidate in _plainer(_get(best.state[name], path)):
            trial = replay(policy, prop, best.source, _with(best.state, name, path, candidate))
            if trial.violates and trial.chosen == best.chosen:
                best = trial
                break
    return best


def _number_paths(domain: Domain) -> list[tuple[str, tuple[int, ...]]]:
    """Where each number of a state sits: (input, index path), in the domain's order."""
    paths: list[tuple[str, tuple[int, ...]]] = []
    for spec in domain.inputs:
        if spec.kind == "bool":
            continue
        for elem in [()] if spec.size is None else [(i,) for i in range(spec.size)]:
            paths += [(spec.name, (*elem, axis)) for axis in (0, 1)] if spec.kind == "vec" else [(spec.name, elem)]
    return paths


def _with(state: State, name: str, path: tuple[int, ...], x: float) -> State:
    out = copy.deepcopy(state)
    out[name] = _set(out[name], path, x)
    return out


_FAR = 1e6  # how far an edge is looked for along one input (SI units)


def edges(policy: ir.Policy, prop: ir.Property, r: Replay) -> list[Replay]:
    """Counterexamples at the edges of the violating region around `r`: along each number of the state,
    in each direction, the farthest state (to within a double or so, by bisection on the interpreter)
    that still violates, where the region ends before ±1e6. For repair, which learns a threshold from
    the examples it is shown: these show it where the property starts and stops failing."""
    out: list[Replay] = []
    for name, path in _number_paths(policy.domain):
        x0 = _get(r.state[name], path)
        for far in (x0 - _FAR, x0 + _FAR):
            if replay(policy, prop, r.source, _with(r.state, name, path, far)).violates:
                continue  # no edge this way (the input may not matter at all)
            good, bad = x0, far
            for _ in range(80):
                mid = good / 2.0 + bad / 2.0
                if mid in (good, bad):
                    break
                if replay(policy, prop, r.source, _with(r.state, name, path, mid)).violates:
                    good = mid
                else:
                    bad = mid
            if good != x0:
                out.append(replay(policy, prop, r.source, _with(r.state, name, path, good)))
    return out


def _get(value: Any, path: tuple[int, ...]) -> float:
    for i in path:
        value = value[i]
    return float(value)


def _set(value: Any, path: tuple[int, ...], x: float) -> Any:
    if not path:
        return x
    value[path[0]] = _set(value[path[0]], path[1:], x)
    return value


def _input_value(state: State, var: InputVar) -> Any:
    raw: Any = state[var.name]
    if var.index is not None:
        raw = raw[var.index]
    if var.axis is not None:
        raw = raw[var.axis]
    return raw


def admits(policy: ir.Policy, prop: ir.Property, source: str, state: State, *, budget_s: float) -> bool | None:
    """Whether the sound model admits what the interpreter does in `state`: with the inputs fixed to the
    state's doubles, every assumption, the property's `when` and each `to` line out of `source` can take
    the truth value the interpreter gives it. It must (the model over-approximates every double
    computation); False is a bug in the encoding. None: z3 could not tell within the budget."""
    params = policy.default_params()
    enc = Encoder(Floats(sound=True, prefix="check"), params)
    exprs = [a.pred for a in policy.assumptions] + [prop.pred] + [r.pred for r in policy.rules_from(source)]
    parts = [enc.boolean(e) == z3.BoolVal(_holds(e, state, params)) for e in exprs]
    for name, var in enc.inputs.items():
        value = _input_value(state, var)
        if var.kind == "bool":
            parts.append(z3.Bool(name) == z3.BoolVal(bool(value)))
        else:
            parts.append(z3.Real(name) == z3.RealVal(Fraction(float(value))))
    answer = solve(conj(*parts), enc.floats.facts, budget_s=budget_s)
    return None if answer.verdict == "unknown" else answer.verdict == "sat"


__all__ = ["Replay", "State", "admits", "assemble", "edges", "replay", "replay_signed", "simplified",
           "state_of"]
