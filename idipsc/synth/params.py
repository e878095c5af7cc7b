"""Threshold synthesis: exact sort-and-scan fast paths and z3 MaxSMT over one formula's thresholds."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt
import z3

from idipsc.synth.maxsmt import RLIMIT_PER_SECOND, check
from idipsc.synth.objective import EDGE_SHARE, RESOLUTION_SHARE

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]
CmpOp = Literal["<", "<=", ">", ">="]

# Rows of a feature block scanned at once: bounds the temporaries to about 16 MB per array.
_BLOCK_ELEMS = 2_000_000


# ------------------------------------------------------------------------------------------- thresholds
def short_between(lo: float, hi: float) -> float:
    """A short decimal strictly between lo and hi, near the midpoint (the widest margin either side).

    The midpoint is rounded to the fewest significant digits that still lie strictly inside (lo, hi), so
    the threshold makes the same decision as the midpoint on every example. Infinite ends are replaced
    by a finite point beyond the other end.
    """
    if math.isinf(hi) and math.isinf(lo):
        return 0.0
    if math.isinf(hi):
        mid = lo + max(abs(lo), 1.0)
    elif math.isinf(lo):
        mid = hi - max(abs(hi), 1.0)
    else:
        mid = lo / 2.0 + hi / 2.0  # halves first: (lo + hi) could overflow
    for digits in range(1, 18):
        cand = float(f"{mid:.{digits}g}")
        if lo < cand < hi:
            return cand
    if lo < mid < hi:
        return mid
    return mid  # lo and hi are adjacent doubles: callers choose the side (see threshold_for_cut)


def threshold_for_cut(lo: float, hi: float, op: CmpOp) -> float:
    """θ with `lo op θ` false and `hi op θ` true for `>` (the other way round for `<`)."""
    theta = short_between(lo, hi)
    if lo < theta < hi:
        return theta
    return lo if op in (">", "<=") else hi  # adjacent doubles: the end that still splits them


class AtomFit:
    """Best `f op θ` for each feature row: the satisfied weight, and (computed on demand) the cut.

    Scores of all rows come from one vectorized pass; which cut reaches the score (ties broken towards
    the widest gap, then `<`, then the lower cut) is worked out only for the rows a caller asks about.
    """

    def __init__(self, score: FloatArray, ok: BoolArray, source: Presorted | None, pos_w: FloatArray,
                 neg_w: FloatArray) -> None:
        self.score = score  # satisfied weight (0 where not ok)
        self.ok = ok  # False: the feature has no cut that leaves an example on each side
        self._source = source
        self._w = (pos_w, neg_w)
        self._cuts: dict[int, tuple[CmpOp, float, float]] = {}

    def cut(self, row: int) -> tuple[CmpOp, float, float]:
        """(op, lo, hi): lo the largest value below the cut, hi the smallest above it."""
        if row not in self._cuts:
            assert self._source is not None and self.ok[row]
            self._cuts[row] = self._source.row_cut(row, *self._w)
        return self._cuts[row]

    def op(self, row: int) -> CmpOp:
        return self.cut(row)[0]

    def theta(self, row: int) -> float:
        op, lo, hi = self.cut(row)
        return threshold_for_cut(lo, hi, op)


@dataclass(frozen=True, eq=False)
class Presorted:
    """Feature rows sorted once, so that scans with different example weights need no new sort."""

    order: IntArray  # (F, m): order[f, k] is the example at sorted position k of feature f, NaN last
    sv: FloatArray  # (F, m) sorted values
    valid: IntArray  # (F,) non-NaN count per feature
    cut_ok: BoolArray  # (F, m-1) the cut after sorted position k separates values told apart, inside the edges

    @staticmethod
    def of(values: FloatArray) -> Presorted:
        order = np.argsort(values, axis=1, kind="stable")
        return Presorted._make(order, np.take_along_axis(values, order, axis=1))

    @staticmethod
    def _make(order: IntArray, sv: FloatArray) -> Presorted:
        valid = (~np.isnan(sv)).sum(axis=1).astype(np.int64)
        with np.errstate(invalid="ignore"):
            cut_ok = sv[:, :-1] < sv[:, 1:]  # false next to NaN
            if sv.shape[1] > 1:
                lo = sv[:, :1]
                hi = np.take_along_axis(sv, np.maximum(valid - 1, 0)[:, None], axis=1)
                span = hi - lo
                band = EDGE_SHARE * span
                mid = sv[:, :-1] / 2.0 + sv[:, 1:] / 2.0
                cut_ok &= (mid - lo >= band) & (hi - mid >= band)  # objective.EDGE_SHARE
                cut_ok &= sv[:, 1:] - sv[:, :-1] >= RESOLUTION_SHARE * span  # objective.RESOLUTION_SHARE
        return Presorted(order, sv, valid, cut_ok)

    def admits(self, row: int, theta: float) -> bool:
        """θ is a cut the scans could make on feature `row`: inside the edge band (objective.EDGE_SHARE) and
        between neighbouring values told apart (objective.RESOLUTION_SHARE)."""
        n = int(self.valid[row])
        if n == 0:
            return False
        values = self.sv[row, :n]
        lo, hi = float(values[0]), float(values[-1])
        band = EDGE_SHARE * (hi - lo)
        if not (theta - lo >= band and hi - theta >= band):
            return False
        k = int(np.searchsorted(values, theta, side="left"))  # values[k-1] < θ <= values[k]
        below, above = float(values[k - 1]), float(values[k])
        return above - below >= RESOLUTION_SHARE * (hi - lo)

    @property
    def features(self) -> int:
        return int(self.sv.shape[0])

    def subset(self, used: BoolArray) -> Presorted:
        """The same features sorted over the `used` examples only, renumbered 0 … n-1 in their order: what
        `of(values[:, used])` gives (a stable sort keeps ties in example order either way), with no sort."""
        f = self.features
        n = int(used.sum())
        position = np.cumsum(used, dtype=np.int64) - 1
        sel = used[self.order]
        return Presorted._make(position[self.order[sel].reshape(f, n)], self.sv[sel].reshape(f, n))

    def restrict(self, keep: BoolArray) -> Presorted:
        """The same features sorted over the kept examples only (no new sort); weights stay full length."""
        n_keep = int(keep.sum())
        f, m = self.sv.shape
        if n_keep * 4 > m or n_keep < 2:
            return self  # little to gain: zero weights do the same job
        sel = keep[self.order]
        return Presorted._make(self.order[sel].reshape(f, n_keep), self.sv[sel].reshape(f, n_keep))

    def scan(self, pos_w: FloatArray, neg_w: FloatArray) -> AtomFit:
        """The best single atom of every feature for these weights (examples of weight 0 do not count).

        With D = cumsum(pos_w - neg_w) in sorted order, the satisfied weight of `f < θ` at cut k is
        neg_total + D[k] and that of `f > θ` is neg_total + D[valid] - D[k]: one cumulative sum serves
        both comparisons, and NaN examples (sorted after `valid`) are false for both.
        """
        f, m = self.sv.shape
        score = np.zeros(f)
        ok = np.zeros(f, dtype=np.bool_)
        if m < 2 or f == 0:
            return AtomFit(score, ok, None, pos_w, neg_w)
        step = max(1, _BLOCK_ELEMS // m)
        neg_total = float(neg_w.sum())
        diff = pos_w - neg_w
        for a in range(0, f, step):
            b = min(f, a + step)
            d = np.cumsum(diff[self.order[a:b]], axis=1)
            cut_ok = self.cut_ok[a:b]
            dk = d[:, : m - 1]
            d_valid = d[np.arange(b - a), np.maximum(self.valid[a:b] - 1, 0)]
            best_lt = np.where(cut_ok, dk, -np.inf).max(axis=1)
            best_gt = d_valid - np.where(cut_ok, dk, np.inf).min(axis=1)
            best = np.maximum(best_lt, best_gt)
            ok[a:b] = np.isfinite(best)
            score[a:b] = np.where(ok[a:b], best + neg_total, 0.0)
        return AtomFit(score, ok, self, pos_w, neg_w)

    def row_cut(self, row: int, pos_w: FloatArray, neg_w: FloatArray) -> tuple[CmpOp, float, float]:
        """The best cut of one feature with the tie-breaks: widest gap, then `<`, then the lower cut."""
        sv, cut_ok = self.sv[row], self.cut_ok[row]
        d = np.cumsum((pos_w - neg_w)[self.order[row]])
        dk = d[:-1]
        d_valid = d[self.valid[row] - 1] if self.valid[row] > 0 else 0.0
        lt = np.where(cut_ok, dk, -np.inf)
        gt = np.where(cut_ok, d_valid - dk, -np.inf)
        best = max(float(lt.max()), float(gt.max()))
        # a tie in exact arithmetic must be a tie here too (sums of the same weights in other orders)
        tol = 1e-9 * max(1.0, float(pos_w.sum() + neg_w.sum()))
        with np.errstate(invalid="ignore"):
            gap = np.where(cut_ok, sv[1:] - sv[:-1], -1.0)
        g_lt = np.where(lt >= best - tol, gap, -2.0)
        g_gt = np.where(gt >= best - tol, gap, -2.0)
        k_lt, k_gt = int(g_lt.argmax()), int(g_gt.argmax())
        if g_gt[k_gt] > g_lt[k_lt]:
            return (">", float(sv[k_gt]), float(sv[k_gt + 1]))
        return ("<", float(sv[k_lt]), float(sv[k_lt + 1]))


def best_atoms(values: FloatArray, pos_w: FloatArray, neg_w: FloatArray) -> AtomFit:
    """For every row of `values` (features × examples), the best single atom `f < θ` or `f > θ`.

    Exact: the values are sorted and every cut between two consecutive distinct values is scored with
    cumulative sums of the positive and negative weights. NaN compares false both ways, so NaN examples
    are on the false side of every cut. Cuts that leave every example on one side (constant atoms) are
    not considered: they decide nothing a missing rule would not.
    """
    return Presorted.of(values).scan(pos_w, neg_w)


def atom_values(values: FloatArray, op: str, theta: float) -> BoolArray:
    """`values op θ` elementwise, with IEEE NaN semantics (the interpreter's)."""
    with np.errstate(invalid="ignore"):
        if op == "<":
            return values < theta
        if op == "<=":
            return values <= theta
        if op == ">":
            return values > theta
        return values >= theta


def best_partner(masks: BoolArray, logic: Literal["&&", "||"], sorted_values: Presorted, pos: BoolArray,
                 neg: BoolArray, weight: FloatArray) -> tuple[list[AtomFit], FloatArray]:
    """For each candidate first atom (rows of `masks`) and each feature row: the best `A logic (f op θ)`.

    Exact given A: under `&&` the examples where A is false are decided (negatives satisfied), under `||`
    those where A is true are (positives satisfied); the partner is a single-atom scan over the rest, the
    decided examples taking weight 0. Returns a fit per mask and the totals, shape (masks, features).
    """
    fits: list[AtomFit] = []
    totals: list[FloatArray] = []
    for i in range(masks.shape[0]):
        a = masks[i]
        open_ = a if logic == "&&" else ~a
        fixed = float((weight * (neg & ~a)).sum()) if logic == "&&" else float((weight * (pos & a)).sum())
        fit = sorted_values.restrict(open_).scan(weight * (pos & open_), weight * (neg & open_))
        fits.append(fit)
        totals.append(np.where(fit.ok, fit.score + fixed, -np.inf))
    return fits, np.array(totals).reshape(len(fits), sorted_values.features)


def cut_masks(values: FloatArray, pos: BoolArray, neg: BoolArray
              ) -> tuple[BoolArray, list[tuple[CmpOp, float]]]:
    """Every distinct single-atom partition of one feature worth trying as a conjunct or disjunct.

    Only cuts at boundaries between a positive and a negative in sorted order matter: moving θ across
    examples of one label only can be undone by the other atom, so these cuts keep the pair scan exact.
    """
    used = pos | neg
    v = values[used]
    lab = pos[used].astype(np.int8) - neg[used].astype(np.int8)
    finite = ~np.isnan(v)
    uniq = np.unique(v[finite])
    if uniq.size < 2:
        return np.zeros((0, len(values)), dtype=np.bool_), []
    # label class of each distinct value: 1 all positive, -1 all negative, 0 mixed
    idx = np.searchsorted(uniq, v[finite])
    has_pos = np.zeros(uniq.size, dtype=np.bool_)
    has_neg = np.zeros(uniq.size, dtype=np.bool_)
    has_pos[idx[lab[finite] > 0]] = True
    has_neg[idx[lab[finite] < 0]] = True
    cls = np.where(has_pos & ~has_neg, 1, np.where(has_neg & ~has_pos, -1, 0))
    cuts = [k for k in range(1, uniq.size) if not (cls[k] == cls[k - 1] and cls[k] != 0)]
    masks: list[BoolArray] = []
    atoms: list[tuple[CmpOp, float]] = []
    for k in cuts:
        for op in ("<", ">"):
            theta = threshold_for_cut(float(uniq[k - 1]), float(uniq[k]), op)
            masks.append(atom_values(values, op, theta))
            atoms.append((op, theta))
    return np.array(masks, dtype=np.bool_), atoms


# ------------------------------------------------------------------------------------------- z3 MaxSMT
@dataclass(frozen=True)
class LinAtom:
    """Per example i: `lhs[i] op Σ coef·param + offset[i]`, the partial evaluation of one comparison."""

    lhs: FloatArray
    op: CmpOp
    terms: tuple[tuple[str, float], ...]
    offset: FloatArray | None = None


@dataclass(frozen=True)
class BoolLeaf:
    values: BoolArray


@dataclass(frozen=True)
class AndF:
    left: Formula
    right: Formula


@dataclass(frozen=True)
class OrF:
    left: Formula
    right: Formula


@dataclass(frozen=True)
class NotF:
    operand: Formula


Formula = LinAtom | BoolLeaf | AndF | OrF | NotF


@dataclass(frozen=True)
class ParamSolution:
    values: dict[str, float]
    score: float  # satisfied weight
    satisfied: BoolArray
    timed_out: bool


def formula_values(f: Formula, params: dict[str, float]) -> BoolArray:
    """The formula's truth value on every example for concrete parameter values (numpy, IEEE)."""
    match f:
        case LinAtom(lhs=lhs, op=op, terms=terms, offset=offset):
            rhs = np.zeros_like(lhs) if offset is None else offset.copy()
            for name, coef in terms:
                rhs = rhs + coef * params[name]
            with np.errstate(invalid="ignore"):
                cmp = {"<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal}[op]
                return np.asarray(cmp(lhs, rhs), dtype=np.bool_)
        case BoolLeaf(values=values):
            return values
        case AndF(left=a, right=b):
            return formula_values(a, params) & formula_values(b, params)
        case OrF(left=a, right=b):
            return formula_values(a, params) | formula_values(b, params)
        case NotF(operand=a):
            return ~formula_values(a, params)
        case _:
            raise AssertionError(f)


def _margin(lhs: FloatArray) -> float:
    # A quarter of the smallest gap between distinct example values: strict `>` becomes `>=` with a
    # margin no example falls inside, and the final θ is moved mid-gap afterwards anyway.
    u = np.unique(lhs[np.isfinite(lhs)])
    if u.size < 2:
        return 1e-9
    return max(float(np.diff(u).min()) / 4.0, 1e-12)


def _z3_formula(f: Formula, i: int, theta: dict[str, z3.ArithRef], margins: dict[int, float]) -> z3.BoolRef:
    match f:
        case LinAtom(lhs=lhs, op=op, terms=terms, offset=offset):
            x = float(lhs[i])
            if math.isnan(x):
                return z3.BoolVal(False)
            off = 0.0 if offset is None else float(offset[i])
            if math.isinf(x) or math.isinf(off):
                return z3.BoolVal(bool(formula_values(f, dict.fromkeys(theta, 0.0))[i]))
            rhs = z3.Sum([z3.RealVal(coef) * theta[name] for name, coef in terms]) + z3.RealVal(off)
            xv = z3.RealVal(x)
            mg = z3.RealVal(margins[id(f)])
            if op == ">":
                return rhs <= xv - mg
            if op == ">=":
                return rhs <= xv
            if op == "<":
                return rhs >= xv + mg
            return rhs >= xv
        case BoolLeaf(values=values):
            return z3.BoolVal(bool(values[i]))
        case AndF(left=a, right=b):
            return z3.And(_z3_formula(a, i, theta, margins), _z3_formula(b, i, theta, margins))
        case OrF(left=a, right=b):
            return z3.Or(_z3_formula(a, i, theta, margins), _z3_formula(b, i, theta, margins))
        case NotF(operand=a):
            return z3.Not(_z3_formula(a, i, theta, margins))
        case _:
            raise AssertionError(f)


def _atoms(f: Formula) -> list[LinAtom]:
    match f:
        case LinAtom():
            return [f]
        case BoolLeaf():
            return []
        case AndF(left=a, right=b) | OrF(left=a, right=b):
            return _atoms(a) + _atoms(b)
        case NotF(operand=a):
            return _atoms(a)
        case _:
            raise AssertionError(f)


def solve_maxsmt(f: Formula, pos: BoolArray, neg: BoolArray, weight: FloatArray, params: tuple[str, ...], *,
                 timeout: float | None = 10.0, start: dict[str, float] | None = None) -> ParamSolution:
    """Parameter values satisfying the most weight of examples: one soft constraint per example.

    Deterministic: fixed seeds and a fixed constraint order. On timeout z3's answer is not trusted; the
    result says `timed_out` and falls back to `start` (or zeros), scored honestly on the examples.
    """
    z3.set_param("smt.random_seed", 0)
    z3.set_param("sat.random_seed", 0)
    opt = z3.Optimize()
    # The budget is z3's deterministic resource counter, so the answer does not depend on the machine's
    # load; the wall clock (three times the budget) only stops runaway calls.
    hard_stop = None if timeout is None else 3.0 * timeout
    if timeout is not None:
        opt.set("rlimit", max(1, int(timeout * RLIMIT_PER_SECOND)))
    theta = {name: z3.Real(name) for name in params}
    margins = {id(a): _margin(a.lhs) for a in _atoms(f)}
    began = time.monotonic()
    for k, i in enumerate(np.flatnonzero(pos | neg)):
        if hard_stop is not None and k % 256 == 255 and time.monotonic() - began > hard_stop:
            return _scored(f, pos, neg, weight, dict(start) if start is not None
                           else dict.fromkeys(params, 0.0), timed_out=True)
        want = _z3_formula(f, int(i), theta, margins)
        opt.add_soft(want if pos[i] else z3.Not(want), repr(float(weight[i])))
    if hard_stop is not None:
        opt.set("timeout", max(1, int((hard_stop - (time.monotonic() - began)) * 1000)))
    result = check(opt)
    if result != z3.sat:
        values = dict(start) if start is not None else dict.fromkeys(params, 0.0)
        return _scored(f, pos, neg, weight, values, timed_out=True)
    model = opt.model()
    values = {}
    for name in params:
        v = model.eval(theta[name], model_completion=True)
        frac = v.as_fraction()
        values[name] = float(frac.numerator) / float(frac.denominator) if frac.denominator else 0.0
    values = recenter(f, pos, neg, weight, values)
    return _scored(f, pos, neg, weight, values, timed_out=False)


def _scored(f: Formula, pos: BoolArray, neg: BoolArray, weight: FloatArray, values: dict[str, float], *,
            timed_out: bool) -> ParamSolution:
    truth = formula_values(f, values)
    sat = (pos & truth) | (neg & ~truth)
    return ParamSolution(values, float((weight * sat).sum()), sat, timed_out)


def recenter(f: Formula, pos: BoolArray, neg: BoolArray, weight: FloatArray,
             values: dict[str, float]) -> dict[str, float]:
    """Move each parameter to a short decimal mid-way between its nearest breakpoints, keeping decisions.

    A breakpoint of θ is where some example's comparison flips with the other parameters held fixed;
    any θ strictly between the two nearest ones makes the same decision on every example.
    """
    out = dict(values)
    atoms = _atoms(f)
    for name in sorted(out):
        before = formula_values(f, out)
        points: list[FloatArray] = []
        for a in atoms:
            coef = sum(c for n, c in a.terms if n == name)
            if coef == 0:
                continue
            rest = np.zeros_like(a.lhs) if a.offset is None else a.offset.copy()
            for n, c in a.terms:
                if n != name:
                    rest = rest + c * out[n]
            with np.errstate(all="ignore"):
                points.append((a.lhs - rest) / coef)
        if not points:
            continue
        bp = np.concatenate(points)
        bp = bp[np.isfinite(bp)]
        cur = out[name]
        below, above = bp[bp < cur], bp[bp > cur]
        lo = float(below.max()) if below.size else -math.inf
        hi = float(above.min()) if above.size else math.inf
        if np.any(bp == cur):
            continue  # sits on a breakpoint: moving it would change a decision
        cand = short_between(lo, hi)
        trial = {**out, name: cand}
        if lo < cand < hi and np.array_equal(formula_values(f, trial), before):
            out[name] = cand
    return out


def single_atom_z3(values: FloatArray, op: CmpOp, pos: BoolArray, neg: BoolArray, weight: FloatArray, *,
                   timeout: float | None = 10.0) -> ParamSolution:
    """`values op θ` solved by z3 alone (the cross-check of best_atoms, and its benchmark)."""
    return solve_maxsmt(LinAtom(values, op, (("theta", 1.0),)), pos, neg, weight, ("theta",), timeout=timeout)


__all__ = [
    "AndF",
    "AtomFit",
    "BoolLeaf",
    "Formula",
    "LinAtom",
    "NotF",
    "OrF",
    "ParamSolution",
    "Presorted",
    "atom_values",
    "best_atoms",
    "best_partner",
    "cut_masks",
    "formula_values",
    "recenter",
    "short_between",
    "single_atom_z3",
    "solve_maxsmt",
    "threshold_for_cut",
]
