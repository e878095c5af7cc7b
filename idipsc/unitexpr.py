"""Evaluate unit expressions (the AST of `num[m/s]`, the text of `0.5 m/s`) to units or dimension templates."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from fractions import Fraction

from idipsc import ast
from idipsc.diagnostics import Diagnostic, error
from idipsc.span import Span
from idipsc.units import DIMENSIONLESS, EXPONENT_LIMIT, ONE, UNIT_SYMBOLS, Dim, Unit, bounded, log10_of

# A literal's unit scale stays within 10^±MAX_SCALE_DIGITS (the scale is an exact rational: `km^9999999`
# would be a 30-million-digit integer); any unit past it would put every literal beyond the doubles anyway.
MAX_SCALE_DIGITS = 1000


@dataclass(frozen=True, slots=True)
class DimTemplate:
    """A dimension that may mention dimension variables: `fixed * Π var^exponent`."""

    fixed: Dim = DIMENSIONLESS
    vars: tuple[tuple[str, Fraction], ...] = field(default=())

    def times(self, other: DimTemplate, sign: int = 1) -> DimTemplate:
        exps = dict(self.vars)
        for name, k in other.vars:
            exps[name] = exps.get(name, Fraction(0)) + sign * k
        fixed = self.fixed * other.fixed if sign > 0 else self.fixed / other.fixed
        return DimTemplate(fixed, tuple(sorted((n, k) for n, k in exps.items() if k != 0)))

    def power(self, k: Fraction) -> DimTemplate:
        return DimTemplate(self.fixed**k, tuple((n, e * k) for n, e in self.vars))

    def bind(self, actual: Dim, binding: dict[str, Dim]) -> bool:
        """Bind the one unbound variable so that this template equals `actual`; True if it bound one."""
        unbound = [(n, k) for n, k in self.vars if n not in binding]
        if len(unbound) != 1:
            return False
        name, k = unbound[0]
        rest = DimTemplate(self.fixed, tuple((n, e) for n, e in self.vars if n != name)).substitute(binding)
        assert rest is not None
        binding[name] = (actual / rest) ** (1 / k)
        return True

    def substitute(self, binding: dict[str, Dim]) -> Dim | None:
        """The concrete dimension under `binding`, or None if a variable is unbound."""
        out = self.fixed
        for name, k in self.vars:
            if name not in binding:
                return None
            out = out * binding[name] ** k
        return out


_SYMBOL_EXP = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)(?:\^(-?\d+))?")


def _shown(text: str) -> str:
    """Text for a message, a 5,000-digit exponent cut short."""
    return text if len(text) <= 24 else f"{text[:10]}…{text[-10:]}"


def parse_exponent(text: str) -> Fraction | str:
    """A unit exponent as written (`2`, `-1`, `1/2`) as a rational, or why it is not one."""
    parts = text.split("/")
    width = len(str(EXPONENT_LIMIT))
    too_large = f"the exponent {_shown(text)} is too large (at most {EXPONENT_LIMIT - 1})"
    if any(len(p.lstrip("+-").lstrip("0")) > width for p in parts):  # before int(): it refuses 4,300 digits
        return too_large
    num, den = int(parts[0]), int(parts[1]) if len(parts) > 1 else 1
    if den == 0:
        return f"the exponent {_shown(text)} divides by zero"
    k = Fraction(num, den)
    return k if bounded(k) else too_large


def unit_from_text(text: str, span: Span) -> tuple[Unit | None, Diagnostic | None]:
    """The unit written after a number (`m/s^2`, `kg*m/s^2`): one token, so no parentheses."""
    unit = ONE
    magnitude = 0.0  # log10 of the scale so far, tracked so that no huge scale is ever built
    for i, part in enumerate(re.split(r"(?=[*/])", text)):
        op, body = (part[0], part[1:]) if part[:1] in ("*", "/") else ("*", part)
        m = _SYMBOL_EXP.fullmatch(body)
        sym = UNIT_SYMBOLS.get(m.group(1)) if m else None
        if m is None or sym is None:
            name = m.group(1) if m else body
            return None, error("bad-unit", f"unknown unit {_shown(name)!r} in {_shown(text)!r}", span,
                               "known units: " + " ".join(UNIT_SYMBOLS))
        k = 1
        if m.group(2) is not None:
            exponent = parse_exponent(m.group(2))
            if isinstance(exponent, str):
                return None, error("bad-unit", f"{exponent} in {_shown(text)!r}", span)
            k = int(exponent)
        magnitude += (1 if op == "*" else -1) * k * log10_of(sym.scale)
        if abs(magnitude) > MAX_SCALE_DIGITS:
            return None, error("bad-unit", f"the unit {_shown(text)!r} is more than 10^{MAX_SCALE_DIGITS} times or "
                               "less than a base unit", span)
        sym = sym**k
        unit = sym if i == 0 and op == "*" else (unit * sym if op == "*" else unit / sym)
    return unit, None


def template_of(expr: ast.UnitExpr, allow_vars: bool) -> tuple[DimTemplate | None, list[Diagnostic]]:
    """The dimension of a unit expression in a type; dimension variables only where `allow_vars`."""
    diags: list[Diagnostic] = []

    def go(e: ast.UnitExpr) -> DimTemplate | None:
        match e:
            case ast.UnitSym(name=name, span=span):
                sym = UNIT_SYMBOLS.get(name)
                if sym is None:
                    diags.append(error("bad-unit", f"unknown unit {name!r}", span,
                                       "known units: " + " ".join(UNIT_SYMBOLS)))
                    return None
                return DimTemplate(sym.dim)
            case ast.UnitOne():
                return DimTemplate()
            case ast.DimVar(name=name, span=span):
                if not allow_vars:
                    diags.append(error("bad-unit", f"dimension variable '{name} outside a function signature",
                                       span))
                    return None
                return DimTemplate(DIMENSIONLESS, ((name, Fraction(1)),))
            case ast.UnitMul(left=left, right=right) | ast.UnitDiv(left=left, right=right):
                a, b = go(left), go(right)
                if a is None or b is None:
                    return None
                return a.times(b, 1 if isinstance(e, ast.UnitMul) else -1)
            case ast.UnitPow(base=base, exponent=exponent, span=span):
                k = parse_exponent(exponent)
                if isinstance(k, str):
                    diags.append(error("bad-unit", k, span))
                    return None
                a = go(base)
                if a is None:
                    return None
                out = a.power(k)
                if not out.fixed.within_limits() or not all(bounded(e) for _n, e in out.vars):
                    diags.append(error("bad-unit", "this unit's exponents are too large "
                                       f"(at most {EXPONENT_LIMIT - 1})", span))
                    return None
                return out
        raise AssertionError(e)

    return go(expr), diags


def unit_scale_of(expr: ast.UnitExpr) -> Fraction:
    """The SI scale of a (variable-free, valid) unit expression, e.g. 1/100 for `cm`."""
    match expr:
        case ast.UnitSym(name=name):
            return UNIT_SYMBOLS[name].scale
        case ast.UnitOne() | ast.DimVar():
            return Fraction(1)
        case ast.UnitMul(left=left, right=right):
            return unit_scale_of(left) * unit_scale_of(right)
        case ast.UnitDiv(left=left, right=right):
            return unit_scale_of(left) / unit_scale_of(right)
        case ast.UnitPow(base=base, exponent=exponent):
            k = parse_exponent(exponent)
            if isinstance(k, str):
                raise ValueError(k)  # the checker reports it first; valid expressions never get here
            return unit_scale_of(base) ** int(k) if k.denominator == 1 else Fraction(1)
    raise AssertionError(expr)
