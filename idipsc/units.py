"""Physical dimensions (rational exponent vectors over L, T, M, A) and unit symbols with SI scales."""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

BASES = ("L", "T", "M", "A")


# An exponent: an int in the common case, a Fraction only where a root made one (`sqrt` of m is m^(1/2)).
# Keeping ints where possible makes dimension arithmetic cheap; an int and the equal Fraction compare and
# hash alike, so the two forms never make two equal dimensions differ.
Exponent = int | Fraction


def _exp(x: Exponent) -> Exponent:
    if isinstance(x, Fraction) and x.denominator == 1:
        return x.numerator
    return x


@dataclass(frozen=True, slots=True)
class Dim:
    """A dimension: exponents of length, time, mass and plane angle. `Dim()` is dimensionless."""

    L: Exponent = 0
    T: Exponent = 0
    M: Exponent = 0
    A: Exponent = 0

    @staticmethod
    def of(L: Exponent = 0, T: Exponent = 0, M: Exponent = 0, A: Exponent = 0) -> Dim:
        return Dim(_exp(Fraction(L)), _exp(Fraction(T)), _exp(Fraction(M)), _exp(Fraction(A)))

    def exponents(self) -> tuple[Exponent, Exponent, Exponent, Exponent]:
        return (self.L, self.T, self.M, self.A)

    def __mul__(self, other: Dim) -> Dim:
        return Dim(_exp(self.L + other.L), _exp(self.T + other.T), _exp(self.M + other.M), _exp(self.A + other.A))

    def __truediv__(self, other: Dim) -> Dim:
        return Dim(_exp(self.L - other.L), _exp(self.T - other.T), _exp(self.M - other.M), _exp(self.A - other.A))

    def __pow__(self, k: Exponent) -> Dim:
        if isinstance(k, int) or k.denominator == 1:
            n = int(k)
            return Dim(self.L * n, self.T * n, self.M * n, self.A * n)
        return Dim(_exp(self.L * k), _exp(self.T * k), _exp(self.M * k), _exp(self.A * k))

    @property
    def dimensionless(self) -> bool:
        return self == DIMENSIONLESS

    def __str__(self) -> str:
        return format_dim(self)


DIMENSIONLESS = Dim()
LENGTH = Dim.of(L=1)
TIME = Dim.of(T=1)
MASS = Dim.of(M=1)
ANGLE = Dim.of(A=1)

# The SI symbol that names each base dimension when a dimension is printed as a unit.
_BASE_SYMBOL = {"L": "m", "T": "s", "M": "kg", "A": "rad"}


def _power(symbol: str, k: Exponent) -> str:
    if k == 1:
        return symbol
    if isinstance(k, int) or k.denominator == 1:
        return f"{symbol}^{int(k)}"
    return f"{symbol}^({k.numerator}/{k.denominator})"


def format_dim(dim: Dim) -> str:
    """The SI unit of a dimension, as `.asp` source would write it: `m/s^2`, `1/s`, `1`."""
    num: list[str] = []
    den: list[str] = []
    for base, k in zip(BASES, dim.exponents(), strict=True):
        if k > 0:
            num.append(_power(_BASE_SYMBOL[base], k))
        elif k < 0:
            den.append(_power(_BASE_SYMBOL[base], -k))
    top = "*".join(num) if num else "1"
    if not den:
        return top
    return top + "/" + "/".join(den)


@dataclass(frozen=True, slots=True)
class Unit:
    """A unit: its dimension and the factor that converts a value in this unit to SI base units."""

    dim: Dim
    scale: Fraction  # exact where the unit is exact (cm = 1/100), so literal conversion rounds only once

    def __mul__(self, other: Unit) -> Unit:
        return Unit(self.dim * other.dim, self.scale * other.scale)

    def __truediv__(self, other: Unit) -> Unit:
        return Unit(self.dim / other.dim, self.scale / other.scale)

    def __pow__(self, k: int) -> Unit:
        return Unit(self.dim**k, self.scale**k)

    def to_si(self, value: Fraction) -> float:
        """A value in this unit, in SI base units, rounded once to the nearest double."""
        return float(value * self.scale)


ONE = Unit(DIMENSIONLESS, Fraction(1))

UNIT_SYMBOLS: dict[str, Unit] = {
    "m": Unit(LENGTH, Fraction(1)),
    "cm": Unit(LENGTH, Fraction(1, 100)),
    "mm": Unit(LENGTH, Fraction(1, 1000)),
    "km": Unit(LENGTH, Fraction(1000)),
    "s": Unit(TIME, Fraction(1)),
    "ms": Unit(TIME, Fraction(1, 1000)),
    "min": Unit(TIME, Fraction(60)),
    "h": Unit(TIME, Fraction(3600)),
    "kg": Unit(MASS, Fraction(1)),
    "g": Unit(MASS, Fraction(1, 1000)),
    "rad": Unit(ANGLE, Fraction(1)),
    # π is irrational: the scale is the double nearest π, divided exactly, so `180 deg` is exactly math.pi.
    "deg": Unit(ANGLE, Fraction(math.pi) / 180),
    "N": Unit(MASS * LENGTH / TIME**2, Fraction(1)),
    "Hz": Unit(DIMENSIONLESS / TIME, Fraction(1)),
}


def lookup_unit(symbol: str) -> Unit | None:
    """The unit a symbol names, or None if the symbol is not a known unit."""
    return UNIT_SYMBOLS.get(symbol)
