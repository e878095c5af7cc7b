"""Which operations left free (floats.Left) a model gives impossible values: those to encode exactly next.

This steers the search only. A model that passes is still replayed on the interpreter before anything is
said, so the check may be loose: it errs towards "impossible" (refining one operation more than needed).
"""

from __future__ import annotations

from collections.abc import Mapping
from fractions import Fraction

import z3

from idipsc import interp
from idipsc.verify.encode import Encoder
from idipsc.verify.floats import ETA, OVERFLOW, F, Floats, Left, U


def _fraction(val: z3.ExprRef) -> Fraction | None:
    if z3.is_rational_value(val):
        return Fraction(val.numerator_as_long(), val.denominator_as_long())
    if z3.is_algebraic_value(val):
        return Fraction(val.approx(40).as_fraction())
    return None


class _Values:
    def __init__(self, model: z3.ModelRef) -> None:
        self.model = model

    def true(self, b: z3.BoolRef) -> bool:
        return bool(z3.is_true(self.model.eval(b, model_completion=True)))

    def finite(self, x: F) -> Fraction | None:
        """x's value if the model makes it finite, else None."""
        if not self.true(x.fin):
            return None
        return _fraction(self.model.eval(x.v, model_completion=True))


def _near(result: Fraction, exact: Fraction, eta: Fraction) -> bool:
    return abs(result - exact) <= U * abs(exact) + eta


def _possible(vals: _Values, left: Left) -> bool:
    """Whether the free result could be what the operation gives its operands (all finite; anything else
    is refined, to be safe)."""
    ops = [vals.finite(x) for x in left.operands]
    if any(v is None for v in ops):
        return False
    if left.op == "sqrt":
        (a,) = ops
        assert a is not None
        r = vals.finite(left.result)
        if a < 0:
            return vals.true(left.result.nan)
        return r is not None and r >= 0 and (r * r - a) ** 2 <= (3 * U * a) ** 2 + ETA
    a, b = ops
    assert a is not None and b is not None
    if left.op == "div":
        if b == 0:
            return False
        exact = a / b
    elif left.op == "mul":
        exact = a * b
    else:
        exact = a + b
    if abs(exact) >= OVERFLOW:
        return vals.true(left.result.pinf if exact > 0 else left.result.ninf)
    r = vals.finite(left.result)
    return r is not None and _near(r, exact, ETA)


def culprits(model: z3.ModelRef, formula: z3.BoolRef, enc: Encoder, state: Mapping[str, object],
             params: Mapping[str, float], suspects: frozenset[int]) -> frozenset[int]:
    """Of the suspect operations, those inside a comparison that the model decides otherwise than the
    interpreter does in `state` (the doubles nearest the model's inputs) and that matters: given the
    interpreter's value alone, the model no longer satisfies `formula`. Else those inside any comparison
    decided otherwise; else all suspects."""
    wrong = []
    for node, term in enc.compares():
        ops = enc.ops_in(node) & suspects
        actual = interp.evaluate(node, state, params) is True
        if ops and z3.is_true(model.eval(term, model_completion=True)) != actual:
            wrong.append((term, actual, ops))
    deciding: set[int] = set()
    for term, actual, ops in wrong:
        flipped = z3.substitute(formula, (term, z3.BoolVal(actual)))
        if not z3.is_true(model.eval(flipped, model_completion=True)):
            deciding |= ops
    return frozenset(deciding) or frozenset().union(*(ops for _, _, ops in wrong)) or suspects


def impossible(model: z3.ModelRef, floats: Floats) -> frozenset[int]:
    """The nonlinear operations left free whose values in `model` no rounding of their operands gives."""
    vals = _Values(model)
    return frozenset(left.index for left in floats.left_free if left.index >= 0 and not _possible(vals, left))


__all__ = ["culprits", "impossible"]
