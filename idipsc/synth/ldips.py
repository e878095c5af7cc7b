"""LDIPS: a whole policy from demonstrations (one predicate per observed switch), and sketch filling.

Two objectives choose the lines. `examples` (the library's default, which the paper's experiments use)
counts examples. `switches` (what `idipsc synth` runs) is made for recordings that are long runs of one
action and a few switches: a line is scored in switches it makes right and wrong (objective.line_events),
every choice (which predicate, how many atoms, whether the line is worth having at all) is checked on
demonstrations it was not fitted to (leave one file out when several files are given, else folds of
episodes), thresholds sit in the middle of the gap between the nearest examples they must accept and
reject, and guarded features (an empty sensor slot) are written `guard && atom`.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Literal, assert_never

import numpy as np
import numpy.typing as npt

from idipsc import ir
from idipsc.analysis import vector
from idipsc.analysis.episodes import EpisodeOrder, episode_order
from idipsc.analysis.lenient import SYNTH_LENIENCY, LateStays
from idipsc.analysis.localize import Segments, demo_segments
from idipsc.demos.examples import Examples, IntArray
from idipsc.domain import Domain
from idipsc.pipeline import Compilation
from idipsc.printer import format_text
from idipsc.resources import stdlib_path
from idipsc.synth import objective
from idipsc.synth import params as P
from idipsc.synth.enumerate import FeatureSet
from idipsc.synth.objective import SWITCH_WINDOW, LineEvents
from idipsc.synth.predicates import SynthResult, synthesize_predicate
from idipsc.synth.render import feature_slug, fresh_name, literal, param_decl, render
from idipsc.units import format_dim

BoolArray = npt.NDArray[np.bool_]
FloatArray = npt.NDArray[np.float64]


class SketchError(ValueError):
    """A sketch this module cannot fill (e.g. a parameter hole inside a non-linear expression)."""


@dataclass(frozen=True)
class RuleReport:
    """One synthesized (or filled) `to` line: what it says and how it does on the examples reaching it."""

    source: str
    target: str
    text: str
    score: float  # weighted share of the reaching examples the line decides right
    positives: int
    negatives: int
    kept: bool  # False: no predicate beat leaving the line out ("stay" there)
    timed_out: bool = False
    # the `switches` objective only: switches on the examples it was fitted to, and on those it was not
    fitted: LineEvents | None = None
    held_out: LineEvents | None = None
    margins: tuple[tuple[str, float], ...] = ()  # per threshold: its distance to the nearest example it decides


@dataclass(frozen=True)
class SynthOutput:
    text: str  # the .asp source
    rules: tuple[RuleReport, ...]
    timed_out: bool
    params: tuple[ir.Param, ...] = field(default=())


@dataclass(frozen=True)
class Options:
    max_atoms: int = 3
    deadline: float | None = None  # time.monotonic() instant for the whole run
    call_timeout: float | None = None  # seconds per predicate search
    jobs: int = 1
    leniency: int = SYNTH_LENIENCY  # steps before a switch whose "stay" labels do not count against it
    objective: Literal["examples", "switches"] = "examples"
    switch_window: int = SWITCH_WINDOW  # ±steps within which a switch counts as caught

    def call_deadline(self) -> float | None:
        ends = [d for d in (self.deadline, None if self.call_timeout is None
                            else time.monotonic() + self.call_timeout) if d is not None]
        return min(ends) if ends else None


def _slug(action: str) -> str:
    return re.sub(r"[^a-z0-9_]", "", action.lower()) or "p"


# A line must satisfy this much more weight than leaving it out (in units of the mean example weight, and
# as a share of the examples that reach it): a switch seen once or twice is label noise or a memorized
# moment, and a line that fires on it only lowers the policy's agreement on new demonstrations.
MIN_LINE_GAIN_EXAMPLES = 1.0
MIN_LINE_GAIN_SHARE = 0.002


def _need(used: BoolArray, w: FloatArray) -> float:
    total = float((w * used).sum())
    return max(MIN_LINE_GAIN_EXAMPLES * total / max(1, int(used.sum())), MIN_LINE_GAIN_SHARE * total)


def _share(mask: BoolArray, used: BoolArray, w: FloatArray) -> float:
    total = float((w * used).sum())
    return float((w * mask).sum()) / total if total else 0.0


def _can_gain(pos: BoolArray, reach: BoolArray, w: FloatArray) -> bool:
    """Whether even a perfect line (every positive, no negative) would gain enough to be kept."""
    return float((w * pos).sum()) > _need(reach, w)


def _beats_false(res: SynthResult, neg: BoolArray, pos: BoolArray, w: FloatArray) -> bool:
    """Whether the line does clearly better than no line at all (which is right on every negative)."""
    used = pos | neg
    total = float((w * used).sum())
    return total > 0 and res.score * total > float((w * neg).sum()) + _need(used, w)


def synthesize_policy(examples: Examples, features: FeatureSet, opts: Options, groups: IntArray | None = None
                      ) -> tuple[list[tuple[str, str, SynthResult]], list[RuleReport], bool]:
    """Rules in first-match order, per source action in domain order.

    With `opts.objective == "switches"` see `_Sequential`; `groups` (the demonstration file of each
    example) then sets the validation folds (`validation_folds`).

    As LDIPS does, each observed switch a1 → a2 first gets a predicate of its own on all examples of a1;
    the lines are ordered by that score (the most reliable first, then domain order: a specific case such
    as Pass must come before the general Follow it lies within), and each later line is learned again on
    the examples that still reach it (no earlier line of a1 fired on them), as the policy will run it.
    """
    if opts.objective == "switches":
        return _Sequential(examples, features, opts, validation_folds(examples, groups)[0]).policy()
    actions = examples.domain.actions
    taken: set[str] = set()
    rules: list[tuple[str, str, SynthResult]] = []
    reports: list[RuleReport] = []
    timed_out = False
    w = examples.weight
    late = LateStays(examples, opts.leniency)

    def negatives(reach: BoolArray, a: int, b: int) -> BoolArray:
        out: BoolArray = reach & (examples.next != b) & ~late(a, b)
        return out

    def learn(reach: BoolArray, a: int, b: int, max_atoms: int) -> SynthResult:
        pos = reach & (examples.next == b)
        return synthesize_predicate(features, pos, negatives(reach, a, b), w, max_atoms=max_atoms,
                                    param_prefix=_slug(actions[b]), taken_names=frozenset(taken),
                                    deadline=opts.call_deadline(), jobs=opts.jobs)

    for a, src in enumerate(actions):
        reach = examples.prev == a
        targets = [b for b in range(len(actions)) if b != a and bool((reach & (examples.next == b)).any())]
        if opts.deadline is not None and time.monotonic() > opts.deadline:
            timed_out = True
            break
        # a switch whose every example caught without a false positive would not gain enough is noise
        hopeless = [b for b in targets if not _can_gain(reach & (examples.next == b), reach, w)]
        for b in hopeless:
            pos = reach & (examples.next == b)
            reports.append(RuleReport(src, actions[b], "false", 1.0 - _share(pos, reach, w),
                                      int(pos.sum()), int((reach & ~pos).sum()), False))
        targets = [b for b in targets if b not in hopeless]
        first = {b: learn(reach, a, b, opts.max_atoms) for b in targets}
        timed_out |= any(r.timed_out for r in first.values())
        for k, b in enumerate(sorted(targets, key=lambda b: (-round(first[b].score, 9), b))):
            if k and opts.deadline is not None and time.monotonic() > opts.deadline:
                timed_out = True
                break
            pos = reach & (examples.next == b)
            neg = negatives(reach, a, b)
            res = first[b] if k == 0 else learn(reach, a, b, opts.max_atoms)
            timed_out |= res.timed_out
            kept = bool(pos.any()) and _beats_false(res, neg, pos, w)
            reports.append(RuleReport(src, actions[b], res.text, res.score, int(pos.sum()), int(neg.sum()),
                                      kept, res.timed_out))
            if not kept:
                continue
            taken.update(p.name for p in res.params)
            rules.append((src, actions[b], res))
            fired = np.asarray(vector.eval_expr(res.pred, examples, {p.name: float(p.default or 0.0)
                                                                       for p in res.params}), dtype=np.bool_)
            reach = reach & ~fired
    return rules, reports, timed_out


# ------------------------------------------------------------------------------- sequential objective
def validation_folds(examples: Examples, groups: IntArray | None) -> tuple[list[npt.NDArray[np.bool_]], str]:
    """The folds choices are checked on, and how the report names them: one per file when several files
    are given (leave one file out), else objective.FOLDS folds of whole episodes, else none."""
    if groups is not None and len(np.unique(groups)) > 1:
        folds = objective.file_folds(groups)
        return folds, f"leave-one-file-out over {len(folds)} files"
    folds = objective.episode_folds(examples.episode)
    if len(folds) > 1:
        return folds, f"{len(folds)} folds of whole episodes"
    return [], "not validated (one episode): chosen on the examples fitted to"


@dataclass(frozen=True)
class _Line:
    """One candidate line, fitted on all examples, with what it does in switches."""

    res: SynthResult
    fire: npt.NDArray[np.bool_]  # its predicate on every example
    atoms: int
    fitted: LineEvents
    held_out: LineEvents | None
    margins: tuple[tuple[str, float], ...]

    def merit(self) -> float:
        """Switches gained on the data that judge it (held out when there is some), less the atoms' price."""
        events = self.fitted if self.held_out is None else self.held_out
        return events.gain - objective.atom_price(events.demonstrated) * self.atoms

    def kept(self) -> bool:
        events = self.fitted if self.held_out is None else self.held_out
        return events.gain > 0 and self.merit() >= -1e-9


class _Sequential:
    """Lines chosen by switches (objective.line_events) and checked on data they were not fitted to.

    Per source action a, as LDIPS does, every demonstrated a → b gets a line; for each, 1 … max_atoms atoms
    are tried, each fitted with objective.switch_weights and scored on the folds it was not fitted to, and
    the one that gains most switches there for its atoms is kept if it gains at all. Lines are then ordered
    by what they gain (the most first), and each later one is learned again on what still reaches it.
    """

    def __init__(self, examples: Examples, features: FeatureSet, opts: Options,
                 folds: list[npt.NDArray[np.bool_]]) -> None:
        self.ex, self.fs, self.opts, self.folds = examples, features, opts, folds
        self.eo: EpisodeOrder = episode_order(examples)
        self.seg: Segments = demo_segments(examples, self.eo)
        self.late = LateStays(examples, opts.leniency)
        self.names: set[str] = set()
        self.timed_out = False

    def out_of_time(self) -> bool:
        if self.opts.deadline is not None and time.monotonic() > self.opts.deadline:
            self.timed_out = True
        return self.timed_out

    def policy(self) -> tuple[list[tuple[str, str, SynthResult]], list[RuleReport], bool]:
        rules: list[tuple[str, str, SynthResult]] = []
        reports: list[RuleReport] = []
        for a in range(len(self.ex.domain.actions)):
            if self.out_of_time():
                break
            got, said = self.source(a)
            rules += got
            reports += said
        return rules, reports, self.timed_out

    def source(self, a: int) -> tuple[list[tuple[str, str, SynthResult]], list[RuleReport]]:
        actions = self.ex.domain.actions
        n = len(self.ex)
        reach = self.ex.prev == a
        taken = np.zeros(n, dtype=np.bool_)
        targets = [b for b in range(len(actions)) if b != a and bool((reach & (self.ex.next == b)).any())]
        first = {b: self.line(reach, taken, a, b) for b in targets}
        order = sorted(targets, key=lambda b: (-round(first[b].merit(), 9), b))
        rules: list[tuple[str, str, SynthResult]] = []
        reports: list[RuleReport] = []
        for k, b in enumerate(order):
            if k and self.out_of_time():
                break
            line = first[b] if k == 0 else self.line(reach, taken, a, b)
            pos = reach & (self.ex.next == b)
            kept = line.kept()
            res = line.res
            reports.append(RuleReport(actions[a], actions[b], res.text, res.score,
                                      int(pos.sum()), int((reach & ~pos).sum()), kept, res.timed_out,
                                      line.fitted, line.held_out, line.margins if kept else ()))
            if not kept:
                continue
            self.names.update(p.name for p in res.params)
            rules.append((actions[a], actions[b], res))
            reach = reach & ~line.fire
            taken = taken | line.fire
        return rules, reports

    def line(self, reach: npt.NDArray[np.bool_], taken: npt.NDArray[np.bool_], a: int, b: int) -> _Line:
        """The best line a → b over 1 … max_atoms atoms (by merit, the fewer atoms on a tie)."""
        best: _Line | None = None
        for atoms in range(1, self.opts.max_atoms + 1):
            if best is not None and self.out_of_time():
                break
            cand = self.candidate(reach, taken, a, b, atoms)
            if best is None or cand.merit() > best.merit() + 1e-9:
                best = cand
        assert best is not None
        return best

    def candidate(self, reach: npt.NDArray[np.bool_], taken: npt.NDArray[np.bool_], a: int, b: int,
                  atoms: int) -> _Line:
        fit = self.fit(reach, np.ones(len(self.ex), dtype=np.bool_), a, b, atoms)
        fire = self.truth(fit)
        fitted = objective.line_events(fire, taken, self.eo, self.seg, a, b, window=self.opts.switch_window)
        held: LineEvents | None = None
        if self.folds:
            held = objective.NO_EVENTS
            for test in self.folds:
                part = self.fit(reach, ~test, a, b, atoms)
                held = held + objective.line_events(self.truth(part), taken, self.eo, self.seg, a, b, test,
                                                    self.opts.switch_window)
        pos = reach & (self.ex.next == b)
        return _Line(fit, fire, atoms, fitted, held, _margins(fit, self.fs, pos,
                                                                 reach & ~pos & ~self.late(a, b)))

    def fit(self, reach: npt.NDArray[np.bool_], train: npt.NDArray[np.bool_], a: int, b: int,
            atoms: int) -> SynthResult:
        """A predicate for a → b fitted on `train`: thresholds centred in their gaps, guards added."""
        ex = self.ex
        pos = reach & train & (ex.next == b)
        neg = reach & train & (ex.next != b) & ~self.late(a, b)
        w = objective.switch_weights(self.eo, self.seg, a, pos, neg) * ex.weight
        res = synthesize_predicate(self.fs, pos, neg, w, max_atoms=atoms,
                                   param_prefix=_slug(ex.domain.actions[b]), taken_names=frozenset(self.names),
                                   deadline=self.opts.call_deadline(), jobs=self.opts.jobs)
        self.timed_out |= res.timed_out
        return _guarded(_centred(res, self.fs, pos, neg), self.fs)

    def truth(self, res: SynthResult) -> npt.NDArray[np.bool_]:
        return np.asarray(vector.eval_expr(res.pred, self.ex, _defaults(res)), dtype=np.bool_)


def _defaults(res: SynthResult) -> dict[str, float]:
    return {p.name: float(p.default or 0.0) for p in res.params}


def _atoms_of(e: ir.Expr) -> list[ir.Compare]:
    """The threshold atoms `feature op param` of a synthesized predicate."""
    match e:
        case ir.Logic(left=a, right=b):
            return _atoms_of(a) + _atoms_of(b)
        case ir.Compare(right=ir.ParamRef()):
            return [e]
        case _:
            return []


def _depends(res: SynthResult, atom: ir.Compare, fs: FeatureSet, values: Mapping[str, float]
             ) -> npt.NDArray[np.bool_]:
    """Where the predicate's outcome is this atom's: it holds with the atom true and not with it false."""
    ex = fs.examples
    t_true = _truth(_replace_atom(res.pred, atom, ir.Const(True, ir.BOOL)), ex, values)
    t_false = _truth(_replace_atom(res.pred, atom, ir.Const(False, ir.BOOL)), ex, values)
    out: npt.NDArray[np.bool_] = t_true & ~t_false
    return out


def _replace_atom(e: ir.Expr, atom: ir.Expr, by: ir.Expr) -> ir.Expr:
    if e is atom:
        return by
    if isinstance(e, ir.Logic):
        return replace(e, left=_replace_atom(e.left, atom, by), right=_replace_atom(e.right, atom, by))
    return e


def _gap(values: npt.NDArray[np.float64], accept: npt.NDArray[np.bool_], reject: npt.NDArray[np.bool_],
         op: str, theta: float) -> tuple[float, float] | None:
    """(lo, hi): the nearest rejected example below the threshold and the nearest accepted one above it
    (for `<` the other way round), of those it decides right; None if it decides none of them."""
    above = op in (">", ">=")
    with np.errstate(invalid="ignore"):
        yes = values > theta if above else values < theta
    ok_a, ok_r = accept & yes & ~np.isnan(values), reject & ~yes & ~np.isnan(values)
    if not (ok_a.any() or ok_r.any()):
        return None
    if above:
        lo = float(values[ok_r].max()) if ok_r.any() else -math.inf
        hi = float(values[ok_a].min()) if ok_a.any() else math.inf
    else:
        lo = float(values[ok_a].max()) if ok_a.any() else -math.inf
        hi = float(values[ok_r].min()) if ok_r.any() else math.inf
    return lo, hi


def _middle(lo: float, hi: float) -> float:
    """A short decimal within a twentieth of the gap's width of its midpoint (an end infinite: a gap as
    wide as the other end's magnitude, at least 1)."""
    if math.isinf(lo) and math.isinf(hi):
        return 0.0
    if math.isinf(hi):
        lo, hi = lo, lo + 2.0 * max(abs(lo), 1.0)
    elif math.isinf(lo):
        lo, hi = hi - 2.0 * max(abs(hi), 1.0), hi
    mid = lo / 2.0 + hi / 2.0
    for digits in range(1, 18):
        cand = float(f"{mid:.{digits}g}")
        if lo < cand < hi and abs(cand - mid) <= 0.05 * (hi - lo):
            return cand
    return mid


def _off_examples(theta: float, lo: float, hi: float, feat: npt.NDArray[np.float64]) -> float:
    """θ itself unless some example has that very value; then the midpoint, nearest θ, between two
    neighbouring values inside the gap (those examples' decisions were free: none must be accepted or
    rejected)."""
    if not bool(np.any(feat == theta)):
        return theta
    inside = np.unique(feat[(feat > lo) & (feat < hi)])
    points = np.concatenate([[lo], inside, [hi]])
    points = points[np.isfinite(points)]
    mids = points[:-1] / 2.0 + points[1:] / 2.0
    mids = mids[(mids > lo) & (mids < hi) & ~np.isin(mids, feat)]
    return float(mids[np.argmin(np.abs(mids - theta))]) if mids.size else theta


def _atom_gap(res: SynthResult, atom: ir.Compare, fs: FeatureSet, pos: npt.NDArray[np.bool_],
              neg: npt.NDArray[np.bool_], values: Mapping[str, float]
              ) -> tuple[npt.NDArray[np.float64], tuple[float, float] | None]:
    """The atom's feature values and the gap its threshold sits in: between the nearest example it must
    accept and the nearest it must reject (of those it decides right, the other atoms as they are)."""
    assert isinstance(atom.right, ir.ParamRef)
    depends = _depends(res, atom, fs, values) & (pos | neg)
    feat = np.asarray(vector.eval_expr(atom.left, fs.examples), dtype=np.float64)
    return feat, _gap(feat, pos & depends, neg & depends, atom.op, values[atom.right.name])


def _centred(res: SynthResult, fs: FeatureSet, pos: npt.NDArray[np.bool_], neg: npt.NDArray[np.bool_]
             ) -> SynthResult:
    """Every threshold moved, one after the other, to the middle of its gap (`_atom_gap`), never onto an
    example's value: a threshold at the last demonstrated value decides the next recording by noise. No
    example it decides right changes side, so the fit can only get better."""
    values = _defaults(res)
    for atom in _atoms_of(res.pred):
        assert isinstance(atom.right, ir.ParamRef)
        feat, gap = _atom_gap(res, atom, fs, pos, neg, values)
        if gap is not None:
            values[atom.right.name] = _off_examples(_middle(*gap), *gap, feat)
    params = tuple(replace(p, default=values[p.name]) for p in res.params)
    truth = _truth(res.pred, fs.examples, values)
    sat = (pos & truth) | (neg & ~truth)
    w_total = float((pos | neg).sum())
    return replace(res, params=params, satisfied=sat,
                   score=float(sat.sum()) / w_total if w_total else 1.0)


def _margins(res: SynthResult, fs: FeatureSet, pos: npt.NDArray[np.bool_], neg: npt.NDArray[np.bool_]
             ) -> tuple[tuple[str, float], ...]:
    """Per threshold, its margin: the distance to the nearer end of its gap (infinite with no example on
    that side)."""
    values = _defaults(res)
    out: list[tuple[str, float]] = []
    for atom in _atoms_of(res.pred):
        assert isinstance(atom.right, ir.ParamRef)
        _, gap = _atom_gap(res, atom, fs, pos, neg, values)
        theta = values[atom.right.name]
        out.append((atom.right.name, math.inf if gap is None else min(theta - gap[0], gap[1] - theta)))
    return tuple(out)


def _guarded(res: SynthResult, fs: FeatureSet) -> SynthResult:
    """Each atom on a feature of a guarded slot behind its guard, as the search decided it (the feature was
    NaN, so the atom false, where the slot is empty): `g && atom`, each guard once at the head of the
    conjunction it is needed in."""
    if not fs.slot_guards:
        return res
    pred = _hoist(res.pred, fs)
    return res if pred == res.pred else replace(res, pred=pred, text=render(pred))


def _conjuncts(e: ir.Expr) -> list[ir.Expr]:
    if isinstance(e, ir.Logic) and e.op == "&&":
        return _conjuncts(e.left) + _conjuncts(e.right)
    return [e]


def _hoist(e: ir.Expr, fs: FeatureSet) -> ir.Expr:
    if isinstance(e, ir.Logic) and e.op == "||":
        return replace(e, left=_hoist(e.left, fs), right=_hoist(e.right, fs))
    parts = [_hoist(c, fs) if isinstance(c, ir.Logic) else c for c in _conjuncts(e)]
    guards: list[ir.Expr] = []
    for c in parts:
        g = fs.guard_of(c.left) if isinstance(c, ir.Compare) and isinstance(c.right, ir.ParamRef) else None
        for one in [] if g is None else _conjuncts(g):
            if one not in guards:
                guards.append(one)
    out: ir.Expr | None = None
    for c in [*guards, *parts]:
        out = c if out is None else ir.Logic("&&", out, c, ir.BOOL)
    assert out is not None
    return out


def domain_header(domain: Domain) -> str:
    """`use NAME;` for a stdlib domain, else the domain declared inline (pips files carry their own)."""
    if domain.name and stdlib_path(domain.name).is_file():
        return f"use {domain.name};\n"
    lines = [f"domain {domain.name};" if re.fullmatch(r"[A-Za-z_]\w*", domain.name) else "",
             f"action {', '.join(domain.actions)};"]
    for spec in domain.inputs:
        kind = "bool" if spec.kind == "bool" else f"{spec.kind}[{format_dim(spec.dim)}]"
        size = "" if spec.size is None else f"[{spec.size}]"
        lines.append(f"input {spec.name}{size}: {kind};")
    return "\n".join(line for line in lines if line) + "\n"


def policy_text(domain: Domain, rules: Sequence[tuple[str, str, SynthResult]], header_comment: str) -> str:
    out = [header_comment, domain_header(domain)]
    decls = [param_decl(p.name, p.dim, float(p.default or 0.0)) for _, _, r in rules for p in r.params]
    if decls:
        out.append("\n" + "\n".join(decls) + "\n")
    for src in domain.actions:
        mine = [(t, r) for s, t, r in rules if s == src]
        if not mine:
            continue
        body = "".join(f"    to {t} when {r.text};\n" for t, r in mine)
        out.append(f"\nfrom {src} {{\n{body}}}\n")
    # Laid out as `idipsc fmt` lays it out: long conditions broken within 100 columns, `fmt --check` clean.
    return format_text("".join(out))


# ----------------------------------------------------------------------------------------- sketches
def to_formula(e: ir.Expr, ex: Examples, known: Mapping[str, float], unknown: frozenset[str]) -> P.Formula:
    """Partial evaluation of a predicate over the examples: a formula linear in the unknown params."""
    match e:
        case ir.Logic(op=op, left=a, right=b):
            fa, fb = to_formula(a, ex, known, unknown), to_formula(b, ex, known, unknown)
            return P.AndF(fa, fb) if op == "&&" else P.OrF(fa, fb)
        case ir.Not(operand=a):
            return P.NotF(to_formula(a, ex, known, unknown))
        case ir.Compare(op=op, left=left, right=right) if _mentions(e, unknown):
            if op in ("==", "!="):
                raise SketchError("a parameter hole under `==`/`!=` cannot be solved for")
            if _mentions(left, unknown) and _mentions(right, unknown):
                raise SketchError("parameter holes on both sides of a comparison are not supported")
            flip: dict[str, P.CmpOp] = {"<": ">", "<=": ">=", ">": "<", ">=": "<="}
            same: dict[str, P.CmpOp] = {"<": "<", "<=": "<=", ">": ">", ">=": ">="}
            cmp_op = same[op]
            if _mentions(left, unknown):
                left, right, cmp_op = right, left, flip[op]
            terms, offset = _linear(right, ex, known, unknown)
            lhs = np.asarray(vector.eval_expr(left, ex, known), dtype=np.float64)
            return P.LinAtom(lhs, cmp_op, tuple(sorted(terms.items())), offset)
        case _:
            if _mentions(e, unknown):
                raise SketchError(f"cannot solve for a parameter hole in `{render(e)}`")
            return P.BoolLeaf(np.asarray(vector.eval_expr(e, ex, known), dtype=np.bool_))


def _linear(e: ir.Expr, ex: Examples, known: Mapping[str, float], unknown: frozenset[str]
            ) -> tuple[dict[str, float], FloatArray]:
    if not _mentions(e, unknown):
        return {}, np.asarray(vector.eval_expr(e, ex, known), dtype=np.float64)
    match e:
        case ir.ParamRef(name=name):
            return {name: 1.0}, np.zeros(len(ex))
        case ir.Neg(operand=a):
            t, o = _linear(a, ex, known, unknown)
            return {k: -v for k, v in t.items()}, -o
        case ir.Arith(op="+" | "-", left=a, right=b):
            ta, oa = _linear(a, ex, known, unknown)
            tb, ob = _linear(b, ex, known, unknown)
            sign = 1.0 if e.op == "+" else -1.0
            terms = dict(ta)
            for k, v in tb.items():
                terms[k] = terms.get(k, 0.0) + sign * v
            return terms, oa + sign * ob
        case ir.Arith(op="*", left=ir.Const(value=float() as k), right=rest) | ir.Arith(
                op="*", left=rest, right=ir.Const(value=float() as k)):
            t, o = _linear(rest, ex, known, unknown)
            return {n: k * v for n, v in t.items()}, k * o
        case _:
            raise SketchError(f"a parameter hole must enter `{render(e)}` linearly to be solved for")


def _mentions(e: ir.Expr, names: frozenset[str]) -> bool:
    match e:
        case ir.ParamRef(name=name):
            return name in names
        case ir.Const() | ir.InputRef() | ir.PredHole():
            return False
        case ir.Neg(operand=a) | ir.Not(operand=a) | ir.Component(operand=a) | ir.Pow(base=a):
            return _mentions(a, names)
        case ir.Arith(left=a, right=b) | ir.Compare(left=a, right=b) | ir.Logic(left=a, right=b):
            return _mentions(a, names) or _mentions(b, names)
        case ir.MakeVec(x=a, y=b):
            return _mentions(a, names) or _mentions(b, names)
        case ir.Prim(args=args):
            return any(_mentions(a, names) for a in args)
        case _:
            assert_never(e)


def _holes(e: ir.Expr) -> list[ir.PredHole]:
    match e:
        case ir.PredHole():
            return [e]
        case ir.Logic(left=a, right=b):
            return _holes(a) + _holes(b)
        case ir.Not(operand=a):
            return _holes(a)
        case _:
            return []


def _subst(e: ir.Expr, fill: Mapping[int, ir.Expr]) -> ir.Expr:
    """The predicate with holes replaced (by id); a hole with no entry becomes its parent's neutral value."""
    match e:
        case ir.PredHole(id=i):
            return fill.get(i, ir.Const(False, ir.BOOL))
        case ir.Logic(op=op, left=a, right=b):
            neutral = ir.Const(op == "&&", ir.BOOL)
            la = fill.get(a.id, neutral) if isinstance(a, ir.PredHole) else _subst(a, fill)
            lb = fill.get(b.id, neutral) if isinstance(b, ir.PredHole) else _subst(b, fill)
            return replace(e, left=la, right=lb)
        case ir.Not(operand=a):
            return replace(e, operand=_subst(a, fill))
        case _:
            return e


def fill_sketch(comp: Compilation, text: str, examples: Examples, features: FeatureSet, opts: Options
                ) -> SynthOutput:
    """Fill every `??` of a compiled sketch, rule by rule in file order, and splice the answers in."""
    policy = comp.policy
    assert policy is not None
    root = comp.path
    actions = policy.domain.actions
    hole_names = frozenset(p.name for p in policy.params if p.default is None)
    values: dict[str, float] = {p.name: p.default for p in policy.params if p.default is not None}
    taken = set(comp.resolved.symbols) | {p.name for p in policy.params}
    edits: list[tuple[int, int, str]] = []
    new_params: list[ir.Param] = []
    reports: list[RuleReport] = []
    timed_out = False
    w = examples.weight
    reach = {a: examples.prev == i for i, a in enumerate(actions)}
    for rule in policy.rules:
        src_reach = reach[rule.source]
        pos = src_reach & (examples.next == actions.index(rule.target))
        neg = src_reach & ~pos
        pending = frozenset(n for n in hole_names if n not in values and _mentions(rule.pred, frozenset([n])))
        if pending:
            formula = to_formula(_subst(rule.pred, {}), examples, values, pending)
            remaining = None if opts.deadline is None else max(0.05, opts.deadline - time.monotonic())
            budget = min(t for t in (remaining, opts.call_timeout, 30.0) if t is not None)
            sol = P.solve_maxsmt(formula, pos, neg, w, tuple(sorted(pending)), timeout=budget)
            timed_out |= sol.timed_out
            values.update(sol.values)
        fill: dict[int, ir.Expr] = {}
        for hole in _holes(rule.pred):
            t_true = _truth(_subst(rule.pred, {**fill, hole.id: ir.Const(True, ir.BOOL)}), examples, values)
            t_false = _truth(_subst(rule.pred, {**fill, hole.id: ir.Const(False, ir.BOOL)}), examples, values)
            # The hole only matters where the two outcomes differ: there it must be true on the examples
            # that its being true satisfies, and false on the others.
            s_true = (pos & t_true) | (neg & ~t_true)
            s_false = (pos & t_false) | (neg & ~t_false)
            hpos, hneg = s_true & ~s_false, s_false & ~s_true
            res = synthesize_predicate(features, hpos, hneg, w, max_atoms=opts.max_atoms,
                                       param_prefix=_slug(rule.target), taken_names=frozenset(taken),
                                       deadline=opts.call_deadline(), jobs=opts.jobs)
            if opts.objective == "switches":
                res = _centred(res, features, hpos, hneg)
            res = _guarded(res, features)
            timed_out |= res.timed_out
            taken.update(p.name for p in res.params)
            new_params.extend(res.params)
            values.update({p.name: float(p.default or 0.0) for p in res.params})
            fill[hole.id] = res.pred
            if hole.span.file == root:
                text_fill = res.text if not isinstance(res.pred, ir.Logic) else f"({res.text})"
                edits.append((hole.span.start_pos, hole.span.end_pos, text_fill))
        final = _subst(rule.pred, fill)
        truth = _truth(final, examples, values)
        sat = (pos & truth) | (neg & ~truth)
        total = float((w * (pos | neg)).sum())
        reports.append(RuleReport(rule.source, rule.target, render(final),
                                  float((w * sat).sum()) / total if total else 1.0,
                                  int(pos.sum()), int(neg.sum()), True))
        reach[rule.source] = src_reach & ~truth
    renames: dict[str, str] = {}
    for p in policy.params:
        if p.default is not None or p.span.file != root:
            continue
        value = values.get(p.name, 0.0)
        if p.anonymous:
            name = _fresh_param(taken, p, policy)
            renames[p.name] = name
            taken.add(name)
            new_params.append(ir.Param(name, p.dim, value))
            edits.append((p.span.start_pos, p.span.end_pos, name))
        else:
            decl = text[p.span.start_pos:p.span.end_pos]
            at = decl.rfind("??")
            edits.append((p.span.start_pos + at, p.span.start_pos + at + 2, literal(value, p.dim)))
    out = _splice(text, edits)
    out = _insert_params(out, text, policy, root, new_params, edits)
    for old, new in renames.items():
        reports = [replace(r, text=re.sub(rf"\b{old}\b", new, r.text)) for r in reports]
    return SynthOutput(out, tuple(reports), timed_out, tuple(new_params))


def _fresh_param(taken: set[str], p: ir.Param, policy: ir.Policy) -> str:
    """A name for an anonymous `??` after what it is compared with: `goalone_human_pos0`."""
    base = f"theta_{p.span.line}"
    for rule in policy.rules:
        other = _compared_with(rule.pred, p.name)
        if other is not None:
            base = f"{_slug(rule.target)}_{feature_slug(other)}"
            break
    return fresh_name(base, taken)


def _compared_with(e: ir.Expr, name: str) -> ir.Expr | None:
    match e:
        case ir.Compare(left=ir.ParamRef(name=n), right=other) | ir.Compare(
                left=other, right=ir.ParamRef(name=n)):
            return other if n == name else None
        case ir.Logic(left=a, right=b):
            return _compared_with(a, name) or _compared_with(b, name)
        case ir.Not(operand=a):
            return _compared_with(a, name)
        case _:
            return None


def _truth(e: ir.Expr, ex: Examples, values: Mapping[str, float]) -> BoolArray:
    return np.asarray(vector.eval_expr(e, ex, values), dtype=np.bool_)


def _splice(text: str, edits: list[tuple[int, int, str]]) -> str:
    out = text
    for start, end, repl in sorted(edits, key=lambda e: e[0], reverse=True):
        out = out[:start] + repl + out[end:]
    return out


def _insert_params(out: str, original: str, policy: ir.Policy, root: str, new: list[ir.Param],
                   edits: list[tuple[int, int, str]]) -> str:
    """New `param` lines after the last declared param of the file (else after the `use` lines, else top)."""
    if not new:
        return out
    declared = [p for p in policy.params if p.span.file == root and not p.anonymous]
    if declared:
        anchor = max(p.span.end_pos for p in declared)
    else:
        uses = list(re.finditer(r"^[ \t]*use\b[^;]*;[^\n]*$", original, flags=re.M))
        anchor = uses[-1].end() if uses else -1
    # the anchor is an offset into the original text: shift it by the edits made before it
    shift = sum(len(r) - (e - s) for s, e, r in edits if e <= anchor)
    pos = 0 if anchor < 0 else out.find("\n", anchor + shift)
    block = "".join(param_decl(p.name, p.dim, float(p.default or 0.0)) + "\n" for p in new)
    if anchor < 0:
        return block + out
    if pos < 0:
        return out + "\n" + block
    return out[:pos + 1] + block + out[pos + 1:]


__all__ = ["Options", "RuleReport", "SketchError", "SynthOutput", "domain_header", "fill_sketch",
           "policy_text", "synthesize_policy", "to_formula", "validation_folds"]
