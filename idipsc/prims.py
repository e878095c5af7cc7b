"""The reference meaning of every primitive and operator, on Python floats with IEEE semantics.

Python raises where IEEE arithmetic gives inf or NaN (x / 0, sqrt(-1), pow overflow); these helpers give
the IEEE answer instead, so the interpreter agrees with the emitted C and with numpy. The emitted Python
copies this module's helpers verbatim (backend/python.py), so there is one definition to keep right.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from fractions import Fraction

Vec = tuple[float, float]
TWO_PI = 2.0 * math.pi


def ieee_div(a: float, b: float) -> float:
    if b == 0.0:
        if a == 0.0 or a != a:
            return math.nan
        return math.copysign(math.inf, a) * math.copysign(1.0, b)
    return a / b


def ieee_sqrt(x: float) -> float:
    return math.sqrt(x) if x >= 0.0 else (x if x != x else math.nan)


def ieee_pow(x: float, k: float) -> float:
    try:
        return math.pow(x, k)
    except ValueError:
        if x == 0.0 and k < 0.0:  # pole: C gives ±inf, the sign kept only for odd integer powers
            odd = float(k).is_integer() and int(k) % 2 == 1
            return math.copysign(math.inf, x) if odd else math.inf
        return math.nan
    except OverflowError:
        odd = float(k).is_integer() and int(k) % 2 == 1
        return math.copysign(math.inf, x) if odd else math.inf


def ieee_sin(x: float) -> float:
    return math.sin(x) if math.isfinite(x) else math.nan


def ieee_cos(x: float) -> float:
    return math.cos(x) if math.isfinite(x) else math.nan


def wrap_angle(d: float) -> float:
    """d wrapped to (-pi, pi]: d - 2pi * ceil((d - pi) / 2pi), the same operations in every backend."""
    if not math.isfinite(d):
        return math.nan
    return d - TWO_PI * float(math.ceil((d - math.pi) / TWO_PI))


def p_min(a: float, b: float) -> float:
    return a if a <= b else b


def p_max(a: float, b: float) -> float:
    return a if a >= b else b


def p_norm(v: Vec) -> float:
    return ieee_sqrt(v[0] * v[0] + v[1] * v[1])


def p_dist(a: Vec, b: Vec) -> float:
    dx = a[0] - b[0]
    dy = a[1] - b[1]
    return ieee_sqrt(dx * dx + dy * dy)


def p_dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1]


def p_cross(a: Vec, b: Vec) -> float:
    return a[0] * b[1] - a[1] * b[0]


def p_angle(v: Vec) -> float:
    return math.atan2(v[1], v[0])


def p_angle_diff(a: float, b: float) -> float:
    return wrap_angle(a - b)


def p_sq(x: float) -> float:
    return x * x


def p_abs(x: float) -> float:
    return math.fabs(x)


# name → the scalar function; every extern fn of the prelude must be here (dims reports `bad-extern`).
PRIMS: dict[str, Callable[..., float]] = {
    "abs": p_abs,
    "sq": p_sq,
    "sqrt": ieee_sqrt,
    "min": p_min,
    "max": p_max,
    "norm": p_norm,
    "dot": p_dot,
    "cross": p_cross,
    "dist": p_dist,
    "angle": p_angle,
    "angle_diff": p_angle_diff,
    "sin": ieee_sin,
    "cos": ieee_cos,
}


def exponent_value(k: Fraction) -> float:
    """The float exponent every backend passes to pow for `x ^ k`."""
    return float(k)
