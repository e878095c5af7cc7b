"""Partial evaluation of a predicate over examples: each atom becomes, per example, a linear form in θ."""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass
from typing import assert_never

import numpy as np
import numpy.typing as npt

from idipsc import ir
from idipsc.analysis import vector
from idipsc.demos.examples import Examples
from idipsc.synth import maxsmt

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


class NotLinear(ValueError):
    """A free parameter occurs where the predicate is not linear in it (inside `norm`, `*` of two params…)."""


@dataclass(frozen=True, eq=False, slots=True)
class PAtom:
    """`Σ coefs[θ]·θ + const  op  0`, one coefficient and constant per example."""

    coefs: dict[str, FloatArray]
    const: FloatArray
    op: maxsmt.CmpOp
    source: ir.Compare


@dataclass(frozen=True, eq=False, slots=True)
class PConst:
    values: BoolArray


@dataclass(frozen=True, eq=False, slots=True)
class PNot:
    operand: PForm


@dataclass(frozen=True, eq=False, slots=True)
class PLogic:
    op: str  # "&&" or "||"
    left: PForm
    right: PForm


PForm = PAtom | PConst | PNot | PLogic

_Linear = tuple[dict[str, FloatArray], FloatArray]


def params_of(e: ir.Expr) -> tuple[str, ...]:
    """The parameters an expression uses, in order of first appearance."""
    return tuple(dict.fromkeys(x.name for x in ir.walk(e) if isinstance(x, ir.ParamRef)))


def partial_eval(pred: ir.Expr, examples: Examples, free: Collection[str], fixed: Mapping[str, float]) -> PForm:
    """`pred` with the `free` params kept symbolic and every other subexpression evaluated per example."""
    n = len(examples)
    free_set = frozenset(free)

    def uses_free(e: ir.Expr) -> bool:
        return any(p in free_set for p in params_of(e))

    def linear(e: ir.Expr) -> _Linear:
        if not uses_free(e):
            return {}, np.broadcast_to(
                np.asarray(vector.eval_expr(e, examples, dict(fixed)), dtype=np.float64), (n,)
            ).copy()
        match e:
            case ir.ParamRef(name=name):
                return {name: np.ones(n)}, np.zeros(n)
            case ir.Neg(operand=o) if o.type.kind == "num":
                c, k = linear(o)
                return {p: -v for p, v in c.items()}, -k
            case ir.Arith(op="+" | "-", left=a, right=b) if e.type.kind == "num":
                ca, ka = linear(a)
                cb, kb = linear(b)
                sign = 1.0 if e.op == "+" else -1.0
                coefs = dict(ca)
                for p, v in cb.items():
                    coefs[p] = coefs.get(p, np.zeros(n)) + sign * v
                return coefs, ka + sign * kb
            case ir.Arith(op="*", left=a, right=b) if e.type.kind == "num" and not (uses_free(a) and uses_free(b)):
                lin, other = (a, b) if uses_free(a) else (b, a)
                c, k = linear(lin)
                s = _num(other, examples, fixed)
                return {p: v * s for p, v in c.items()}, k * s
            case ir.Arith(op="/", left=a, right=b) if e.type.kind == "num" and not uses_free(b):
                c, k = linear(a)
                s = _num(b, examples, fixed)
                with np.errstate(divide="ignore", invalid="ignore"):
                    return {p: v / s for p, v in c.items()}, k / s
        raise NotLinear(f"parameter used non-linearly in {type(e).__name__}")

    def go(e: ir.Expr) -> PForm:
        if not uses_free(e):
            return PConst(
                np.broadcast_to(np.asarray(vector.eval_expr(e, examples, dict(fixed)), dtype=np.bool_), (n,)).copy()
            )
        match e:
            case ir.Compare(op=op, left=a, right=b) if a.type.kind == "num":
                ca, ka = linear(a)
                cb, kb = linear(b)
                coefs = dict(ca)
                for p, v in cb.items():
                    coefs[p] = coefs.get(p, np.zeros(n)) - v
                return PAtom(coefs, ka - kb, op, e)
            case ir.Not(operand=o):
                return PNot(go(o))
            case ir.Logic(op=op, left=a, right=b):
                return PLogic(op, go(a), go(b))
        raise NotLinear(f"parameter used in a {type(e).__name__} that is not a numeric comparison")

    return go(pred)


def _num(e: ir.Expr, examples: Examples, fixed: Mapping[str, float]) -> FloatArray:
    v = np.asarray(vector.eval_expr(e, examples, dict(fixed)), dtype=np.float64)
    return np.broadcast_to(v, (len(examples),)).copy()


_UFUNC = {
    "<": np.less,
    "<=": np.less_equal,
    ">": np.greater,
    ">=": np.greater_equal,
    "==": np.equal,
    "!=": np.not_equal,
}


def _compare(op: str, x: FloatArray) -> BoolArray:
    with np.errstate(invalid="ignore"):
        out: BoolArray = _UFUNC[op](x, 0.0)
    return out


def atom_value(a: PAtom, theta: Mapping[str, float]) -> FloatArray:
    """The left side `Σ coef·θ + const` per example."""
    out = a.const.copy()
    with np.errstate(invalid="ignore", over="ignore"):
        for p, c in a.coefs.items():
            out = out + c * theta[p]
    return out


def holds(f: PForm, theta: Mapping[str, float]) -> BoolArray:
    """The predicate's value per example at these parameter values."""
    match f:
        case PAtom():
            return _compare(f.op, atom_value(f, theta))
        case PConst(values=v):
            return v
        case PNot(operand=o):
            return ~holds(o, theta)
        case PLogic(op="&&", left=a, right=b):
            return holds(a, theta) & holds(b, theta)
        case PLogic(left=a, right=b):
            return holds(a, theta) | holds(b, theta)
        case _:
            assert_never(f)


def atoms(f: PForm) -> list[PAtom]:
    """The atoms of a form, in source order."""
    match f:
        case PAtom():
            return [f]
        case PConst():
            return []
        case PNot(operand=o):
            return atoms(o)
        case PLogic(left=a, right=b):
            return atoms(a) + atoms(b)
        case _:
            assert_never(f)


def example_formula(f: PForm, i: int, margins: Mapping[str, float], theta: Mapping[str, float]) -> maxsmt.Formula:
    """Example i's constraint on θ as a MaxSMT formula; constants fold away so duplicates compare equal."""
    match f:
        case PConst(values=v):
            return maxsmt.Lit(bool(v[i]))
        case PAtom(coefs=coefs, const=const, op=op):
            k = float(const[i])
            cs = tuple((p, float(c[i])) for p, c in coefs.items() if float(c[i]) != 0.0)
            if not np.isfinite(k) or not all(np.isfinite(c) for _, c in cs) or not cs:
                # NaN/inf sides or no remaining θ: the atom's value does not depend on θ (IEEE semantics).
                return maxsmt.Lit(bool(_compare(op, atom_value(f, theta)[i : i + 1])[0]))
            margin = min(margins[p] * abs(c) for p, c in cs)
            return maxsmt.Atom(cs, k, op, margin)
        case PNot(operand=o):
            inner = example_formula(o, i, margins, theta)
            return maxsmt.Lit(not inner.value) if isinstance(inner, maxsmt.Lit) else maxsmt.Not(inner)
        case PLogic(op=op, left=a, right=b):
            left = example_formula(a, i, margins, theta)
            right = example_formula(b, i, margins, theta)
            absorbing = op == "||"  # true absorbs ||, false absorbs &&
            for x, y in ((left, right), (right, left)):
                if isinstance(x, maxsmt.Lit):
                    return x if x.value == absorbing else y
            return maxsmt.Or((left, right)) if op == "||" else maxsmt.And((left, right))
        case _:
            assert_never(f)


def breakpoints(f: PForm, name: str, theta: Mapping[str, float]) -> FloatArray:
    """The θ values at which some atom flips for some example, with the other params held at `theta`."""
    pts: list[FloatArray] = []
    for a in atoms(f):
        c = a.coefs.get(name)
        if c is None:
            continue
        rest = a.const.copy()
        for p, cp in a.coefs.items():
            if p != name:
                rest = rest + cp * theta[p]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -rest / c
        pts.append(t[np.isfinite(t) & (c != 0)])
    return np.unique(np.concatenate(pts)) if pts else np.zeros(0)


__all__ = [
    "NotLinear",
    "PAtom",
    "PConst",
    "PForm",
    "PLogic",
    "PNot",
    "atom_value",
    "atoms",
    "breakpoints",
    "example_formula",
    "holds",
    "params_of",
    "partial_eval",
]
