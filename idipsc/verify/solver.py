"""One z3 call with a deterministic work budget, and the doubles of a model."""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from fractions import Fraction
from typing import Literal

import z3

from idipsc.synth.maxsmt import RLIMIT_PER_SECOND

Verdict = Literal["sat", "unsat", "unknown"]


@dataclass(frozen=True)
class Answer:
    verdict: Verdict
    model: z3.ModelRef | None
    reason: str | None  # z3's reason for "unknown"
    seconds: float


# The work budget per second: z3 counts its resources (rlimit) about ten times more slowly in nonlinear
# real arithmetic (nlsat, which most of verify's queries go to: 135k to 165k units per second measured on
# this project's machines) than in the SMT core that synth/maxsmt.py's RLIMIT_PER_SECOND was measured on.
RLIMIT_PER_SECOND_NRA = RLIMIT_PER_SECOND // 10
# The wall clock only stops a call that does not count its work (a hard root isolation): far behind.
_WALL_FACTOR = 10


def solve(formula: z3.BoolRef, facts: list[z3.BoolRef], *, budget_s: float) -> Answer:
    """Is `formula` satisfiable together with `facts`? The budget is z3's resource count (`rlimit`), so that
    the answer does not depend on the machine's load; the wall clock only stops a runaway call."""
    t0 = time.perf_counter()
    s = z3.Solver()
    s.set("rlimit", max(1, int(budget_s * RLIMIT_PER_SECOND_NRA)))
    s.set("timeout", max(1, int(budget_s * 1000 * _WALL_FACTOR)))
    s.set("random_seed", 0)
    s.add(*facts)
    s.add(formula)
    try:
        result = s.check()
    except z3.Z3Exception as exc:  # e.g. z3 running out of memory: no answer, said as one
        return Answer("unknown", None, str(exc), time.perf_counter() - t0)
    seconds = time.perf_counter() - t0
    if result == z3.sat:
        return Answer("sat", s.model(), None, seconds)
    if result == z3.unsat:
        return Answer("unsat", None, None, seconds)
    return Answer("unknown", None, s.reason_unknown(), seconds)


def to_double(val: z3.ExprRef) -> float:
    """The double nearest a model's real (rationals round once; algebraic numbers, from square roots, are
    approximated to 40 digits first), kept within the doubles' range."""
    if z3.is_rational_value(val):
        f = Fraction(val.numerator_as_long(), val.denominator_as_long())
    elif z3.is_algebraic_value(val):
        f = val.approx(40).as_fraction()
    else:
        return 0.0
    big = Fraction(sys.float_info.max)
    f = max(-big, min(big, f))
    x = float(f)
    return x if math.isfinite(x) else math.copysign(sys.float_info.max, x)


__all__ = ["RLIMIT_PER_SECOND_NRA", "Answer", "Verdict", "solve", "to_double"]
