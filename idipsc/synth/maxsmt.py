"""The z3 boundary for SRTR: weighted MaxSMT over linear atoms, then the least relative parameter change."""

from __future__ import annotations

import time
from dataclasses import dataclass
from fractions import Fraction
from typing import Literal

import z3

CmpOp = Literal["<", "<=", ">", ">=", "==", "!="]
Status = Literal["optimal", "timeout", "unknown"]


@dataclass(frozen=True, slots=True)
class Atom:
    """`Σ coef·θ + const  op  0`; `margin` replaces strictness (`> 0` is solved as `>= margin`)."""

    coefs: tuple[tuple[str, float], ...]
    const: float
    op: CmpOp
    margin: float


@dataclass(frozen=True, slots=True)
class Lit:
    value: bool


@dataclass(frozen=True, slots=True)
class Not:
    operand: Formula


@dataclass(frozen=True, slots=True)
class And:
    parts: tuple[Formula, ...]


@dataclass(frozen=True, slots=True)
class Or:
    parts: tuple[Formula, ...]


Formula = Atom | Lit | Not | And | Or


@dataclass(frozen=True, slots=True)
class Var:
    """A parameter: its starting value and the scale its change is measured in (|θ − start| / scale)."""

    name: str
    start: float
    scale: float


@dataclass(frozen=True, slots=True)
class Soft:
    formula: Formula
    weight: float


@dataclass(frozen=True, slots=True)
class Problem:
    variables: tuple[Var, ...]
    soft: tuple[Soft, ...]


@dataclass(frozen=True, slots=True)
class Solution:
    """The solver's answer; `status` "timeout" means `values` is the best model z3 had (or the start)."""

    values: dict[str, float]
    status: Status
    seconds: float


# z3's weights are decimal strings; example weights are scaled to integers so sums stay exact.
_WEIGHT_SCALE = 1_000_000

# Variable names in the SMT-LIB text: `|…|` quoting admits any parameter name.
_NEG = {"<": ">=", "<=": ">", ">": "<=", ">=": "<", "==": "!=", "!=": "=="}


def _num(x: float) -> str:
    """An exact SMT-LIB real for a double: `(/ p q)`, negated with `(- …)`."""
    f = Fraction(x)
    body = f"{abs(f.numerator)}.0" if f.denominator == 1 else f"(/ {abs(f.numerator)}.0 {f.denominator}.0)"
    return f"(- {body})" if f < 0 else body


def _atom(a: Atom, negate: bool) -> str:
    terms = [f"(* {_num(c)} |t_{name}|)" for name, c in a.coefs]
    lhs = f"(+ {' '.join(terms)} {_num(a.const)})"
    m = _num(a.margin)
    op = _NEG[a.op] if negate else a.op
    # Margins instead of strict inequalities: z3 reports the optimum of `x > c` as c plus an infinitesimal.
    match op:
        case ">":
            return f"(>= {lhs} {m})"
        case ">=":
            return f"(>= {lhs} 0.0)"
        case "<":
            return f"(<= {lhs} (- {m}))"
        case "<=":
            return f"(<= {lhs} 0.0)"
        case "==":
            return f"(= {lhs} 0.0)"
        case "!=":
            return f"(or (>= {lhs} {m}) (<= {lhs} (- {m})))"
    raise AssertionError(op)


def _encode(f: Formula, negate: bool = False) -> str:
    """SMT-LIB text in negation normal form, so every negated atom keeps its margin on the right side."""
    match f:
        case Atom():
            return _atom(f, negate)
        case Lit(value=v):
            return "true" if v != negate else "false"
        case Not(operand=x):
            return _encode(x, not negate)
        case And(parts=parts) | Or(parts=parts):
            conj = isinstance(f, And) != negate
            return f"({'and' if conj else 'or'} {' '.join(_encode(p, negate) for p in parts)})"
    raise AssertionError(f)


def smtlib(problem: Problem) -> str:
    """The whole problem as SMT-LIB with z3's optimization commands (one parse instead of many API calls)."""
    out = []
    for v in problem.variables:
        out.append(f"(declare-fun |t_{v.name}| () Real)")
        out.append(f"(declare-fun |d_{v.name}| () Real)")
        out.append(f"(assert (>= |d_{v.name}| (- |t_{v.name}| {_num(v.start)})))")
        out.append(f"(assert (>= |d_{v.name}| (- {_num(v.start)} |t_{v.name}|)))")
    for soft in problem.soft:
        w = max(1, round(soft.weight * _WEIGHT_SCALE))
        out.append(f"(assert-soft {_encode(soft.formula)} :weight {w} :id sat)")
    if problem.variables:
        change = " ".join(f"(* |d_{v.name}| {_num(1.0 / v.scale)})" for v in problem.variables)
        out.append(f"(minimize (+ {change} 0.0))")
    return "\n".join(out)


# A deterministic work budget (z3's resource counter) per second of --call-timeout: the wall clock
# then only guards against runaway calls, so an answer does not depend on the machine's load.
RLIMIT_PER_SECOND = 1_500_000  # about what z3 4.x counts per second on this project's 2-core machines

# Memory for all of z3 in a process (its global `memory_max_size`, MB), set when any solver module loads:
# within its work budget an Optimize call can grow by hundreds of MB a second, and an unbounded one took a
# door repair to 23 GB and the machine's memory with it. Past the cap z3 raises "out of memory", which
# every caller reads as the budget running out: the best answer so far, said to be out of time.
MEMORY_MAX_MB = 4096
z3.set_param("memory_max_size", MEMORY_MAX_MB)


def check(solver: z3.Optimize | z3.Solver) -> z3.CheckSatResult:
    """`solver.check()`, with z3 running out of memory (MEMORY_MAX_MB) answered as "unknown", like its
    work budget running out."""
    try:
        return solver.check()
    except z3.Z3Exception:
        return z3.unknown


def solve(problem: Problem, *, timeout_s: float | None = None, seed: int = 0) -> Solution:
    """Lexicographic optimum: most satisfied soft weight first, then least Σ|θ − start| / scale."""
    t0 = time.perf_counter()
    opt = z3.Optimize()
    opt.set(priority="lex")
    opt.set("maxsat_engine", "maxres")
    # Deterministic: a fixed seed and soft constraints in a fixed order give the same model every run.
    opt.set("random_seed", seed)
    if timeout_s is not None:
        opt.set("rlimit", max(1, int(timeout_s * RLIMIT_PER_SECOND)))
        opt.set("timeout", max(1, int(timeout_s * 3000)))  # 3x: the hard stop behind the budget
    opt.from_string(smtlib(problem))
    result = check(opt)
    # The hard constraints (|θ − start| bounds) are always satisfiable, so "unknown" means a limit stopped
    # z3 (it often gives no better reason): reported as a timeout, with the best model it had. Deciding
    # this by the reason alone, not by the time spent, keeps the answer independent of the machine's load.
    status: Status = "optimal" if result == z3.sat else ("timeout" if result == z3.unknown else "unknown")
    values = {v.name: v.start for v in problem.variables}
    if result == z3.sat or status == "timeout":
        try:
            model = opt.model()
        except z3.Z3Exception:
            model = None
        if model is not None:
            for v in problem.variables:
                val = model.eval(z3.Real(f"t_{v.name}"), model_completion=True)
                values[v.name] = _to_float(val, v.start)
    return Solution(values, status, time.perf_counter() - t0)


def _to_float(val: z3.ExprRef, default: float) -> float:
    if z3.is_rational_value(val):
        return float(Fraction(val.numerator_as_long(), val.denominator_as_long()))
    if z3.is_algebraic_value(val):
        return float(val.approx(20).as_fraction())
    return default


__all__ = [
    "And",
    "Atom",
    "CmpOp",
    "Formula",
    "Lit",
    "Not",
    "Or",
    "Problem",
    "Soft",
    "Solution",
    "Status",
    "Var",
    "solve",
]
