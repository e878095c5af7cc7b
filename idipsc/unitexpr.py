"""Evaluate unit expressions (the AST of `num[m/s]`, the text of `0.5 m/s`) to units or dimension templates."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from fractions import Fraction

from idipsc import ast
from idipsc.diagnostics import Diagnostic, error
from idipsc.span import Span
from idipsc.units import DIMENSIONLESS, ONE, UNIT_SYMBOLS, Dim, Unit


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


def unit_from_text(text: str, span: Span) -> tuple[Unit | None, Diagnostic | None]:
    """The unit written after a number (`m/s^2`, `kg*m/s^2`): one token, so no parentheses."""
    unit = ONE
    for i, part in enumerate(re.split(r"(?=[*/])", text)):
        op, body = (part[0], part[1:]) if part[:1] in ("*", "/") else ("*", part)
        m = _SYMBOL_EXP.fullmatch(body)
        sym = UNIT_SYMBOLS.get(m.group(1)) if m else None
        if m is None or sym is None:
            name = m.group(1) if m else body
            return None, error("bad-unit", f"unknown unit {name!r} in {text!r}", span,
                               "known units: " + " ".join(UNIT_SYMBOLS))
        if m.group(2) is not None:
            sym = sym ** int(m.group(2))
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
            case ast.UnitPow(base=base, exponent=exponent):
                a = go(base)
                return None if a is None else a.power(Fraction(exponent))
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
            k = Fraction(exponent)
            return unit_scale_of(base) ** int(k) if k.denominator == 1 else Fraction(1)
    raise AssertionError(expr)
