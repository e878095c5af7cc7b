"""Units: literals converted to SI at compile time, and the algebra of dimensions."""

from __future__ import annotations

import math
from fractions import Fraction

import pytest
from hypothesis import given
from hypothesis import strategies as st

from idipsc import ast
from idipsc.parse import parse_module
from idipsc.pipeline import compile_file
from idipsc.span import NOWHERE
from idipsc.unitexpr import template_of, unit_from_text
from idipsc.units import ANGLE, DIMENSIONLESS, LENGTH, MASS, TIME, UNIT_SYMBOLS, Dim, Unit, format_dim

from .ast_strategies import literal_unit


def _param(unit: str, literal: str) -> tuple[float, Dim]:
    comp = compile_file("units.asp", f"param p: {unit} = {literal};\n")
    assert comp.ok, comp.diagnostics
    assert comp.policy is not None
    (p,) = comp.policy.params
    assert p.default is not None
    return p.default, p.dim


@pytest.mark.parametrize(("unit", "literal", "si", "dim"), [
    ("m", "30 cm", 0.3, LENGTH),
    ("m", "1 km", 1000.0, LENGTH),
    ("m", "25 mm", 0.025, LENGTH),
    ("m", "2.0m", 2.0, LENGTH),  # the unit may follow the number without a space
    ("rad", "90 deg", math.pi / 2, ANGLE),
    ("rad", "180 deg", math.pi, ANGLE),
    ("rad", "1.5 rad", 1.5, ANGLE),
    ("s", "2 min", 120.0, TIME),
    ("s", "1 h", 3600.0, TIME),
    ("s", "250 ms", 0.25, TIME),
    ("kg", "3 g", 0.003, MASS),
    ("N", "1 N", 1.0, MASS * LENGTH / TIME**2),
    ("kg*m/s^2", "1 N", 1.0, MASS * LENGTH / TIME**2),
    ("N", "2 kg*m/s^2", 2.0, MASS * LENGTH / TIME**2),
    ("m/s", "36 km/h", 10.0, LENGTH / TIME),
    ("m/s", "30 cm/s", 0.3, LENGTH / TIME),
    ("m/s^2", "1 m/s^2", 1.0, LENGTH / TIME**2),
    ("1/s", "4 Hz", 4.0, DIMENSIONLESS / TIME),
    ("Hz", "2 s^-1", 2.0, DIMENSIONLESS / TIME),
    ("m^2", "1e4 cm^2", 1.0, LENGTH**2),
    ("1", "0.5", 0.5, DIMENSIONLESS),
    ("m", "-1e-3 km", -1.0, LENGTH),
])
def test_literals_are_converted_to_si(unit: str, literal: str, si: float, dim: Dim) -> None:
    value, got_dim = _param(unit, literal)
    assert value == si  # exact: each literal is rounded once, from an exact rational
    assert got_dim == dim


def test_conversion_rounds_once() -> None:
    """The exact rational value times the exact scale, rounded once: not a product of two rounded floats."""
    assert _param("m", "2.01 km")[0] == 2010.0
    assert 2.01 * 1000 != 2010.0  # what a float product would have given
    assert _param("m", "0.57 cm")[0] == 0.0057
    assert 0.57 * 0.01 != 0.0057


def test_all_reference_symbols_are_known() -> None:
    for sym in ["m", "cm", "mm", "km", "s", "ms", "min", "h", "kg", "g", "rad", "deg", "N", "Hz"]:
        assert sym in UNIT_SYMBOLS


# (st.fractions is slow to draw; small rationals built from integers cover the same ground)
small = st.builds(Fraction, st.integers(-8, 8), st.sampled_from([1, 1, 2, 3]))
dims = st.builds(Dim, small, small, small, small)
powers = st.builds(Fraction, st.integers(-6, 6), st.sampled_from([1, 2, 4]))


@given(dims, dims, dims)
def test_product_is_associative_and_commutative(a: Dim, b: Dim, c: Dim) -> None:
    assert (a * b) * c == a * (b * c)
    assert a * b == b * a
    assert a * DIMENSIONLESS == a


@given(dims, dims)
def test_division_is_the_inverse_of_product(a: Dim, b: Dim) -> None:
    assert a / a == DIMENSIONLESS
    assert (a * b) / b == a
    assert a * (DIMENSIONLESS / a) == DIMENSIONLESS
    assert a / b == a * b ** -1


@given(dims, dims, powers, powers)
def test_power_laws(a: Dim, b: Dim, k: Fraction, j: Fraction) -> None:
    assert (a**k) ** j == a ** (k * j)
    assert a**k * a**j == a ** (k + j)
    assert (a * b) ** k == a**k * b**k
    assert a**0 == DIMENSIONLESS
    assert a**1 == a


@given(dims)
def test_format_dim_parses_back(d: Dim) -> None:
    """format_dim writes a unit expression the grammar reads back to the same dimension."""
    decl = parse_module(f"param p: {format_dim(d)} = ??;").decls[0]
    assert isinstance(decl, ast.ParamDecl)
    tmpl, diags = template_of(decl.unit, allow_vars=False)
    assert diags == [] and tmpl is not None
    assert tmpl.fixed == d and tmpl.vars == ()


@given(st.builds(Dim.of, *[st.integers(-3, 3)] * 4))
def test_literal_unit_text_reads_back(d: Dim) -> None:
    text = literal_unit(d)
    if text is None:
        assert d == DIMENSIONLESS
        return
    unit, diag = unit_from_text(text, NOWHERE)
    assert diag is None and unit is not None
    assert unit.dim == d and unit.scale == 1


@given(st.sampled_from(sorted(UNIT_SYMBOLS)), st.sampled_from(sorted(UNIT_SYMBOLS)), st.integers(-3, 3))
def test_unit_scales_compose(a: str, b: str, k: int) -> None:
    ua, ub = UNIT_SYMBOLS[a], UNIT_SYMBOLS[b]
    assert (ua * ub).scale == ua.scale * ub.scale
    assert (ua / ub).dim == ua.dim / ub.dim
    assert (ua**k) == Unit(ua.dim**k, ua.scale**k)
    text_unit, diag = unit_from_text(f"{a}*{b}^{k}" if k else f"{a}/{b}", NOWHERE)
    assert diag is None and text_unit is not None
    assert text_unit == (ua * ub**k if k else ua / ub)
