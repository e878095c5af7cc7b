"""Typed IR back to `.asp` source that re-parses to the same IR, and short names for thresholds."""

from __future__ import annotations

import math
import re
from fractions import Fraction
from typing import assert_never

from idipsc import ir
from idipsc.units import BASES, Dim, format_dim

_SYMBOL = {"L": "m", "T": "s", "M": "kg", "A": "rad"}

# Precedence levels of grammar/asp.lark, low to high.
_OR, _AND, _CMP, _SUM, _PROD, _POW, _UNARY, _POSTFIX, _ATOM = range(1, 10)


def unit_token(dim: Dim) -> str:
    """The unit of `dim` as one UNIT token (`m/s`, `m^2`, `s^-1`); '' for dimensionless.

    The token cannot start with `1`, so a dimension with no positive exponent is written with negative
    ones (`s^-1`, not `1/s`). Fractional exponents have no token form.
    """
    num: list[str] = []
    den: list[str] = []
    for base, k in zip(BASES, dim.exponents(), strict=True):
        if k.denominator != 1:
            raise ValueError(f"a unit with a fractional exponent ({format_dim(dim)}) has no literal form")
        sym = _SYMBOL[base]
        if k > 0:
            num.append(sym if k == 1 else f"{sym}^{k.numerator}")
        elif k < 0:
            den.append(sym if k == -1 else f"{sym}^{-k.numerator}")
    if not num:
        pairs = zip(BASES, dim.exponents(), strict=True)
        return "*".join(f"{_SYMBOL[b]}^{k.numerator}" for b, k in pairs if k < 0)
    return "*".join(num) + "".join("/" + d for d in den)


def number(value: float) -> str:
    """A float as a NUMBER token (shortest repr; no sign)."""
    if not math.isfinite(value):
        raise ValueError(f"{value} has no literal form")
    text = repr(abs(value))
    return text


def literal(value: float, dim: Dim) -> str:
    """A constant with its unit: `0.5 m/s`, `-2 s^-1`, `3` (dimensionless)."""
    unit = unit_token(dim)
    sign = "-" if math.copysign(1.0, value) < 0 else ""
    body = number(value)
    return f"{sign}{body} {unit}" if unit else f"{sign}{body}"


def param_decl(name: str, dim: Dim, value: float) -> str:
    return f"param {name}: {format_dim(dim)} = {literal(value, dim)};"


def render(e: ir.Expr) -> str:
    """Source text for an expression, with the fewest parentheses the grammar needs."""
    return _r(e, 0)


def _wrap(text: str, level: int, need: int) -> str:
    return f"({text})" if level < need else text


def _r(e: ir.Expr, need: int) -> str:
    match e:
        case ir.Const(value=value, type=t):
            if isinstance(value, bool):
                return "true" if value else "false"
            if isinstance(value, tuple):
                return f"vec({literal(value[0], t.dim)}, {literal(value[1], t.dim)})"
            text = literal(value, t.dim)
            return _wrap(text, _UNARY, need) if text.startswith("-") else text
        case ir.InputRef(name=name, index=index):
            return name if index is None else f"{name}[{index}]"
        case ir.ParamRef(name=name):
            return name
        case ir.PredHole():
            return "??"
        case ir.Neg(operand=o):
            return _wrap("-" + _r(o, _UNARY), _UNARY, need)
        case ir.Not(operand=o):
            return _wrap("!" + _r(o, _UNARY), _UNARY, need)
        case ir.Arith(op=op, left=left, right=right):
            lvl = _SUM if op in "+-" else _PROD
            return _wrap(f"{_r(left, lvl)} {op} {_r(right, lvl + 1)}", lvl, need)
        case ir.Pow(base=base, exponent=k):
            return _wrap(f"{_r(base, _UNARY)} ^ {_exponent(k)}", _POW, need)
        case ir.Compare(op=op, left=left, right=right):
            return _wrap(f"{_r(left, _SUM)} {op} {_r(right, _SUM)}", _CMP, need)
        case ir.Logic(op=op, left=left, right=right):
            lvl = _OR if op == "||" else _AND
            return _wrap(f"{_r(left, lvl)} {op} {_r(right, lvl + 1)}", lvl, need)
        case ir.Component(operand=o, axis=axis):
            return f"{_r(o, _POSTFIX)}.{'xy'[axis]}"
        case ir.MakeVec(x=x, y=y):
            return f"vec({_r(x, 0)}, {_r(y, 0)})"
        case ir.Prim(name=name, args=args):
            return f"{name}({', '.join(_r(a, 0) for a in args)})"
        case _:
            assert_never(e)


def _exponent(k: Fraction) -> str:
    if k.denominator == 1:
        return str(k.numerator) if k >= 0 else f"({k.numerator})"
    return f"({k.numerator}/{k.denominator})"


def feature_slug(e: ir.Expr) -> str:
    """A short identifier fragment naming what a feature reads: `human_pos0`, `goal_target`."""
    names: list[str] = []
    _collect(e, names)
    slug = "_".join(dict.fromkeys(names)) or "c"
    return re.sub(r"[^A-Za-z0-9_]", "", slug)[:24].rstrip("_") or "c"


def _collect(e: ir.Expr, out: list[str]) -> None:
    match e:
        case ir.InputRef(name=name, index=index):
            out.append(name if index is None else f"{name}{index}")
        case ir.Const() | ir.ParamRef() | ir.PredHole():
            pass
        case ir.Neg(operand=o) | ir.Not(operand=o) | ir.Component(operand=o) | ir.Pow(base=o):
            _collect(o, out)
        case ir.Arith(left=a, right=b) | ir.Compare(left=a, right=b) | ir.Logic(left=a, right=b):
            _collect(a, out)
            _collect(b, out)
        case ir.MakeVec(x=a, y=b):
            _collect(a, out)
            _collect(b, out)
        case ir.Prim(args=args):
            for a in args:
                _collect(a, out)
        case _:
            assert_never(e)


def fresh_name(base: str, taken: set[str] | frozenset[str]) -> str:
    """`base`, or `base_2`, `base_3`… : the first not in `taken`."""
    if base not in taken:
        return base
    i = 2
    while f"{base}_{i}" in taken:
        i += 1
    return f"{base}_{i}"


__all__ = ["feature_slug", "fresh_name", "literal", "number", "param_decl", "render", "unit_token"]
