"""Typed IR back to `.asp` source that re-parses to the same IR, readable names for new thresholds, and the
shortest decimals that keep a threshold's decisions."""

from __future__ import annotations

import math
import re
import sys
from dataclasses import dataclass
from decimal import ROUND_CEILING, ROUND_FLOOR, ROUND_HALF_EVEN, Decimal, localcontext
from fractions import Fraction
from typing import assert_never

from idipsc import ir
from idipsc.units import BASES, LENGTH, TIME, Dim, format_dim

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
    """A float as a NUMBER token (no sign): Python's repr, the shortest text that reads back as the same
    double, never `%.17g` noise. A threshold that may lie anywhere in a gap between examples should first
    be moved to the shortest decimal in it (decimal_text_between)."""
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


_MAX_DIGITS = 20  # 17 significant digits pin any double; a unit's scale may take a few more


def decimal_text_between(lo: float, hi: float, unit_scale: Fraction = Fraction(1)) -> str:
    """The literal text, in a unit of this scale (1/100 for `cm`), of the shortest decimal whose SI value
    lies strictly inside (lo, hi) as a double: the one the compiler will give the written literal.

    Fewest significant digits first (`0` beats any other); among those, the one nearest the midpoint (the
    widest margin either side), the lower on a tie: deterministic, and any value in the gap between two
    observed values makes the same decisions, so the text is as short as the data allows — `2.0` rather
    than `2.000000000000001`. The text is repr-shaped (`2.0`, `0.25`, `1e-05`), and with scale 1 it is
    exactly `repr` of the value. With one end infinite the gap is taken 2·max(|other end|, 1) wide, so its
    midpoint is where params.short_between puts the threshold; with both infinite the answer is `0.0`.
    Raises ValueError for NaN, or when no double lies strictly between lo and hi.
    """
    if math.isnan(lo) or math.isnan(hi) or unit_scale <= 0:
        raise ValueError(f"no decimal between {lo} and {hi} (unit scale {unit_scale})")
    lo, hi = _finite_window(lo, hi)
    if not math.nextafter(lo, math.inf) < hi:
        raise ValueError(f"no double lies strictly between {lo!r} and {hi!r}")
    if lo < 0.0 < hi:
        return "0.0"
    if hi <= 0.0:
        return "-" + decimal_text_between(-hi, -lo, unit_scale)
    scale = Fraction(unit_scale)
    k, p = _shortest_above_zero(lo, hi, scale)
    return repr(float(f"{k}e{p}")) if scale == 1 else _decimal_text(k, p)


def shortest_decimal_between(lo: float, hi: float) -> float:
    """The shortest decimal strictly inside (lo, hi), as decimal_text_between (SI, scale 1) chooses it:
    fewest significant digits, then nearest the midpoint. Its repr is that decimal."""
    return float(decimal_text_between(lo, hi))


def _finite_window(lo: float, hi: float) -> tuple[float, float]:
    if math.isinf(lo) and math.isinf(hi):
        return (-1.0, 1.0) if lo < hi else (lo, hi)  # around 0, the shortest of all
    big = sys.float_info.max  # beyond it the window would end at infinity
    if math.isinf(hi):
        return lo, min(lo + 2 * max(abs(lo), 1.0), big)
    if math.isinf(lo):
        return max(hi - 2 * max(abs(hi), 1.0), -big), hi
    return lo, hi


class _Written:
    """Decimals k·10^p written in a unit of scale `scale`, against the SI interval (lo, hi) they must fall in
    as the compiler reads them: Decimal estimates (fast), exact checks."""

    def __init__(self, lo: float, hi: float, scale: Fraction) -> None:
        self.lo, self.hi, self.scale = lo, hi, scale
        with localcontext() as ctx:
            ctx.prec = 50  # estimates only: every decision below is checked exactly
            unit = Decimal(scale.numerator) / Decimal(scale.denominator)
            self.low, self.high = Decimal(lo) / unit, Decimal(hi) / unit
            self.mid = (self.low + self.high) / 2

    def si(self, k: int, p: int) -> float:
        """The double the compiler gives the literal `k e p` in this unit."""
        if self.scale == 1:
            return float(f"{k}e{p}")  # correctly rounded, as the parser's float of the text
        return float(Fraction(k) * Fraction(10) ** p * self.scale)

    def nearest(self, digits: int, p: int) -> int | None:
        """The k of at most `digits` digits with k·10^p inside (lo, hi), nearest the midpoint; None if none."""
        k_min = max(int(self.low.scaleb(-p).to_integral_value(ROUND_FLOOR)), 1)
        k_max = min(int(self.high.scaleb(-p).to_integral_value(ROUND_CEILING)), 10**digits - 1)
        while k_min <= k_max and not self.lo < self.si(k_min, p):
            k_min += 1
        while k_min <= k_max and not self.si(k_max, p) < self.hi:
            k_max -= 1
        if k_min > k_max:
            return None
        return min(max(int(self.mid.scaleb(-p).to_integral_value(ROUND_HALF_EVEN)), k_min), k_max)


def _shortest_above_zero(lo: float, hi: float, scale: Fraction) -> tuple[int, int]:
    """(k, p): the written value k·10^p, fewest digits in k then nearest the midpoint, for 0 <= lo < hi."""
    w = _Written(lo, hi, scale)
    top = w.high.adjusted()  # the decade of hi, as written
    # With lo = 0 the answer has 1 digit and lies in one of the two decades below hi's.
    bottom = w.low.adjusted() if lo > 0 else top - 2
    for digits in range(1, _MAX_DIGITS + 1):
        best: tuple[Decimal, Decimal, int, int] | None = None
        for e in range(bottom - 1, top + 2):  # a decade more each side: the estimates may round across
            p = e - digits + 1
            k = w.nearest(digits, p)
            if k is not None:
                value = Decimal(k).scaleb(p)
                cand = (abs(value - w.mid), value, k, p)
                best = cand if best is None or cand[:2] < best[:2] else best
        if best is not None:
            return best[2], best[3]
    raise ValueError(f"no decimal of {_MAX_DIGITS} digits between {lo!r} and {hi!r}")


def _decimal_text(k: int, p: int) -> str:
    return _repr_text(Fraction(k) * Fraction(10) ** p)


def _repr_text(q: Fraction) -> str:
    """A positive decimal fraction (a power of ten as denominator) in the shape Python's repr gives a float:
    plain from 1e-4 up to 1e16 (`120.0`, `0.003`), else `1.5e-05`."""
    k, p = q.numerator, 0
    while q.denominator > 1:  # q = k / 10^p
        q *= 10
        p += 1
        k = q.numerator
    digits = str(k)
    while len(digits) > 1 and digits.endswith("0"):
        digits, p = digits[:-1], p - 1
    exp = len(digits) - 1 - p  # the decimal exponent of the leading digit
    if -4 <= exp < 16:
        if p <= 0:
            return digits + "0" * -p + ".0"
        whole = digits[:-p] if p < len(digits) else "0"
        return f"{whole}.{digits[-p:].rjust(p, '0')}"
    mantissa = digits[0] + ("." + digits[1:] if len(digits) > 1 else "")
    return f"{mantissa}e{exp:+03d}" if exp >= 0 else f"{mantissa}e-{-exp:02d}"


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


# ---------------------------------------------------------------------------------------------- names

MAX_NAME = 32  # characters of a param name that synthesis makes up (see param_name)
_SLUG = 24  # feature_slug's default length: room for a short prefix such as `goalone_`


@dataclass(frozen=True, slots=True)
class _Word:
    """A whole word of a feature's name: an input (`human0`, `robot_vel`) or what is taken of it (`x`,
    `dist`, `dot`). `depth` 0 is the outermost operation, the kind of quantity the feature is."""

    text: str
    leaf: bool
    depth: int


def feature_slug(e: ir.Expr, limit: int = _SLUG) -> str:
    """An identifier naming what a feature reads, in whole words: `norm(door_pos)` → `door_dist`,
    `human_pos[0].x` → `human0_x`, `(robot_vel - human_vel[0]).x` → `robot_vel_human0_vel_x`.

    Inputs read as their name, an element `human_vel[1]` as `human1_vel`, and a trailing `_pos` is left out
    (a point is a position); what is taken of them follows (`x`, `dist` for the norm of a length, `speed`
    for that of a velocity, `norm`, the function's name). Longer than `limit`, inner operations go first,
    then inputs from the last, keeping the first input and the outermost operation: never part of a word.
    """
    for words in _shortened(_words(e), limit):
        return _join(words)
    return _fallback(_words(e), limit)


def param_name(prefix: str, feature: ir.Expr, taken: set[str] | frozenset[str]) -> str:
    """A new param for a threshold on `feature`: `{prefix}_{slug}` (`go_alone_halt_door_dist`), unique in
    `taken`, at most MAX_NAME characters, deterministic, never cutting a word.

    The feature's name comes first: its longest form (feature_slug's shortening) that fits, with the
    prefix (the transition) if that still fits beside it, else alone (`human0_door_human1_human2_dot`).
    A `_2`, `_3`… that keeps a name unique counts within the limit. Only an input or function name longer
    than MAX_NAME by itself gives a longer name (it is never cut).
    """
    words = _words(feature)
    heads = [prefix, ""] if prefix else [""]
    for form in _shortened(words, MAX_NAME):  # the most words first; with the prefix if it still fits
        for head in heads:
            base = "_".join(x for x in (head, _join(form)) if x)
            name = fresh_name(base, taken)
            if len(name) <= MAX_NAME:
                return name
    return fresh_name(_fallback(words, MAX_NAME), taken)


def _join(words: list[_Word]) -> str:
    return re.sub(r"[^A-Za-z0-9_]", "", "_".join(w.text for w in words)).strip("_") or "c"


def _shortened(words: list[_Word], limit: int) -> list[list[_Word]]:
    """`words`, then ever shorter forms of it (fewer inner operations, then fewer inputs), that fit in
    `limit`; the first input and the outermost operation stay in every form."""
    forms: list[list[_Word]] = []
    cur = list(words)
    while True:
        if len(_join(cur)) <= limit:
            forms.append(cur)
        drop = _next_to_drop(cur, _core(cur))
        if drop is None:
            return forms
        cur = cur[:drop] + cur[drop + 1:]


def _core(words: list[_Word]) -> set[int]:
    """Positions never dropped: the first input, and the outermost operation's word (`per` means nothing
    without the input after it)."""
    first = next((i for i, w in enumerate(words) if w.leaf), None)
    outer = next((i for i in range(len(words) - 1, -1, -1)
                  if not words[i].leaf and words[i].depth == 0 and words[i].text != "per"), None)
    return {i for i in (first, outer) if i is not None}


def _next_to_drop(words: list[_Word], keep: set[int]) -> int | None:
    """The deepest, last inner operation; else the last input but the first."""
    ops = [i for i, w in enumerate(words) if not w.leaf and i not in keep]
    if ops:
        return max(ops, key=lambda i: (words[i].depth, i))
    leaves = [i for i, w in enumerate(words) if w.leaf and i not in keep]
    return leaves[-1] if leaves else None


def _fallback(words: list[_Word], limit: int) -> str:
    """The core words, themselves cut at `_` boundaries to fit: only for names longer than `limit` alone."""
    core = _core(words)
    text = _join([w for i, w in enumerate(words) if i in core]) if core else "c"
    out = ""
    for part in text.split("_"):
        if out and len(out) + 1 + len(part) > limit:
            break
        out = f"{out}_{part}" if out else part
    return out


def _leaf_word(name: str, index: int | None) -> str:
    """`human_pos[0]` → `human0`, `human_vel[1]` → `human1_vel`, `door_pos` → `door`, `goal` → `goal`."""
    parts = name.split("_")
    if len(parts) > 1 and parts[-1] == "pos":
        parts.pop()
    if index is not None:
        parts[0] += f"_{index}" if parts[0][-1:].isdigit() else str(index)
    return "_".join(parts)


def _norm_word(e: ir.Prim) -> str:
    if e.type.dim == LENGTH:
        return "dist"
    return "speed" if e.type.dim == LENGTH / TIME else "norm"


_Walk = tuple[ir.Expr, int] | _Word


def _words(e: ir.Expr) -> list[_Word]:
    """Words of a feature, inputs in reading order, each operation after its operands; repeats dropped."""
    out: dict[str, _Word] = {}  # in order of first use
    stack: list[_Walk] = [(e, 0)]
    while stack:  # an explicit stack: machine-made features may nest deeply
        item = stack.pop()
        if not isinstance(item, _Word):
            stack.extend(reversed(_read(*item)))
        elif item.text not in out:
            out[item.text] = item
        elif not item.leaf and item.depth < out[item.text].depth:
            # `dist(dist(a, b), c)` reads `a_b_c_dist`: an operation stands where it is outermost
            del out[item.text]
            out[item.text] = item
    return list(out.values())


def _read(e: ir.Expr, depth: int) -> list[_Walk]:
    """One node as words and operands, in the order its name reads."""
    match e:
        case ir.InputRef(name=name, index=index):
            return [_Word(_leaf_word(name, index), True, depth)]
        case ir.Const() | ir.ParamRef() | ir.PredHole():
            return []
        case ir.Component(operand=o, axis=axis):
            return [(o, depth + 1), _Word("xy"[axis], False, depth)]
        case ir.Prim(name="norm", args=(ir.InputRef(name=name, index=index),)) if \
                _norm_word(e) == "speed" and _leaf_word(name, index).endswith("_vel"):
            return [_Word(_leaf_word(name, index).removesuffix("_vel") + "_speed", True, depth)]  # not vel_speed
        case ir.Prim(name=name, args=args):
            word = _norm_word(e) if name == "norm" else name
            return [*((a, depth + 1) for a in args), _Word(word, False, depth)]
        case ir.Arith(op="/", left=a, right=b):
            return [(a, depth + 1), _Word("per", False, depth), (b, depth + 1)]
        case ir.Neg(operand=o) | ir.Not(operand=o) | ir.Pow(base=o):
            return [(o, depth)]
        case ir.Arith(left=a, right=b) | ir.Compare(left=a, right=b) | ir.Logic(left=a, right=b) | \
                ir.MakeVec(x=a, y=b):
            return [(a, depth + 1), (b, depth + 1)]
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


__all__ = ["MAX_NAME", "decimal_text_between", "feature_slug", "fresh_name", "literal", "number", "param_decl",
           "param_name", "render", "shortest_decimal_between", "unit_token"]
