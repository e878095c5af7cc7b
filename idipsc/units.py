"""Physical dimensions (rational exponent vectors over L, T, M, A) and unit symbols with SI scales."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from fractions import Fraction

BASES = ("L", "T", "M", "A")

# Literals are exact rationals until they are rounded once to a double, so their size must be bounded before
# any big number is built: `1e99999999` would otherwise be a hundred-million-digit integer, and int() refuses
# a string of more than 4,300 digits. A double holds 17 significant digits and 767 decide its rounding in
# the worst case; more than MAX_DIGITS is a `bad-number`.
MAX_DIGITS = 1000
# Decimal magnitudes past which a value is surely infinite or surely zero as a double (the largest finite
# double is about 1.8e308, the smallest positive about 4.9e-324), whatever its digits.
_OVER, _UNDER = 310, -330
# Numerators and denominators of exponents (`x ^ k`, `m^(1/2)`, and so of every dimension) stay below this:
# dimensions are printed, and a tower of powers would otherwise grow their exponents without bound.
EXPONENT_LIMIT = 10**9

_DECIMAL = re.compile(r"(\d*)(?:\.(\d*))?(?:[eE]([+-]?\d+))?")


def decimal_digits(text: str) -> tuple[str, int]:
    """A number literal as its significant digits and a power of ten, `1.50e3` → ("15", 2); zero is ("", 0).

    Builds no big integer: an exponent of more than 9 digits is clamped to ±10^10, which is past any
    double's range either way.
    """
    m = _DECIMAL.fullmatch(text)
    if m is None:
        raise ValueError(f"not a number literal: {text!r}")
    whole, frac, exp = m.group(1), m.group(2) or "", m.group(3) or "0"
    digits = (whole + frac).lstrip("0")
    if not digits:
        return "", 0
    sign, body = (-1 if exp[0] == "-" else 1), exp.lstrip("+-").lstrip("0") or "0"
    power = sign * (10**10 if len(body) > 9 else int(body)) - len(frac)
    significant = digits.rstrip("0")
    return significant, power + len(digits) - len(significant)


def exact_decimal(text: str, limit: int = EXPONENT_LIMIT) -> Fraction | None:
    """The exact value of a literal, or None if its numerator or denominator would reach `limit`."""
    digits, power = decimal_digits(text)
    if not digits:
        return Fraction(0)
    width = len(str(limit))
    if len(digits) > width or abs(power) > width:  # a bound cheaper than building the numbers
        return None
    value = Fraction(int(digits)) * Fraction(10) ** power
    return value if bounded(value, limit) else None


def bounded(k: Fraction | int, limit: int = EXPONENT_LIMIT) -> bool:
    """Whether numerator and denominator are below `limit` (checked for every node: no Fraction is made)."""
    if isinstance(k, int):
        return -limit < k < limit
    return -limit < k.numerator < limit and k.denominator < limit


def log10_of(q: Fraction) -> float:
    """log10 of a positive rational, however large its numerator and denominator (floats would overflow)."""
    return math.log10(q.numerator) - math.log10(q.denominator)


def si_value(text: str, scale: Fraction) -> float | None:
    """A literal `text` in a unit of SI scale `scale`, rounded once to the nearest double; None if it is
    beyond the largest double. Raises ValueError for more than MAX_DIGITS significant digits."""
    digits, power = decimal_digits(text)
    if not digits:
        return 0.0
    if len(digits) > MAX_DIGITS:
        raise ValueError(f"{len(digits)} significant digits")
    magnitude = power + len(digits) + log10_of(scale)  # within 1 of log10 of the value
    if magnitude > _OVER:
        return None
    if magnitude < _UNDER:
        return 0.0
    try:
        return float(Fraction(int(digits)) * Fraction(10) ** power * scale)
    except OverflowError:
        return None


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

    def within_limits(self) -> bool:
        """Whether every exponent has numerator and denominator below EXPONENT_LIMIT."""
        return bounded(self.L) and bounded(self.T) and bounded(self.M) and bounded(self.A)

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
