"""SRTR parameter optimization: most satisfied examples first, then the least relative change of θ."""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from decimal import ROUND_HALF_EVEN, Decimal
from fractions import Fraction
from typing import Literal, assert_never

import numpy as np
import numpy.typing as npt

from idipsc import ir
from idipsc.synth import maxsmt
from idipsc.synth.partial import (
    PAtom,
    PConst,
    PForm,
    PLogic,
    PNot,
    atoms,
    example_formula,
    holds,
)

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
Method = Literal["none", "scan", "z3"]
# "local": z3 was not tried (the problem is past its budget) and coordinate descent decided
Status = maxsmt.Status | Literal["local"]

# Margins are this fraction of a parameter's scale: far below any meaningful threshold difference.
_MARGIN = 1e-6
# z3's MaxSMT is tried on at most this many soft clauses per second of its budget (--call-timeout): past
# that it does not finish, and a model it had when stopped is worse than the start, so exact
# one-parameter scans in turn (coordinate descent) decide, as they do after any timeout, without the wait.
Z3_SOFT_PER_SECOND = 700


@dataclass(frozen=True, eq=False)
class Target:
    """One predicate to satisfy: where it should hold (`positive`) and where not (`negative`)."""

    form: PForm
    positive: BoolArray
    negative: BoolArray
    weight: FloatArray


@dataclass(frozen=True)
class SrtrResult:
    values: dict[str, float]
    texts: dict[str, str]  # the new values as short decimals in each param's written unit
    before: float  # weighted share of the targets' examples satisfied at the start
    after: float
    status: Status
    method: Method
    seconds: float = 0.0
    changed: tuple[str, ...] = field(default=())


def scale_floor(unit_scale: Fraction = Fraction(1)) -> float:
    """The least scale a change is measured in, so a start of 0 m/s still gives a finite relative change.

    A tenth of the unit the param is written in (0.1 m, 0.1 m/s, 1 mm for a param in cm, 0.1° in deg):
    the user's choice of unit says what size of change is small.
    """
    return float(unit_scale) / 10


def satisfied(targets: Sequence[Target], theta: Mapping[str, float]) -> float:
    """Weighted share of the targets' examples that the predicates get right at θ."""
    got = total = 0.0
    for t in targets:
        h = holds(t.form, theta)
        ok = (t.positive & h) | (t.negative & ~h)
        got += float(t.weight[ok].sum())
        total += float(t.weight[t.positive | t.negative].sum())
    return 1.0 if total == 0 else got / total


def _sat_mask(targets: Sequence[Target], theta: Mapping[str, float]) -> list[BoolArray]:
    out = []
    for t in targets:
        h = holds(t.form, theta)
        out.append((t.positive & h) | (t.negative & ~h))
    return out


def optimize(
    targets: Sequence[Target],
    start: Mapping[str, float],
    free: Sequence[str],
    scales: Mapping[str, float],
    unit_scales: Mapping[str, Fraction] | None = None,
    *,
    timeout_s: float | None = None,
    seed: int = 0,
    fast: bool = True,
) -> SrtrResult:
    """The θ for `free` (others fixed at `start`) satisfying the most weight with the least Σ|Δθ|/scale.

    `fast`: exact one-parameter scans where they apply, z3 only on problems within its budget
    (Z3_SOFT_PER_SECOND), coordinate descent where z3 is not asked or does not finish; without it, z3 alone."""
    t0 = time.perf_counter()
    theta0 = dict(start)
    before = satisfied(targets, theta0)
    units = dict(unit_scales or {})
    method: Method
    status: Status
    if not free or before == 1.0:
        return SrtrResult({}, {}, before, before, "optimal", "none", time.perf_counter() - t0)
    scan = _scan_single_atom(targets, theta0, free) if fast else None
    if scan is None and fast:
        scan = _scan_one_param(targets, theta0, free)
    if scan is not None:
        values, method, status = {**theta0, free[0]: scan}, "scan", "optimal"
    else:
        problem = _problem(targets, theta0, free, scales)
        if fast and timeout_s is not None and len(problem.soft) > Z3_SOFT_PER_SECOND * timeout_s:
            values, method, status = _coordinate_descent(targets, theta0, free), "scan", "local"
        else:
            sol = maxsmt.solve(problem, timeout_s=timeout_s, seed=seed)
            values, method, status = {**theta0, **sol.values}, "z3", sol.status
        if status not in ("optimal", "local") and fast:
            # Out of budget: exact one-parameter scans in turn may still beat z3's best model so far.
            cd = _coordinate_descent(targets, theta0, free)
            if satisfied(targets, cd) > satisfied(targets, values):
                values, method = cd, "scan"
    sat = _sat_mask(targets, values)
    texts: dict[str, str] = {}
    for name in free:  # fixed order: the placement of one param is seen by the next
        if values[name] == theta0[name]:
            continue
        for placed, text in _place(targets, values, name, theta0[name], units.get(name, Fraction(1)), scales[name]):
            trial = {**values, name: placed}
            if all(np.array_equal(a, b) for a, b in zip(_sat_mask(targets, trial), sat, strict=True)):
                values, texts[name] = trial, text
                break
        else:
            texts[name], values[name] = _text(
                values[name], -math.inf, math.inf, units.get(name, Fraction(1)), exact=True
            )
    after = satisfied(targets, values)
    if after < before or (after == before and status != "optimal"):
        # A timed-out solver may hand back a worse model; the start is then the best found.
        return SrtrResult({}, {}, before, before, status, method, time.perf_counter() - t0)
    changed = tuple(n for n in free if values[n] != theta0[n])
    return SrtrResult(
        {n: values[n] for n in changed},
        {n: texts[n] for n in changed},
        before,
        after,
        status,
        method,
        time.perf_counter() - t0,
        changed,
    )


def _problem(
    targets: Sequence[Target],
    theta0: dict[str, float],
    free: Sequence[str],
    scales: Mapping[str, float],
) -> maxsmt.Problem:
    """The MaxSMT problem: one soft clause per distinct example constraint, weighted by its examples."""
    margins = {p: _MARGIN * scales[p] for p in free}
    grouped: dict[maxsmt.Formula, float] = {}
    for t in targets:
        for i in np.flatnonzero(t.positive | t.negative):
            f = example_formula(t.form, int(i), margins, theta0)
            want: maxsmt.Formula = (
                f if t.positive[i] else (maxsmt.Lit(not f.value) if isinstance(f, maxsmt.Lit) else maxsmt.Not(f))
            )
            if isinstance(want, maxsmt.Lit):
                continue  # satisfied or not whatever θ is
            # Identical constraints merge into one soft clause of summed weight: far fewer for z3 to juggle.
            grouped[want] = grouped.get(want, 0.0) + float(t.weight[i])
    return maxsmt.Problem(
        tuple(maxsmt.Var(p, theta0[p], scales[p]) for p in free),
        tuple(maxsmt.Soft(f, w) for f, w in grouped.items()),
    )


# Candidate points scored at once by the one-parameter scan: bounds its (points × examples) temporaries.
_CHUNK_ELEMS = 4_000_000


def _pick(cand: list[tuple[float, float, float]], got: FloatArray, start: float) -> float:
    """Among the best-scoring candidates the one nearest the start; the start itself if it is optimal."""
    best = float(got.max())
    opt = [j for j in range(len(cand)) if got[j] >= best - 1e-9 * max(1.0, abs(best))]
    dist = [_distance(start, cand[j][1], cand[j][2], cand[j][0]) for j in opt]
    p, lo, hi = cand[opt[int(np.argmin(dist))]]
    if lo < start < hi or start == p:
        return start
    # An open-ended cell: its point nearest the start (placement then adds a margin past the breakpoint).
    if math.isinf(lo) and start >= hi:
        return float(np.nextafter(hi, -math.inf))
    if math.isinf(hi) and start <= lo:
        return float(np.nextafter(lo, math.inf))
    return p


def _scan_single_atom(targets: Sequence[Target], theta0: dict[str, float], free: Sequence[str]) -> float | None:
    """Exact optimum when every target is one atom `c·θ + k op 0` in one θ: sort, scan with prefix sums.

    Each example wants θ on one side of its breakpoint t = −k/c (`θ > t`, `θ >= t`, `θ < t` or `θ <= t`),
    so the satisfied weight at any θ is four prefix sums over the sorted breakpoints. Other parameters
    are held at `theta0` (folded into k), which is also what the coordinate-wise search needs.
    """
    if len(free) != 1:
        return None
    name = free[0]
    cs, ks, ws, wants = [], [], [], []
    for t in targets:
        found = [x for x in atoms(t.form) if name in x.coefs]
        if not found:
            continue  # this line's examples do not depend on θ
        a = found[0]
        if len(found) > 1 or a.op in ("==", "!="):
            return None
        # The rest of the predicate is fixed per example: it is the atom, its negation, or a constant.
        when_true = holds(_subst(t.form, a, True), theta0)
        when_false = holds(_subst(t.form, a, False), theta0)
        direct, inverse = when_true & ~when_false, ~when_true & when_false
        sel = (t.positive | t.negative) & (direct | inverse)
        k = a.const.copy()
        for p, cp in a.coefs.items():
            if p != name:
                k = k + cp * theta0[p]
        flip = a.op in ("<", "<=")  # c·θ + k < 0  is  (−c)·θ + (−k) > 0
        cs.append(np.where(flip, -a.coefs[name], a.coefs[name])[sel])
        ks.append(np.where(flip, -k, k)[sel])
        ws.append(t.weight[sel])
        # An example on which the predicate is ¬atom wants the atom the other way round.
        want_atom = t.positive[sel] == direct[sel]
        wants.append(np.stack([want_atom, np.full(int(sel.sum()), a.op in (">=", "<="))], axis=1))
    if not cs:
        return None
    c, k, w = np.concatenate(cs), np.concatenate(ks), np.concatenate(ws)
    want_closed = np.concatenate(wants)
    want, is_closed = want_closed[:, 0], want_closed[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        bp = -k / c
    live = np.isfinite(bp) & (c != 0)
    cand = _cells(np.unique(bp[live]))
    if not cand:
        return None
    # Every atom is now `c·θ + k > 0` (or >=): true above t when c > 0; a negative wants the other side.
    upper = (c > 0) == want
    closed = is_closed == want  # the wanted side includes t itself
    pts = np.array([p for p, _, _ in cand])
    got = np.zeros(len(pts))
    for up in (True, False):
        for cl in (True, False):
            m = live & (upper == up) & (closed == cl)
            ts = bp[m]
            order = np.argsort(ts, kind="stable")
            ts, cw = ts[order], np.concatenate([[0.0], np.cumsum(w[m][order])])
            if up:  # θ > t (or >=): the examples with t below θ
                got += cw[np.searchsorted(ts, pts, side="right" if cl else "left")]
            else:  # θ < t (or <=): the examples with t above θ
                got += cw[-1] - cw[np.searchsorted(ts, pts, side="left" if cl else "right")]
    return _pick(cand, got, theta0[name])


def _relevant_breakpoints(targets: Sequence[Target], name: str, theta: Mapping[str, float]) -> FloatArray:
    """Breakpoints of θ only where they matter: on a target's examples, where flipping the atom flips the
    predicate (a closed door makes `!door_open && …` false whatever the distance threshold is)."""
    pts: list[FloatArray] = []
    for t in targets:
        sel = t.positive | t.negative
        mine = [a for a in atoms(t.form) if name in a.coefs]
        for a in mine:
            c = a.coefs[name]
            matters = sel
            if len(mine) == 1:  # with two atoms in θ, whether one matters depends on where the other is
                matters = sel & (holds(_subst(t.form, a, True), theta) != holds(_subst(t.form, a, False), theta))
            rest = a.const.copy()
            for p, cp in a.coefs.items():
                if p != name:
                    rest = rest + cp * theta[p]
            with np.errstate(divide="ignore", invalid="ignore"):
                bp = -rest / c
            pts.append(bp[matters & np.isfinite(bp) & (c != 0)])
    return np.unique(np.concatenate(pts)) if pts else np.zeros(0)


def _subst(f: PForm, atom: PAtom, value: bool) -> PForm:
    """The form with one atom replaced by a constant on every example."""
    match f:
        case PAtom():
            return PConst(np.full(len(f.const), value)) if f is atom else f
        case PConst():
            return f
        case PNot(operand=o):
            return PNot(_subst(o, atom, value))
        case PLogic(op=op, left=a, right=b):
            return PLogic(op, _subst(a, atom, value), _subst(b, atom, value))
        case _:
            assert_never(f)


def _coordinate_descent(
    targets: Sequence[Target], theta0: dict[str, float], free: Sequence[str], rounds: int = 4
) -> dict[str, float]:
    """Each parameter in turn to its exact one-dimensional optimum, until a round changes nothing."""
    values = dict(theta0)
    for _ in range(rounds):
        moved = False
        for name in free:
            v = _scan_single_atom(targets, values, [name])
            if v is None:
                v = _scan_one_param(targets, values, [name])
            if (
                v is not None
                and v != values[name]
                and satisfied(targets, {**values, name: v}) > satisfied(targets, values)
            ):
                values[name], moved = v, True
        if not moved:
            break
    return values


def _scan_one_param(targets: Sequence[Target], theta0: dict[str, float], free: Sequence[str]) -> float | None:
    """Exact optimum over one θ for any predicate: score each cell between breakpoints and each breakpoint."""
    if len(free) != 1:
        return None
    name = free[0]
    pts_all = _relevant_breakpoints(targets, name, theta0)
    cand = _cells(pts_all)
    if not cand:
        return None
    pts = np.array([p for p, _, _ in cand])
    got = np.zeros(len(pts))
    n = max(1, max(len(t.weight) for t in targets))
    step = max(1, _CHUNK_ELEMS // n)
    for s0 in range(0, len(pts), step):
        col = pts[s0 : s0 + step, None]  # holds() broadcasts a column of θ values against the examples
        theta = {**theta0, name: col}
        for t in targets:
            h = holds(t.form, theta)  # type: ignore[arg-type]
            ok = (t.positive & h) | (t.negative & ~h)
            got[s0 : s0 + step] += ok.astype(np.float64) @ t.weight
    return _pick(cand, got, theta0[name])


def _cells(bps: FloatArray) -> list[tuple[float, float, float]]:
    """Candidate (point, lo, hi): each open cell between breakpoints (point inside) and each breakpoint."""
    out: list[tuple[float, float, float]] = []
    if len(bps) == 0:
        return out
    out.append((float(bps[0]) - 1.0, -math.inf, float(bps[0])))
    for i, b in enumerate(bps):
        out.append((float(b), float(b), float(b)))
        hi = float(bps[i + 1]) if i + 1 < len(bps) else math.inf
        out.append(((float(b) + hi) / 2 if math.isfinite(hi) else float(b) + 1.0, float(b), hi))
    return out


def _distance(x: float, lo: float, hi: float, point: float) -> float:
    if lo == hi:
        return abs(x - point)
    if lo < x < hi:
        return 0.0
    return lo - x if x <= lo else x - hi


def _place(
    targets: Sequence[Target],
    values: dict[str, float],
    name: str,
    start: float,
    unit_scale: Fraction,
    scale: float,
) -> list[tuple[float, str]]:
    """Mid-way between the nearest breakpoints around the chosen value (never on an example's own value).

    Candidates in order of preference; the caller keeps the first that leaves the satisfied set as it is.
    A value on a breakpoint (the optimum of a closed `<=`/`>=`) can move into the cell on either side.
    """
    pts = _relevant_breakpoints(targets, name, values)
    v = values[name]
    i = int(np.searchsorted(pts, v, side="left"))
    on = i < len(pts) and pts[i] == v
    cells = [(i, i + 1), (i - 1, i)] if on else [(i - 1, i)]
    out = []
    for a, b in cells:
        lo = float(pts[a]) if a >= 0 else -math.inf
        hi = float(pts[b]) if b < len(pts) else math.inf
        if math.isfinite(lo) and math.isfinite(hi):
            mid = lo + (hi - lo) / 2
        # Open-ended: past the last example by the margin the other side has, at most half the scale.
        elif math.isfinite(lo):
            mid = max(v, lo + min(_gap(pts, a), scale / 2))
        elif math.isfinite(hi):
            mid = min(v, hi - min(_gap(pts, b), scale / 2))
        else:
            mid = start
        text, si = _text(mid, lo, hi, unit_scale)
        out.append((si, text))
    return out


def _gap(pts: FloatArray, i: int) -> float:
    """Half the width of the cell beside breakpoint i: the margin the other side of it would get."""
    widths = [abs(float(pts[j + 1] - pts[j])) for j in (i - 1, i) if 0 <= j < len(pts) - 1]
    return max(widths) / 2 if widths else max(abs(float(pts[i])) * 0.05, 0.05)


def _si(text: str, unit_scale: Fraction) -> float:
    """The SI value the compiler will give the literal `text` written in a unit of this scale."""
    return float(Fraction(text) * Fraction(unit_scale))


def _text(x: float, lo: float, hi: float, unit_scale: Fraction, exact: bool = False) -> tuple[str, float]:
    """The fewest significant digits whose SI value stays strictly inside (lo, hi)."""
    for digits in range(1, 18):
        text = _fmt(x / unit_scale, digits)
        si = _si(text, unit_scale)
        if (exact and si == x) or (not exact and lo < si < hi):
            return text, si
    text = repr(x / unit_scale)
    return text, _si(text, unit_scale)


def _fmt(x: float, digits: int) -> str:
    """`x` rounded to `digits` significant digits, as a plain decimal (`1.25`, `0.003`, `120.0`)."""
    if x == 0:
        return "0.0"
    d = Decimal(repr(x))
    r = d.quantize(Decimal(1).scaleb(d.adjusted() - digits + 1), rounding=ROUND_HALF_EVEN)
    s = format(r, "f")
    return s if "." in s else s + ".0"


def satisfied_masks(targets: Sequence[Target], theta: Mapping[str, float]) -> list[BoolArray]:
    """Per target, which of its examples the predicate gets right at θ (for `--explain`)."""
    return _sat_mask(targets, theta)


def with_params(policy: ir.Policy, values: Mapping[str, float]) -> ir.Policy:
    """The policy with new defaults for some params (what the edited `param` lines will compile to)."""
    params = tuple(replace(p, default=values.get(p.name, p.default)) for p in policy.params)
    return replace(policy, params=params)


__all__ = ["SrtrResult", "Target", "optimize", "satisfied", "satisfied_masks", "scale_floor", "with_params"]
