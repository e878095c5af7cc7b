"""Predicate synthesis: best-first search over `&&`/`||` combinations of threshold atoms and bool inputs."""

from __future__ import annotations

import multiprocessing
import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from idipsc import ir
from idipsc.synth import params as P
from idipsc.synth.enumerate import FeatureSet
from idipsc.synth.render import param_name, render

BoolArray = npt.NDArray[np.bool_]
FloatArray = npt.NDArray[np.float64]
Logic = Literal["&&", "||"]

FIRST_FEATURES = 4  # numeric features whose cuts seed two-atom predicates (best single scores first)
CUTS_PER_FEATURE = 3  # label-boundary cuts of each seed feature tried as the first atom
BEAM = 3  # two-atom predicates extended to three
BATCH = 8  # partner scans between two updates of the bound
NESTED = 1  # best single atoms tried as `A || (B op C)` / `A && (B op C)`
NESTED_FEATURES, NESTED_CUTS = 2, 2  # the (smaller) seeding of the pair search inside
# Each atom beyond the first must satisfy this share of the total weight more to be worth it: without
# it the search spends its atoms on label noise (a few flipped examples each).
ATOM_COST = 0.002
ATOM_COST_EXAMPLES = 2.0  # … and at least this many (mean-weight) examples
# Positives this rare (as a share of the negatives' weight) also seed the search with balanced-weight filters.
BALANCE_BELOW = 0.25
Z3_POLISH_LIMIT = 300  # examples up to which z3 re-solves all thresholds of the winner jointly (slow beyond)


@dataclass(frozen=True)
class SynthResult:
    pred: ir.Expr  # typed IR predicate; thresholds are ParamRef nodes
    params: tuple[ir.Param, ...]  # new params (name, dim, default = the threshold) referenced by pred
    score: float  # weighted share of examples satisfied (positives true, negatives false)
    satisfied: BoolArray  # bool mask over the given examples
    text: str  # the predicate as .asp source (params by name)
    timed_out: bool


@dataclass(frozen=True)
class _Atom:
    feature: int  # row of FeatureSet.values, or -1 - i for FeatureSet.bools[i]
    op: P.CmpOp | None
    theta: float | None
    mask: BoolArray = field(compare=False)  # truth over the used examples


@dataclass(frozen=True)
class _Cand:
    """A predicate as a left-deep chain: atoms[0] logic[0] atoms[1] logic[1] atoms[2] …"""

    atoms: tuple[_Atom, ...]
    logic: tuple[Logic, ...]
    score: float

    def truth(self) -> BoolArray:
        return _combine([a.mask for a in self.atoms], self.logic)


def _combine(masks: list[BoolArray], logic: tuple[Logic, ...]) -> BoolArray:
    out = masks[0]
    for op, m in zip(logic, masks[1:], strict=True):
        out = (out & m) if op == "&&" else (out | m)
    return out


class _Search:
    def __init__(self, features: FeatureSet, pos: BoolArray, neg: BoolArray, weight: FloatArray,
                 deadline: float | None, jobs: int, *, cache: bool = True) -> None:
        self.fs = features
        self.full = (pos, neg, weight)
        used = pos | neg
        self.used = np.flatnonzero(used)
        self.V, self.sorted = _presorted(features, used, cache)
        self.pos, self.neg = pos[self.used], neg[self.used]
        self.w = weight[self.used].astype(np.float64)
        self.total = float(self.w.sum())
        self.tol = 1e-9 * max(1.0, self.total)
        self.cost = max(ATOM_COST * self.total, ATOM_COST_EXAMPLES * self.total / max(1, len(self.used)))
        self.deadline = deadline
        self.jobs = max(1, jobs)
        self.timed_out = False
        self.depth = {i: d for i, d in enumerate(features.depths)}
        self.best: _Cand | None = None
        self.pool: Any = None  # multiprocessing.Pool forked with this search as _WORKER, made on first use

    def close(self) -> None:
        if self.pool is not None:
            self.pool.close()
            self.pool.join()
            self.pool = None

    # ------------------------------------------------------------------ bookkeeping
    def out_of_time(self) -> bool:
        if self.deadline is not None and time.monotonic() > self.deadline:
            self.timed_out = True
        return self.timed_out

    def score_of(self, truth: BoolArray) -> float:
        return float((self.w * ((self.pos & truth) | (self.neg & ~truth))).sum())

    def key(self, c: _Cand) -> tuple[float, int, int, tuple[int, ...]]:
        # Higher score, then fewer atoms, then shallower features, then enumeration order (bools last).
        depth = sum(self.depth.get(a.feature, 0) for a in c.atoms)
        order = tuple(a.feature if a.feature >= 0 else len(self.depth) - a.feature for a in c.atoms)
        return (-round(self.merit(c.score, len(c.atoms)) / self.tol), len(c.atoms), depth, order)

    def merit(self, score: float, n_atoms: int) -> float:
        return score - self.cost * (n_atoms - 1)

    def offer(self, c: _Cand) -> None:
        if self.best is None or self.key(c) < self.key(self.best):
            self.best = c

    def cannot_win(self, bound: float, n_atoms: int) -> bool:
        """The score bound: a branch whose optimistic score cannot beat the best so far is cut."""
        if self.best is None:
            return False
        mine, theirs = self.merit(bound, n_atoms), self.merit(self.best.score, len(self.best.atoms))
        if mine < theirs - self.tol:
            return True
        return mine <= theirs + self.tol and n_atoms > len(self.best.atoms)

    def atom(self, feature: int, op: P.CmpOp, theta: float) -> _Atom:
        return _Atom(feature, op, theta, P.atom_values(self.V[feature], op, theta))

    # ------------------------------------------------------------------ stages
    def singles(self, first: int = FIRST_FEATURES, cuts: int = CUTS_PER_FEATURE) -> list[_Atom]:
        fit = self.sorted.scan(self.w * self.pos, self.w * self.neg)
        for i, b in enumerate(self.fs.bools):
            mask = b.values[self.used]
            self.offer(_Cand((_Atom(-1 - i, None, None, mask),), (), self.score_of(mask)))
        ranked = sorted((i for i in range(len(self.V)) if fit.ok[i]),
                        key=lambda i: (-round(float(fit.score[i]) / self.tol), self.depth[i], i))
        for i in ranked[:1]:
            a = self.atom(i, fit.op(i), fit.theta(i))
            self.offer(_Cand((a,), (), self.score_of(a.mask)))
        seeds = [_Atom(-1 - i, None, None, b.values[self.used]) for i, b in enumerate(self.fs.bools)]
        for i in ranked[:first]:
            seeds.append(self.atom(i, fit.op(i), fit.theta(i)))
            seeds += self.cut_seeds(i, cuts)
        # With rare positives (a switch among thousands of stays) no single atom beats "false" by count,
        # and the ranking above is noise; the first atom of a good conjunction is a filter that keeps the
        # positives and drops most negatives. Ranking by balanced weights finds those filters.
        pos_total, neg_total = float((self.w * self.pos).sum()), float((self.w * self.neg).sum())
        if 0.0 < pos_total < BALANCE_BELOW * neg_total:
            bal = self.sorted.scan(self.w * self.pos * (neg_total / pos_total), self.w * self.neg)
            have = set(ranked[:first])
            filters = sorted((i for i in range(len(self.V)) if bal.ok[i] and i not in have),
                             key=lambda i: (-round(float(bal.score[i]) / self.tol), self.depth[i], i))
            for i in filters[:first]:
                seeds.append(self.atom(i, bal.op(i), bal.theta(i)))
                seeds += self.cut_seeds(i, cuts)
        return seeds

    def cut_seeds(self, i: int, cuts: int) -> list[_Atom]:
        """`cuts` atoms of feature i at label boundaries spread over its range."""
        masks, atoms = P.cut_masks(self.V[i], self.pos, self.neg)
        pick = np.linspace(0, len(atoms) - 1, num=min(cuts, len(atoms))).round().astype(int)
        return [_Atom(i, atoms[j][0], atoms[j][1], masks[j]) for j in sorted(set(pick.tolist()))]

    def extend(self, bases: list[_Cand]) -> list[_Cand]:
        """Each base `B` extended to `B && A` and `B || A` with the best partner atom A (exact given B)."""
        tasks: list[tuple[_Cand, Logic]] = []
        for base in bases:
            truth = base.truth()
            for logic in ("&&", "||"):
                bound = (float((self.w * (self.pos & truth)).sum() + (self.w * self.neg).sum())
                         if logic == "&&" else
                         float((self.w * self.pos).sum() + (self.w * (self.neg & ~truth)).sum()))
                if not self.cannot_win(bound, len(base.atoms) + 1):
                    tasks.append((base, logic))
        found: list[_Cand] = []
        step = BATCH  # not a function of jobs: the bound then cuts the same branches for any jobs
        for start in range(0, len(tasks), step):
            if self.out_of_time():
                break
            batch = [t for t in tasks[start:start + step]]
            results = _run_partners(self, [(t[0].truth(), t[1]) for t in batch])
            for (base, logic), (row, op, theta, score) in zip(batch, results, strict=True):
                if row < 0:
                    continue
                a = self.atom(row, op, theta)
                c = _Cand((*base.atoms, a), (*base.logic, logic), score)
                c = _Cand(c.atoms, c.logic, self.score_of(c.truth()))
                found.append(c)
                self.offer(c)
        return found

    def partner(self, truth: BoolArray, logic: Logic) -> tuple[int, P.CmpOp, float, float]:
        fits, all_totals = P.best_partner(truth[None, :], logic, self.sorted, self.pos, self.neg, self.w)
        fit, totals = fits[0], all_totals[0]
        if totals.size == 0 or not np.isfinite(totals).any():
            return (-1, "<", 0.0, -np.inf)
        best = float(totals.max())
        rows = np.flatnonzero(totals >= best - self.tol)
        row = int(min(rows.tolist(), key=lambda i: (self.depth[i], i)))
        return (row, fit.op(row), fit.theta(row), float(totals[row]))

    def nested(self, seeds: list[_Atom]) -> None:
        """`A || (B op C)` and `A && (B op C)`: the best pair on the examples the first atom leaves open.

        A greedy chain cannot find these when `B op C` alone scores poorly (a door rule beside a distance
        rule), so for the best single atoms the pair is searched afresh on the undecided examples.
        """
        if self.best is not None and self.best.score >= self.total - self.tol:
            return  # nothing left to gain
        singles = sorted((_Cand((a,), (), self.score_of(a.mask)) for a in seeds), key=self.key)[:NESTED]
        pos, neg, w = self.full
        for first in singles:
            a = first.atoms[0]
            logics: tuple[Logic, ...] = ("||", "&&")
            for logic in logics:
                if self.out_of_time():
                    return
                truth = a.mask
                bound = (float((self.w * self.pos).sum() + (self.w * (self.neg & ~truth)).sum())
                         if logic == "||" else
                         float((self.w * (self.pos & truth)).sum() + (self.w * self.neg).sum()))
                if self.cannot_win(bound, 3):
                    continue
                open_ = np.zeros(len(pos), dtype=np.bool_)
                open_[self.used] = ~truth if logic == "||" else truth
                # serial: the worker pool serves this search's own examples only
                sub = _Search(self.fs, pos & open_, neg & open_, w, self.deadline, 1, cache=False)
                if not (sub.pos.any() and sub.neg.any()):
                    continue
                sub_seeds = sub.singles(NESTED_FEATURES, NESTED_CUTS)
                sub.extend([_Cand((s,), (), sub.score_of(s.mask)) for s in sub_seeds])
                self.timed_out |= sub.timed_out
                if sub.best is None or len(sub.best.atoms) != 2:
                    continue
                atoms = (*(self.lift(x) for x in sub.best.atoms), a)
                chain: tuple[Logic, ...] = (*sub.best.logic, logic)
                c = _Cand(atoms, chain, self.score_of(_combine([x.mask for x in atoms], chain)))
                self.offer(self.refine(c))

    def lift(self, a: _Atom) -> _Atom:
        """An atom of a sub-search, its truth over this search's examples."""
        if a.feature < 0:
            return _Atom(a.feature, None, None, self.fs.bools[-1 - a.feature].values[self.used])
        assert a.op is not None and a.theta is not None
        return self.atom(a.feature, a.op, a.theta)

    def refine(self, c: _Cand) -> _Cand:
        """Coordinate ascent: re-solve each threshold exactly with the other atoms fixed, until stable."""
        for _ in range(4):
            improved = False
            for k, a in enumerate(c.atoms):
                if a.feature < 0 or self.out_of_time():
                    continue
                masks = [x.mask for x in c.atoms]
                label = self.pos
                t_true = _combine([*masks[:k], np.ones_like(label), *masks[k + 1:]], c.logic)
                t_false = _combine([*masks[:k], np.zeros_like(label), *masks[k + 1:]], c.logic)
                s_true = (self.pos & t_true) | (self.neg & ~t_true)
                s_false = (self.pos & t_false) | (self.neg & ~t_false)
                fixed = float((self.w * (s_true & s_false)).sum())
                fit = P.best_atoms(self.V[a.feature][None, :], self.w * (s_true & ~s_false),
                                   self.w * (s_false & ~s_true))
                if not fit.ok[0] or fit.score[0] + fixed <= c.score + self.tol:
                    continue
                new = self.atom(a.feature, fit.op(0), fit.theta(0))
                atoms = (*c.atoms[:k], new, *c.atoms[k + 1:])
                c = _Cand(atoms, c.logic, self.score_of(_combine([x.mask for x in atoms], c.logic)))
                improved = True
            if not improved:
                break
        return c

    def polish(self, c: _Cand) -> _Cand:
        """z3 MaxSMT over all thresholds of the winner at once (the general path), kept if it is better."""
        numeric = [a for a in c.atoms if a.feature >= 0]
        if len(numeric) < 2 or len(self.used) > Z3_POLISH_LIMIT or self.out_of_time():
            return c
        names = tuple(f"t{k}" for k in range(len(c.atoms)))
        leaves: list[P.Formula] = []
        for k, a in enumerate(c.atoms):
            if a.feature < 0:
                leaves.append(P.BoolLeaf(a.mask))
            else:
                assert a.op is not None
                leaves.append(P.LinAtom(self.V[a.feature], a.op, ((names[k], 1.0),)))
        formula = leaves[0]
        for op, leaf in zip(c.logic, leaves[1:], strict=True):
            formula = P.AndF(formula, leaf) if op == "&&" else P.OrF(formula, leaf)
        start = {names[k]: float(a.theta) for k, a in enumerate(c.atoms) if a.theta is not None}
        budget = 5.0 if self.deadline is None else max(0.05, min(5.0, self.deadline - time.monotonic()))
        sol = P.solve_maxsmt(formula, self.pos, self.neg, self.w,
                             tuple(names[k] for k, a in enumerate(c.atoms) if a.feature >= 0),
                             timeout=budget, start=start)
        if sol.timed_out:
            self.timed_out = True
            return c
        if sol.score <= c.score + self.tol:
            return c
        if not all(self.sorted.admits(a.feature, sol.values[names[k]])
                   for k, a in enumerate(c.atoms) if a.feature >= 0):
            return c  # z3 is free to cut where the scans refuse to (an edge, or between noise-close values)
        atoms = tuple(a if a.feature < 0 else self.atom(a.feature, a.op or "<", sol.values[names[k]])
                      for k, a in enumerate(c.atoms))
        return _Cand(atoms, c.logic, self.score_of(_combine([a.mask for a in atoms], c.logic)))


# The last few (features, used examples) sorted: every target of one source action is searched on the same
# examples, and sorting thousands of feature rows is the largest fixed cost of a search. Other subsets (the
# folds of a held-out check, other sources) are cut from the features sorted once over every example, when
# that fits in FULL_SORT_LIMIT values. The FeatureSet is kept in each entry so that its id cannot be reused
# while the entry lives.
_SORT_CACHE: list[tuple[FeatureSet, bytes, FloatArray, P.Presorted]] = []
_FULL_SORT: list[tuple[FeatureSet, P.Presorted]] = []
FULL_SORT_LIMIT = 10_000_000  # values (features × examples): 160 MB of order and sorted values at most


def _full_sort(features: FeatureSet) -> P.Presorted | None:
    if features.values.size > FULL_SORT_LIMIT:
        return None
    for fs, srt in _FULL_SORT:
        if fs is features:
            return srt
    srt = P.Presorted.of(features.values)
    _FULL_SORT[:] = [(features, srt)]
    return srt


def _presorted(features: FeatureSet, used: BoolArray, cache: bool) -> tuple[FloatArray, P.Presorted]:
    v = np.ascontiguousarray(features.values[:, np.flatnonzero(used)])
    if not cache:
        return v, P.Presorted.of(v)
    key = np.packbits(used).tobytes()
    for fs, k, cached_v, srt in _SORT_CACHE:
        if fs is features and k == key:
            return cached_v, srt
    full = _full_sort(features)
    srt = P.Presorted.of(v) if full is None else full.subset(used)
    _SORT_CACHE.insert(0, (features, key, v, srt))
    del _SORT_CACHE[2:]
    return v, srt


# The search state a forked worker inherits (set just before the pool starts, so nothing large is pickled).
_WORKER: _Search | None = None


def _partner_task(task: tuple[BoolArray, Logic]) -> tuple[int, P.CmpOp, float, float]:
    assert _WORKER is not None
    return _WORKER.partner(*task)


def _run_partners(search: _Search, tasks: list[tuple[BoolArray, Logic]]
                  ) -> list[tuple[int, P.CmpOp, float, float]]:
    """Partner scans in order; with jobs > 1 over forked processes (same results, same order)."""
    global _WORKER
    if search.jobs == 1 or len(tasks) < 2:
        return [search.partner(*t) for t in tasks]
    if search.pool is None:
        _WORKER = search
        try:
            search.pool = multiprocessing.get_context("fork").Pool(search.jobs)
        finally:
            _WORKER = None
    result: list[tuple[int, P.CmpOp, float, float]] = search.pool.map(_partner_task, tasks, chunksize=1)
    return result


def synthesize_predicate(features: FeatureSet, positive: np.ndarray, negative: np.ndarray,
                         weight: np.ndarray, *, max_atoms: int = 3, param_prefix: str = "p",
                         taken_names: frozenset[str] = frozenset(), deadline: float | None = None,
                         jobs: int = 1) -> SynthResult:
    """The best predicate of up to `max_atoms` atoms on the examples marked positive or negative.

    `deadline` is a `time.monotonic()` instant; past it the best predicate so far is returned with
    `timed_out` set. The result does not depend on `jobs`.
    """
    with SizedSearch(features, positive, negative, weight, param_prefix=param_prefix, taken_names=taken_names,
                     deadline=deadline, jobs=jobs) as search:
        return search.best(max_atoms)


class SizedSearch:
    """One predicate search run stage by stage (single atoms, pairs, triples), so that the best predicate of
    at most 1, 2 and 3 atoms can each be read from it: `best(n)` is what `synthesize_predicate(max_atoms=n)`
    returns, and reading 1, 2, 3 in turn runs each stage once (a size chosen on held-out folds asks for
    every size on every fold). A context manager: it may hold worker processes."""

    def __init__(self, features: FeatureSet, positive: np.ndarray, negative: np.ndarray, weight: np.ndarray, *,
                 param_prefix: str = "p", taken_names: frozenset[str] = frozenset(),
                 deadline: float | None = None, jobs: int = 1) -> None:
        pos = np.asarray(positive, dtype=np.bool_)
        neg = np.asarray(negative, dtype=np.bool_) & ~pos
        w = np.asarray(weight, dtype=np.float64)
        self._s = _Search(features, pos, neg, w, deadline, jobs)
        self._full = (features, pos, neg, w, param_prefix, taken_names)
        self._stages = 0  # stages run: 1 singles, 2 pairs, 3 triples and nested pairs
        self._stopped = False  # out of time, or nothing to extend: later stages find nothing
        self._seeds: list[_Atom] = []
        self._pairs: list[_Cand] = []

    def __enter__(self) -> SizedSearch:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._s.close()

    def _advance(self) -> None:
        s = self._s
        if self._stages == 0:
            self._seeds = s.singles()
            self._stopped = s.out_of_time() or s.best is None
        elif self._stages == 1:
            bases = [_Cand((a,), (), s.score_of(a.mask)) for a in self._seeds]
            pairs = s.extend(bases)
            self._pairs = [s.refine(c) for c in sorted(pairs, key=s.key)[:BEAM]]
            for c in self._pairs:
                s.offer(c)
            self._stopped = s.out_of_time()
        else:
            triples = s.extend(sorted(self._pairs, key=s.key)[:BEAM])
            for c in sorted(triples, key=s.key)[:BEAM]:
                s.offer(s.refine(c))
            s.nested(self._seeds)
        self._stages += 1

    def best(self, max_atoms: int) -> SynthResult:
        """The best predicate of at most `max_atoms` atoms, its thresholds polished jointly by z3."""
        s = self._s
        while self._stages < min(max(1, max_atoms), 3) and not (self._stages and self._stopped):
            self._advance()
        chosen, timed_out = s.best, s.timed_out
        if chosen is not None:
            # polished apart from the search: a later stage must see what a search of more atoms would
            before = s.timed_out
            polished = s.polish(chosen)
            timed_out, s.timed_out = s.timed_out, before
            if s.key(polished) < s.key(chosen):
                chosen = polished
        return _result(s, chosen, timed_out, *self._full)


def _result(s: _Search, best: _Cand | None, timed_out: bool, features: FeatureSet, pos: BoolArray, neg: BoolArray,
            w: FloatArray, prefix: str, taken: frozenset[str]) -> SynthResult:
    n = len(pos)
    if best is None:
        truth = np.zeros(n, dtype=np.bool_)
        sat = neg.copy()
        total = float((w * (pos | neg)).sum())
        return SynthResult(ir.Const(False, ir.BOOL), (), float((w * sat).sum()) / total if total else 1.0,
                           sat, "false", timed_out)
    names = set(taken)
    new_params: list[ir.Param] = []
    parts: list[ir.Expr] = []
    for a in best.atoms:
        if a.feature < 0:
            parts.append(features.bools[-1 - a.feature].expr)
            continue
        expr = features.exprs[a.feature]
        assert a.op is not None and a.theta is not None
        name = param_name(prefix, expr, names)
        names.add(name)
        new_params.append(ir.Param(name, expr.type.dim, a.theta))
        parts.append(ir.Compare(a.op, expr, ir.ParamRef(name, ir.Type("num", expr.type.dim))))
    pred = parts[0]
    for op, part in zip(best.logic, parts[1:], strict=True):
        pred = ir.Logic(op, pred, part)
    full_truth = np.zeros(n, dtype=np.bool_)
    full_truth[s.used] = best.truth()
    truth = full_truth
    sat = (pos & truth) | (neg & ~truth)
    total = float((w * (pos | neg)).sum())
    score = float((w * sat).sum()) / total if total else 1.0
    return SynthResult(pred, tuple(new_params), score, sat, render(pred), timed_out)


__all__ = ["SizedSearch", "SynthResult", "synthesize_predicate"]
