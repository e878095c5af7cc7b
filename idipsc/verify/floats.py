"""IEEE doubles as z3 sees them: each value finite (a real), +inf, -inf or NaN, and every operation of
idipsc/prims.py on such values, with its rounding either ignored or bounded.

Two models share this code (docs/VERIFY.md):

- the **ideal** model computes in exact real arithmetic. It is not sound (a double rounds), and is only
  used to find counterexamples with plain values, which are then replayed on the interpreter;
- the **sound** model gives each rounded result a fresh real `r` that z3 may choose anywhere the IEEE
  rounding of the exact result `z` could land: |r − z| ≤ 2^-53·|z| (+ 2^-1074 where the operation can
  underflow), with r's sign that of z (or 0), and monotone (if z ≥ d for a double d, then r ≥ d). Every
  state the interpreter can meet satisfies these, so "no state of the sound model violates" is a proof.

Overflow, infinities and NaN are exact in both (but in the ideal model's `plain` form, which keeps every
value finite): an exact result of magnitude ≥ 2^1024 − 2^970 rounds to ±∞ (round to nearest, ties to even),
and ∞ and NaN propagate as IEEE says. The sign of a zero is not tracked: where it decides something
(`x / -0.0`), the sign of the infinity is left free. Any operation may also be left a free value (any
double, infinity or NaN), which only admits more states: prove.py starts with coarse models of that kind.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import z3

U = Fraction(1, 2**53)  # unit roundoff of round-to-nearest doubles
ETA = Fraction(1, 2**1074)  # absolute error an underflowing product or quotient may add (half of it, really)
MAX_DOUBLE = Fraction(sys.float_info.max)
OVERFLOW = Fraction(2**1024 - 2**970)  # an exact result at least this large rounds to infinity
ZERO = z3.RealVal(0)


def conj(*xs: z3.BoolRef) -> z3.BoolRef:
    """And, with true parts dropped and a false part deciding, so formulas of finite inputs stay small."""
    parts = []
    for x in xs:
        if z3.is_false(x):
            return z3.BoolVal(False)
        if not z3.is_true(x):
            parts.append(x)
    return z3.BoolVal(True) if not parts else parts[0] if len(parts) == 1 else z3.And(*parts)


def disj(*xs: z3.BoolRef) -> z3.BoolRef:
    parts = []
    for x in xs:
        if z3.is_true(x):
            return z3.BoolVal(True)
        if not z3.is_false(x):
            parts.append(x)
    return z3.BoolVal(False) if not parts else parts[0] if len(parts) == 1 else z3.Or(*parts)


def neg(x: z3.BoolRef) -> z3.BoolRef:
    if z3.is_true(x):
        return z3.BoolVal(False)
    if z3.is_false(x):
        return z3.BoolVal(True)
    return z3.Not(x)


def implies(a: z3.BoolRef, b: z3.BoolRef) -> z3.BoolRef:
    return disj(neg(a), b)


@dataclass(frozen=True)
class F:
    """A double: exactly one of `fin`, `pinf`, `ninf`, `nan` holds; `v` is its value when finite.

    `exact` is the unrounded result of the operation that made it (sound model only), for the monotone
    facts that comparisons add; `nonneg` says the value is never negative (a square, a norm).
    """

    fin: z3.BoolRef
    pinf: z3.BoolRef
    ninf: z3.BoolRef
    nan: z3.BoolRef
    v: z3.ArithRef
    exact: z3.ArithRef | None = None
    nonneg: bool = False

    @property
    def inf(self) -> z3.BoolRef:
        return disj(self.pinf, self.ninf)

    @property
    def is_zero(self) -> z3.BoolRef:
        return conj(self.fin, self.v == 0)

    @property
    def positive(self) -> z3.BoolRef:
        return disj(self.pinf, conj(self.fin, self.v > 0))

    @property
    def negative(self) -> z3.BoolRef:
        return disj(self.ninf, conj(self.fin, self.v < 0))


_T, _F = z3.BoolVal(True), z3.BoolVal(False)


@dataclass(frozen=True)
class Left:
    """An operation left as a free value: which nonlinear one it is (-1 for a linear one), and its terms."""

    index: int
    op: str  # "add", "mul", "div" or "sqrt"
    operands: tuple[F, ...]
    result: F


def finite(v: z3.ArithRef, *, nonneg: bool = False) -> F:
    return F(_T, _F, _F, _F, v, None, nonneg)


class Floats:
    """Builds values and operations, collecting the facts that define the fresh variables it makes."""

    def __init__(self, sound: bool, prefix: str = "", *, free_linear: bool = False,
                 exact_nonlinear: frozenset[int] | None = None, plain: bool = False) -> None:
        self.sound = sound
        # `plain` (ideal model only): every value finite, no division by zero, no square root of a negative,
        # which keeps the search for plain counterexamples a small nonlinear problem.
        self.plain = plain and not sound
        # Operations may be left as free values, which only admits more states (so proofs stay proofs):
        # the linear ones (+, -, * or / by a constant) when `free_linear`; the nonlinear ones (products,
        # quotients and square roots of non-constants, numbered in encoding order) but those numbered in
        # `exact_nonlinear` (None: none is left free).
        self.free_linear = free_linear
        self.exact_nonlinear = exact_nonlinear
        self.left_free: list[Left] = []
        self._nonlinear = 0
        self.facts: list[z3.BoolRef] = []
        self.uses: set[str] = set()  # what the model only bounds: "rounding", "zero sign"
        self.prefix = prefix
        self._count = 0

    def _fresh(self, what: str) -> str:
        self._count += 1
        return f"{self.prefix}!{what}{self._count}"

    def real(self, what: str) -> z3.ArithRef:
        return z3.Real(self._fresh(what))

    def boolean(self, what: str) -> z3.BoolRef:
        return z3.Bool(self._fresh(what))

    def fact(self, f: z3.BoolRef) -> None:
        if not z3.is_true(f):
            self.facts.append(f)

    # ------------------------------------------------------------------ leaves
    def const(self, x: float) -> F:
        if x != x:
            return F(_F, _F, _F, _T, ZERO)
        if x in (float("inf"), float("-inf")):
            return F(_F, z3.BoolVal(x > 0), z3.BoolVal(x < 0), _F, ZERO)
        return finite(z3.RealVal(Fraction(x)), nonneg=x >= 0)

    def input(self, name: str) -> F:
        """An input: any finite double (a real within the doubles' range; rounding it is the replay's job)."""
        v = z3.Real(name)
        self.fact(z3.And(v >= -MAX_DOUBLE, v <= MAX_DOUBLE))
        return finite(v)

    def free(self, what: str) -> F:
        """A value the encoding does not model: any double, infinity or NaN (facts may narrow it)."""
        fin, pinf, ninf = self.boolean(what + "_fin"), self.boolean(what + "_pinf"), self.boolean(what + "_ninf")
        self.fact(z3.AtMost(fin, pinf, ninf, 1))
        v = self.real(what)
        self.fact(z3.And(v >= -MAX_DOUBLE, v <= MAX_DOUBLE))
        return F(fin, pinf, ninf, z3.Not(z3.Or(fin, pinf, ninf)), v)

    def free_nonneg(self, what: str) -> F:
        """A free value that is never negative (a square, a square root): NaN, +inf or a number >= 0."""
        out = self.free(what)
        self.fact(z3.And(z3.Not(out.ninf), z3.Implies(out.fin, out.v >= 0)))
        return F(out.fin, out.pinf, out.ninf, out.nan, out.v, None, True)

    # ------------------------------------------------------------------ rounding
    def rounded(self, z: z3.ArithRef, fin: z3.BoolRef, *, eta: Fraction, nonneg: bool) -> z3.ArithRef:
        """The double an exact result `z` rounds to, where it is finite: z itself in the ideal model, a
        fresh real within the rounding error of z in the sound one."""
        if not self.sound:
            return z
        self.uses.add("rounding")
        r = self.real("r")
        size = z if nonneg else z3.If(z >= 0, z, -z)
        err = U * size + eta if eta else U * size
        self.fact(implies(fin, z3.And(r - z <= err, z - r <= err, z3.Implies(z >= 0, r >= 0),
                                      z3.Implies(z <= 0, r <= 0))))
        return r

    def monotone(self, a: F, d: F) -> None:
        """Rounding is monotone and leaves doubles alone: if a's exact result is ≥ (≤) the double d, so is
        a's value. Added for the operands of each operation and for the two sides of each comparison."""
        if not self.sound or a.exact is None:
            return
        z, r, dv = a.exact, a.v, d.v
        self.fact(implies(conj(a.fin, d.fin), z3.And(z3.Implies(z >= dv, r >= dv), z3.Implies(z <= dv, r <= dv))))

    def monotone_pair(self, a: F, b: F) -> None:
        """Two rounded results keep the order of their exact results (rounding is a monotone function)."""
        if not self.sound or a.exact is None or b.exact is None:
            return
        self.fact(implies(conj(a.fin, b.fin), z3.And(z3.Implies(a.exact <= b.exact, a.v <= b.v),
                                                     z3.Implies(a.exact >= b.exact, a.v >= b.v))))

    def _made(self, fin: z3.BoolRef, pinf: z3.BoolRef, ninf: z3.BoolRef, nan: z3.BoolRef, z: z3.ArithRef,
              eta: Fraction, nonneg: bool, operands: Sequence[F]) -> F:
        r = self.rounded(z, fin, eta=eta, nonneg=nonneg)
        out = F(fin, pinf, ninf, nan, r, z if self.sound else None, nonneg)
        for x in operands:
            self.monotone(out, x)
        return out

    # ------------------------------------------------------------------ operations
    def negate(self, a: F) -> F:
        exact = None if a.exact is None else -a.exact
        return F(a.fin, a.ninf, a.pinf, a.nan, -a.v, exact, False)

    def _constant(self, a: F) -> bool:
        return bool(z3.is_true(a.fin) and z3.is_rational_value(a.v))

    def _left_free(self, linear: bool, op: str, operands: tuple[F, ...], nonneg: bool = False) -> F | None:
        """A free value for this operation, if it is one to leave free (see __init__); else None."""
        if linear:
            if not self.free_linear:
                return None
            index = -1
        else:
            index = self._nonlinear
            self._nonlinear += 1
            if self.exact_nonlinear is None or index in self.exact_nonlinear:
                return None
        out = self.free_nonneg(op) if nonneg else self.free(op)
        self.left_free.append(Left(index, op, operands, out))
        return out

    def add(self, a: F, b: F) -> F:
        if (free := self._left_free(True, "add", (a, b))) is not None:
            return free
        if self.plain and z3.is_true(conj(a.fin, b.fin)):
            return finite(a.v + b.v, nonneg=a.nonneg and b.nonneg)
        z = a.v + b.v
        both = conj(a.fin, b.fin)
        nan = disj(a.nan, b.nan, conj(a.pinf, b.ninf), conj(a.ninf, b.pinf))
        pinf = disj(conj(a.pinf, neg(b.nan), neg(b.ninf)), conj(b.pinf, neg(a.nan), neg(a.ninf)),
                    conj(both, z >= OVERFLOW))
        ninf = disj(conj(a.ninf, neg(b.nan), neg(b.pinf)), conj(b.ninf, neg(a.nan), neg(a.pinf)),
                    conj(both, z <= -OVERFLOW))
        fin = conj(both, z < OVERFLOW, z > -OVERFLOW)
        # A sum of doubles that lands among the subnormals is exact: no absolute error term.
        return self._made(fin, pinf, ninf, nan, z, Fraction(0), a.nonneg and b.nonneg, (a, b))

    def sub(self, a: F, b: F) -> F:
        return self.add(a, self.negate(b))

    def mul(self, a: F, b: F, *, square: bool = False) -> F:
        linear = self._constant(a) or self._constant(b)
        if (free := self._left_free(linear, "mul", (a, b), square)) is not None:
            return free
        if self.plain and z3.is_true(conj(a.fin, b.fin)):
            return finite(a.v * b.v, nonneg=square or (a.nonneg and b.nonneg))
        z = a.v * b.v
        both = conj(a.fin, b.fin)
        nan = disj(a.nan, b.nan, conj(a.inf, b.is_zero), conj(a.is_zero, b.inf))
        inf_case = conj(disj(a.inf, b.inf), neg(nan))
        same = disj(conj(a.positive, b.positive), conj(a.negative, b.negative))
        differ = disj(conj(a.positive, b.negative), conj(a.negative, b.positive))
        pinf = disj(conj(inf_case, same), conj(both, z >= OVERFLOW))
        ninf = disj(conj(inf_case, differ), conj(both, z <= -OVERFLOW))
        fin = conj(both, z < OVERFLOW, z > -OVERFLOW)
        nonneg = square or (a.nonneg and b.nonneg)
        return self._made(fin, pinf, ninf, nan, z, ETA, nonneg, (a, b))

    def div(self, a: F, b: F) -> F:
        if (free := self._left_free(self._constant(b), "div", (a, b))) is not None:
            return free
        if self.plain and z3.is_true(conj(a.fin, b.fin)):
            if self._constant(b) and b.v.as_fraction() != 0:
                return finite(a.v / b.v)
            q = self.real("q")
            self.fact(z3.And(b.v != 0, q * b.v == a.v))
            return finite(q)
        both = conj(a.fin, b.fin)
        nonzero = conj(both, b.v != 0)
        if z3.is_rational_value(b.v) and b.v.as_fraction() != 0:
            q = a.v / b.v  # a constant divisor keeps the arithmetic linear
        else:
            q = self.real("q")
            self.fact(implies(nonzero, q * b.v == a.v))
        nan = disj(a.nan, b.nan, conj(a.inf, b.inf), conj(a.is_zero, b.is_zero))
        signed = conj(a.inf, b.fin, neg(b.is_zero))  # ±inf / a nonzero number
        unsigned = disj(conj(a.inf, b.is_zero), conj(a.fin, neg(a.is_zero), b.is_zero))  # sign of the zero
        sign = self.boolean("sign")
        if not z3.is_false(unsigned):
            self.uses.add("zero sign")
        same = disj(conj(a.positive, b.positive), conj(a.negative, b.negative))
        pinf = disj(conj(signed, same), conj(unsigned, sign), conj(nonzero, q >= OVERFLOW))
        ninf = disj(conj(signed, neg(same)), conj(unsigned, neg(sign)), conj(nonzero, q <= -OVERFLOW))
        fin_q = conj(nonzero, q < OVERFLOW, q > -OVERFLOW)
        to_zero = conj(a.fin, b.inf)  # a finite number over an infinity is a zero
        r = self.rounded(q, fin_q, eta=ETA, nonneg=False)
        if z3.is_false(to_zero):
            out = F(fin_q, pinf, ninf, nan, r, q if self.sound else None)
        else:
            out = F(disj(fin_q, to_zero), pinf, ninf, nan, z3.If(to_zero, ZERO, r),
                    z3.If(to_zero, ZERO, q) if self.sound else None)
        for x in (a, b):
            self.monotone(out, x)
        return out

    def sqrt(self, a: F) -> F:
        if (free := self._left_free(False, "sqrt", (a,), True)) is not None:
            return free
        if self.plain and z3.is_true(a.fin):
            s = self.real("sqrt")
            self.fact(z3.And(a.v >= 0, s >= 0, s * s == a.v))
            return finite(s, nonneg=True)
        fin = conj(a.fin, a.v >= 0)
        nan = disj(a.nan, a.ninf, conj(a.fin, a.v < 0))
        s = self.real("sqrt")
        self.fact(implies(fin, z3.And(s >= 0, s * s == a.v)))
        return self._made(fin, a.pinf, _F, nan, s, Fraction(0), True, (a,))

    def abs(self, a: F) -> F:
        exact = None if a.exact is None else z3.If(a.exact >= 0, a.exact, -a.exact)
        return F(a.fin, a.inf, _F, a.nan, z3.If(a.v >= 0, a.v, -a.v), exact, True)

    def select(self, c: z3.BoolRef, a: F, b: F) -> F:
        def pick(x: z3.ExprRef, y: z3.ExprRef) -> z3.ExprRef:
            return x if x.eq(y) else z3.If(c, x, y)

        exact = None
        if a.exact is not None or b.exact is not None:
            exact = pick(a.v if a.exact is None else a.exact, b.v if b.exact is None else b.exact)
        return F(pick(a.fin, b.fin), pick(a.pinf, b.pinf), pick(a.ninf, b.ninf), pick(a.nan, b.nan),
                 pick(a.v, b.v), exact, a.nonneg and b.nonneg)

    # ------------------------------------------------------------------ comparisons (IEEE: NaN compares false)
    def less(self, a: F, b: F, *, strict: bool) -> z3.BoolRef:
        self._order_facts(a, b)
        finite_part = conj(a.fin, b.fin, a.v < b.v if strict else a.v <= b.v)
        if strict:
            inf_part = disj(conj(a.ninf, neg(b.ninf), neg(b.nan)), conj(b.pinf, neg(a.pinf), neg(a.nan)))
        else:
            inf_part = disj(conj(a.ninf, neg(b.nan)), conj(b.pinf, neg(a.nan)))
        return disj(finite_part, inf_part)

    def equal(self, a: F, b: F) -> z3.BoolRef:
        self._order_facts(a, b)
        return disj(conj(a.fin, b.fin, a.v == b.v), conj(a.pinf, b.pinf), conj(a.ninf, b.ninf))

    def _order_facts(self, a: F, b: F) -> None:
        self.monotone(a, b)
        self.monotone(b, a)
        self.monotone_pair(a, b)

    # ------------------------------------------------------------------ primitives without an exact encoding
    def sin_cos(self, a: F, what: str) -> F:
        """libm's sin or cos: within [-1, 1] for a finite argument, NaN for ∞ and NaN; sin(0) = 0, cos(0) = 1."""
        out = self.free(what)
        at_zero = ZERO if what == "sin" else z3.RealVal(1)
        self.fact(z3.And(z3.Implies(a.fin, z3.And(out.fin, out.v >= -1, out.v <= 1)),
                         z3.Implies(z3.Not(a.fin), out.nan),
                         z3.Implies(a.is_zero, out.v == at_zero)))
        return out

    def atan2(self, y: F, x: F) -> F:
        """libm's atan2 (the prelude's `angle`): NaN exactly when an argument is, else within ±π (the double
        π and a little more), not of the opposite sign to y (atan2(5e-324, inf) is 0.0), and 0 for y = 0
        ahead (x > 0)."""
        out = self.free("atan2")
        bound = Fraction(31415926535897936, 10**16)  # above math.pi
        self.fact(z3.And(out.nan == z3.Or(x.nan, y.nan),
                         z3.Implies(z3.Not(out.nan), z3.And(out.fin, out.v >= -bound, out.v <= bound)),
                         z3.Implies(z3.And(out.fin, y.positive), out.v >= 0),
                         z3.Implies(z3.And(out.fin, y.negative), out.v <= 0),
                         z3.Implies(z3.And(y.is_zero, x.positive), z3.And(out.fin, out.v == 0))))
        return out

    def wrap(self, d: F) -> F:
        """prims.wrap_angle: NaN for a non-finite d; for |d| ≤ 10^6 finite and within ±π (and a little:
        a quotient rounded onto an integer puts it just past π), and d itself when |d| ≤ 3.14159 (then
        ceil((d − π) / 2π) is 0 and nothing rounds). Beyond 10^6 it is not bounded: 2π·ceil(…) rounds so
        far off that wrap(8.3e307) is about 1e292."""
        out = self.free("wrap")
        bound = Fraction(31416, 10**4)
        inside = Fraction(314159, 10**5)
        moderate = z3.And(d.fin, d.v <= 10**6, d.v >= -(10**6))
        self.fact(z3.And(z3.Implies(z3.Not(d.fin), out.nan),
                         z3.Implies(moderate, z3.And(out.fin, out.v >= -bound, out.v <= bound)),
                         z3.Implies(z3.And(d.fin, d.v <= inside, d.v >= -inside), z3.And(out.fin, out.v == d.v))))
        return out

    def power(self, a: F, k: Fraction) -> F:
        """`x ^ k` is libm's pow, which is not correctly rounded: only pow(x, 0) = 1 (C99 Annex F, even for
        NaN) is exact; otherwise NaN stays NaN, and the sound model knows nothing more. The ideal model
        computes small integer powers, 1/x and square roots, to find counterexamples."""
        if k == 0:
            return self.const(1.0)
        if not self.sound:
            if k.denominator == 1 and 1 <= k <= 4:
                out = a
                for _ in range(int(k) - 1):
                    out = self.mul(out, a)
                return out
            if k == -1:
                return self.div(self.const(1.0), a)
            if k == Fraction(1, 2):
                return self.sqrt(a)
        out = self.free("pow")
        # C99 Annex F: NaN stays NaN (k is not 0 here); a negative finite base with a fractional exponent
        # gives NaN. And the sign any libm gives: a positive base (or an even power) is never negative.
        self.fact(z3.Implies(a.nan, out.nan))
        if k.denominator != 1:
            self.fact(z3.Implies(conj(a.fin, a.v < 0), out.nan))
        if k.denominator == 1 and k.numerator % 2 == 0:
            self.fact(z3.Implies(z3.Not(a.nan), z3.And(z3.Not(out.nan), z3.Not(out.ninf),
                                                       z3.Implies(out.fin, out.v >= 0))))
        self.fact(z3.Implies(a.positive, z3.And(z3.Not(out.nan), z3.Not(out.ninf), z3.Implies(out.fin, out.v >= 0))))
        return out


__all__ = ["ETA", "MAX_DOUBLE", "OVERFLOW", "F", "Floats", "Left", "U", "conj", "disj", "finite", "implies", "neg"]
