"""The IDIPS repair loop: localize, optimize parameters (SRTR), extend predicates, add missing transitions."""

from __future__ import annotations

import hashlib
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from fractions import Fraction
from typing import Literal

import numpy as np
import numpy.typing as npt

from idipsc import ast, ir
from idipsc.analysis import vector
from idipsc.analysis.lenient import REPAIR_LENIENCY, LateStays
from idipsc.analysis.localize import MIN_SCORE, Localization, localize
from idipsc.analysis.size import MAX_COLUMNS
from idipsc.demos.examples import Examples, concat
from idipsc.diagnostics import ProgramError, error
from idipsc.parse import parse_module
from idipsc.pipeline import Compilation, compile_file
from idipsc.printer import format_text, print_expr, wrap_condition
from idipsc.span import NOWHERE
from idipsc.synth import edit, guard, objective, render, simplify, srtr
from idipsc.synth.enumerate import FeatureSet, FeatureSpec, build_features
from idipsc.synth.partial import NotLinear, params_of, partial_eval
from idipsc.synth.predicates import synthesize_predicate
from idipsc.synth.repair import Extension, extend, rule_masks, with_predicate, with_rule
from idipsc.unitexpr import unit_from_text

BoolArray = npt.NDArray[np.bool_]
ChangeKind = Literal["params", "extend", "new_rule", "guard", "simplify"]

@dataclass(frozen=True)
class Options:
    """What `idipsc repair` is asked to do (its command-line options, minus the file names)."""

    min_score: float = MIN_SCORE
    params_only: bool = False
    keep_holes: bool = False
    timeout: float | None = None  # seconds for the whole run
    call_timeout: float | None = 3.0  # seconds per solver / synthesis call (z3: a deterministic budget)
    jobs: int = 1
    feature_depth: int = 2
    max_atoms: int = 3
    tolerance: int = 3
    leniency: int = REPAIR_LENIENCY  # steps before a demonstrated switch whose stays are not held against it
    features: FeatureSpec | None = None
    seed: int = 0
    # the policy text the repairs started from (learn.iterate: the base before its rounds; default: the
    # input): its atoms are kept; those repairs added since may be dropped when they no longer pay (simplify.py)
    origin: str | None = None


@dataclass(frozen=True)
class Change:
    """One accepted edit, with the score of the line it fixes on the new demonstrations before and after."""

    kind: ChangeKind
    source: str
    target: str
    before: float
    after: float
    detail: str
    newly_satisfied: tuple[int, ...]  # demonstrations the policy now gets right (indices, for --explain)
    status: str
    newly_broken: tuple[int, ...] = ()  # … and those it got right before and now gets wrong


@dataclass(frozen=True)
class PredicateScore:
    """One `to` line of the repaired policy: its score on the demonstrations before and after."""

    source: str
    target: str
    line: int
    before: float | None  # None: the line is new
    after: float


@dataclass(frozen=True)
class RepairResult:
    """The repaired text (or sketch), its diff from the input, what changed, and the scores around it."""

    text: str
    original: str
    diff: str
    changes: tuple[Change, ...]
    scores: tuple[PredicateScore, ...]
    before: Localization
    after: Localization
    keep_before: float | None
    keep_after: float | None
    reached: bool
    timed_out: bool
    notes: tuple[str, ...] = field(default=())


@dataclass(frozen=True)
class _State:
    """A policy and its scores. `edits` (relative to `text`, the committed file) are pending: a candidate is
    scored on its IR, built without recompiling, and the file is compiled once when it is committed."""

    text: str
    comp: Compilation
    policy: ir.Policy
    params: dict[str, float]
    loc: Localization
    keep_sat: float | None
    edits: tuple[edit.Edit, ...] = ()


@dataclass(frozen=True)
class _Cand:
    """A state reached by one edit, not yet committed, with what the report and --keep-holes need."""

    state: _State
    kind: ChangeKind
    key: tuple[str, str, int]
    detail: str
    status: str
    sketches: tuple[tuple[str, str], ...] = ()
    hole_params: tuple[str, ...] = ()
    atoms: float = 0.0  # what the edit costs in atoms: those it adds, or SRTR's moves (objective.move_cost)


def _key(policy: ir.Policy, i: int) -> tuple[str, str, int]:
    """A rule's identity across edits: source, target, and which such line of the file it is."""
    r = policy.rules[i]
    nth = sum(1 for q in policy.rules[:i] if q.source == r.source and q.target == r.target)
    return r.source, r.target, nth


def _satisfaction(policy: ir.Policy, late: LateStays, params: dict[str, float]) -> float:
    """Lenient satisfaction on `late.examples` (switching a few steps early counts as agreeing)."""
    ex = late.examples
    total = float(ex.weight.sum())
    decision = vector.decide(policy, ex, params)
    ok = (decision == ex.next) | late.forgiven(decision)
    return 1.0 if total == 0 else float(ex.weight[ok].sum()) / total


def _declared_in(policy: ir.Policy, name: str, path: str) -> bool:
    decl = policy.param(name)
    return decl is not None and decl.span.file == path


class _Run:
    """One repair: the committed state, the candidates tried from it, and what the report needs."""

    def __init__(self, path: str, text: str, demos: Examples, keep: Examples | None, opts: Options) -> None:
        self.path, self.demos, self.keep, self.opts = path, demos, keep, opts
        # Synthesis and SRTR fit the new and the kept demonstrations together, so a repair that serves the new
        # ones at the expense of the old is not even proposed; scores and --min-score are on the new ones.
        self.train = concat([demos, keep]) if keep is not None and len(keep) else demos
        self.late_demos = LateStays(demos, opts.leniency)
        self.late_train = self.late_demos if self.train is demos else LateStays(self.train, opts.leniency)
        self.late_keep = None if keep is None else LateStays(keep, opts.leniency)
        self.deadline = None if opts.timeout is None else time.monotonic() + opts.timeout
        self.features: FeatureSet | None = None
        self.changes: list[Change] = []
        self.notes: list[str] = []
        self.seen: set[str] = set()
        self.sketches: list[tuple[str, str]] = []  # (filled predicate text, its sketch) for --keep-holes
        self.hole_params: list[str] = []  # param lines added for holes (dropped again by --keep-holes)
        self.extended: set[tuple[str, str, int]] = set()
        # an extension or a drop was just made: the extended lines' added operands are weighed again (prune)
        self.prune_due = False
        self.guarded: set[str] = set()  # targets given a guard (one each)
        # lines of each guard added, in order: the file's first blocks; a later guard goes after them, so
        # that one found later (it gained less on held-out episodes) never overrides one found before it
        self.guard_lines: list[int] = []
        self.guards_done = False  # no guard paid last time: not sought again (each search synthesizes)
        # Lines no change could help are not tried again after other lines change: each try costs a
        # synthesis, and a repair elsewhere seldom makes an unrepairable line repairable.
        self.failed: set[tuple[str, str, int]] = set()
        self.timed_out = False
        state = self._state(text)
        if state is None:
            diags = [d for d in compile_file(path, text=text).diagnostics if d.is_error]
            raise ProgramError(diags or [error("syntax", f"{path}: no program", None)])
        self.state = state
        # the conditions a drop never removes: those of the policy the repairs started from
        origin = edit.module_of(state.comp) if opts.origin is None else parse_module(opts.origin, path)
        self.protected = simplify.module_atoms(origin)
        # The properties the file starts with proved: no change may break one (a violated one may be what
        # the demonstrations repair, so only proved ones bind). z3 is loaded only for files with properties.
        self.proved: list[ir.Property] = []
        if state.policy.properties:
            from idipsc.verify.prove import check_policy

            self.proved = [o.prop for o in check_policy(state.policy) if o.status == "proved"]

    # ------------------------------------------------------------------ helpers
    def _state(self, text: str) -> _State | None:
        comp = compile_file(self.path, text=text)
        if not comp.ok or comp.policy is None:
            return None
        if comp.lowered is not None and (comp.lowered.pred_holes or comp.lowered.param_holes):
            raise ProgramError(
                error("has-holes", f"{self.path} has holes (`??`); fill them with `idipsc synth` first", None)
            )
        return self._scored(text, comp, comp.policy, ())

    def _scored(self, text: str, comp: Compilation, policy: ir.Policy, edits: tuple[edit.Edit, ...]) -> _State:
        params = policy.default_params()
        loc = localize(policy, self.demos, params, min_score=self.opts.min_score, tolerance=self.opts.tolerance,
                       leniency=self.opts.leniency)
        keep = None if self.late_keep is None else _satisfaction(policy, self.late_keep, params)
        return _State(text, comp, policy, params, loc, keep, edits)

    def remaining(self) -> float | None:
        return None if self.deadline is None else self.deadline - time.monotonic()

    def out_of_time(self) -> bool:
        rem = self.remaining()
        if rem is not None and rem <= 0:
            self.timed_out = True
        return self.timed_out

    def call_budget(self) -> float | None:
        """Seconds for one z3 call: --call-timeout, turned into a deterministic budget by maxsmt.

        Synthesis gets only the whole run's deadline: its own time limit is wall-clock, and a per-call one
        would make the output depend on the machine's load.
        """
        rem, call = self.remaining(), self.opts.call_timeout
        if rem is None:
            return call
        return max(0.05, rem if call is None else min(rem, call))

    def feature_set(self) -> FeatureSet:
        if self.features is None:
            self.features = build_features(self.train, depth=self.opts.feature_depth, restrict=self.opts.features)
        return self.features

    def taken_names(self, base: _State) -> frozenset[str]:
        return frozenset(base.comp.resolved.symbols) | frozenset(p.name for p in base.policy.params)

    def _better(self, new: _State, rule_key: tuple[str, str, int] | None, atoms: float = 0.0,
                pair: tuple[str, str] | None = None) -> bool:
        """Whether a state lifts the rule's score without losing satisfaction (new or kept demos), and,
        for a change that adds `atoms` atoms to a line of `pair`, gains enough per atom."""
        old = self.state
        if not self._gains_enough(new, old, atoms, pair):
            return False
        if old.keep_sat is not None and new.keep_sat is not None and new.keep_sat < old.keep_sat - 1e-12:
            return False
        if rule_key is not None:
            before, after = self.score_of(old, rule_key), self.score_of(new, rule_key)
            if before is not None and (after is None or after <= before):
                return False
        return True

    def _gains_enough(self, new: _State, old: _State, atoms: float, pair: tuple[str, str] | None) -> bool:
        """Whether `new` makes at least `gain_per_atom` more demonstrations agree than `old` for each of the
        `atoms` atoms it adds (and loses none when it adds no atom). Lenient: a line that now switches a step
        or two before the demonstrator did is no loss."""
        gained = (new.loc.lenient_satisfaction - old.loc.lenient_satisfaction) * len(self.demos)
        return gained >= self.gain_per_atom(pair) * atoms - 1e-9

    def gain_per_atom(self, pair: tuple[str, str] | None) -> float:
        """The price of an atom added to a line of `pair` (objective.py), from its demonstrated switches."""
        if pair is None:
            return objective.MIN_ATOM_PRICE
        actions = self.demos.domain.actions
        a, b = actions.index(pair[0]), actions.index(pair[1])
        switches = float(self.demos.weight[(self.demos.prev == a) & (self.demos.next == b)].sum())
        return objective.atom_price(switches)

    def _try(
        self,
        base: _State,
        edits: Sequence[edit.Edit],
        policy: ir.Policy,
        rule_key: tuple[str, str, int] | None,
        atoms: float = 0.0,
        pair: tuple[str, str] | None = None,
    ) -> _State | None:
        """The candidate state of `policy` (the IR the edits will compile to) if it is better.

        Scores are compared with the committed state, so a two-step candidate (SRTR, then an extension on
        top) is judged as a whole.
        """
        all_edits = (*base.edits, *edits)
        digest = hashlib.sha256(edit.apply(base.text, all_edits).encode()).hexdigest()
        if digest in self.seen:
            return None  # a state seen before: accepting it again would cycle
        new = self._scored(base.text, base.comp, policy, all_edits)
        return new if self._better(new, rule_key, atoms, pair) else None

    @staticmethod
    def score_of(state: _State, key: tuple[str, str, int]) -> float | None:
        for t in state.loc.transitions:
            if _key(state.policy, t.rule_index) == key:
                return t.score
        return None

    def _agrees(self, state: _State) -> BoolArray:
        """Where the policy's decision agrees with the demonstrations (leniently, as every score here)."""
        decision = vector.decide(state.policy, self.demos, state.params)
        return np.asarray((decision == self.demos.next) | self.late_demos.forgiven(decision), dtype=np.bool_)

    def _explain(self, old: _State, new: _State) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """Demonstration examples the whole policy gets right after a change and wrong before it (fixed),
        and the reverse (broken), for --explain."""
        before, after = self._agrees(old), self._agrees(new)
        fixed = tuple(int(i) for i in np.flatnonzero(after & ~before))
        broken = tuple(int(i) for i in np.flatnonzero(before & ~after))
        return fixed, broken

    def commit(self, cands: Sequence[_Cand]) -> bool:
        """Compile the chain's edits once and accept it (one Change per step) if the file checks."""
        last = cands[-1].state
        text = edit.apply(self.state.text, last.edits)
        compiled = self._state(text)
        if compiled is None:
            self.notes.append("an edit did not type-check and was dropped (this is a bug in idipsc)")
            return False
        c = cands[-1]
        # a simplification may lose examples, up to the price of the atoms it removes (c.atoms < 0)
        lossy = c.kind == "simplify"
        if not self._better(compiled, c.key if c.kind in ("params", "extend") else None,
                            atoms=c.atoms if lossy else 0.0, pair=(c.key[0], c.key[1]) if lossy else None):
            return False  # the compiled literals decide differently from the IR (should not happen)
        if self.proved:
            from idipsc.verify.prove import holds_all

            kept_not = holds_all(compiled.policy, self.proved, compiled.policy.assumptions)
            if kept_not:
                note = f"a change ({cands[-1].detail}) was refused: it breaks property {', '.join(kept_not)}"
                self.notes.append(note)
                return False
        from idipsc.verify.conditions import constant_lines

        constant = constant_lines(compiled.policy, self.state.policy)
        if constant:  # a line that is never taken, or always is, whatever the state: nothing minimal about it
            rule, truth = constant[0]
            self.notes.append(f"a change ({cands[-1].detail}) was refused: its line {rule.source} -> {rule.target} "
                              f"{'always holds' if truth else 'can never hold'} (z3, under the assumptions)")
            return False
        prev = self.state
        for c in cands:
            before, after = self.score_of(prev, c.key), self.score_of(c.state, c.key)
            if c.kind == "guard":  # a guard changes several lines at once: the policy's score tells
                before, after = prev.loc.lenient_satisfaction, c.state.loc.lenient_satisfaction
            fixed, broken = self._explain(prev, c.state)
            self.changes.append(
                Change(
                    c.kind,
                    c.key[0],
                    c.key[1],
                    0.0 if before is None else before,
                    1.0 if after is None else after,
                    c.detail,
                    fixed,
                    c.status,
                    broken,
                )
            )
            self.sketches.extend(c.sketches)
            self.hole_params.extend(c.hole_params)
            if c.kind == "extend":
                self.extended.add(c.key)
            # --keep-holes writes the extensions' sketches, which a drop would no longer match
            self.prune_due |= c.kind in ("extend", "simplify") and not self.opts.keep_holes
            prev = c.state
        self.seen.add(hashlib.sha256(text.encode()).hexdigest())
        self.state = compiled
        return True

    # ------------------------------------------------------------------ the steps
    def optimize(self, base: _State, i: int) -> _Cand | None:
        rule = base.policy.rules[i]
        # Only params declared in this file can be retuned in it (not those of a `use`d file).
        free = [p for p in params_of(rule.pred) if p in base.params and _declared_in(base.policy, p, self.path)]
        foreign = [p for p in params_of(rule.pred) if p in base.params and p not in free]
        if foreign:
            note = f"line {rule.line}: {', '.join(foreign)} declared in another file; not retuned here"
            if note not in self.notes:
                self.notes.append(note)
        if not free:
            return None
        _, masks, _ = rule_masks(base.policy, self.train, base.params, self.late_train)
        targets = []
        try:
            for j, r in enumerate(base.policy.rules):
                if any(p in free for p in params_of(r.pred)):
                    pos, neg = masks[j]
                    form = partial_eval(r.pred, self.train, free, base.params)
                    targets.append(srtr.Target(form, pos, neg, self.train.weight))
        except NotLinear as exc:
            self.notes.append(f"line {rule.line}: parameters not optimized ({exc})")
            return None
        units: dict[str, Fraction] = {}
        scales: dict[str, float] = {}
        for p in free:
            u = edit.literal_unit(base.comp, p)
            unit = unit_from_text(u, NOWHERE)[0] if u else None
            units[p] = Fraction(1) if unit is None else unit.scale
            scales[p] = max(abs(base.params[p]), srtr.scale_floor(units[p]))
        res = srtr.optimize(
            targets, base.params, free, scales, units, timeout_s=self.call_budget(), seed=self.opts.seed
        )
        if res.status == "timeout":
            self.notes.append(f"line {rule.line}: the parameter solver ran out of budget; kept its best model")
        if not res.changed:
            return None
        key = _key(base.policy, i)
        edits = [edit.param_default(base.comp, p, res.texts[p]) for p in res.changed]
        cost = objective.move_cost([(base.params[p], res.values[p], scales[p]) for p in res.changed])
        new = self._try(base, edits, srtr.with_params(base.policy, res.values), key, atoms=cost,
                        pair=(rule.source, rule.target))
        if new is None:
            return None
        detail = ", ".join(f"{p}: {base.params[p]:g} → {res.values[p]:g}" for p in res.changed)
        return _Cand(new, "params", key, detail, f"{res.method}/{res.status}", atoms=cost)

    def extend_rule(self, base: _State, i: int) -> _Cand | None:
        rule = base.policy.rules[i]
        key = _key(base.policy, i)
        if (self.opts.keep_holes and key in self.extended) or rule.pred_span.file != self.path:
            return None
        # Lines of a block with several sources share one predicate text: repair it on all their examples.
        group = [j for j, r in enumerate(base.policy.rules) if r.pred_span == rule.pred_span]
        values, masks, _ = rule_masks(base.policy, self.train, base.params, self.late_train)
        pos = np.logical_or.reduce([masks[j][0] for j in group])
        neg = np.logical_or.reduce([masks[j][1] for j in group])
        text = base.text[rule.pred_span.start_pos : rule.pred_span.end_pos]

        def fitted(positive: BoolArray, negative: BoolArray) -> Extension | None:
            return extend(
                rule.pred,
                text,
                values[i],
                positive,
                negative,
                self.train.weight,
                self.train,
                self.feature_set(),
                max_atoms=self.opts.max_atoms,
                prefix=f"{guard.snake(rule.source)}_{guard.snake(rule.target)}",
                taken=self.taken_names(base),
                deadline=self.deadline,
                jobs=self.opts.jobs,
            )

        ext = fitted(pos, neg)
        if ext is None:
            return None
        lines = [render.param_decl(p.name, p.dim, _num(p.default)) for p in ext.params]
        edits = [edit.replace_predicate(rule, _fitted(ext.text, rule.pred_span.col - 1,
                                                      _rest_of_line(base.text, rule.pred_span.end_pos)), self.path)]
        if lines:
            edits.append(edit.new_params(base.comp, base.text, lines))
        atoms = max(1, ir.atom_count(ext.pred) - ir.atom_count(rule.pred))
        new = self._try(base, edits, with_predicate(base.policy, group, ext.pred, ext.params), key,
                        atoms=atoms, pair=(rule.source, rule.target))
        if new is None or not self._holds_out(fitted, values[i], pos, neg, atoms, (rule.source, rule.target)):
            return None
        status = "timeout" if ext.timed_out else "ok"
        return _Cand(new, "extend", key, f"{ext.fault}: {ext.shape}", status, ((ext.text, ext.sketch),), tuple(lines),
                     atoms)

    def _holds_out(self, fitted: Callable[[BoolArray, BoolArray], Extension | None], holds: BoolArray,
                   pos: BoolArray, neg: BoolArray, atoms: float, pair: tuple[str, str]) -> bool:
        """Whether an extension, refitted on all folds of episodes but one, gains its atoms' price on the
        line's examples of the fold it did not see (objective.held_out_gain): a fit to one episode's
        accidents gains nothing there."""
        w = self.train.weight
        right_before = (pos & holds) | (neg & ~holds)

        def fit(train: BoolArray) -> Callable[[BoolArray], float] | None:
            ext = fitted(pos & train, neg & train)
            if ext is None:
                return None
            right_after = (pos & ext.holds) | (neg & ~ext.holds)
            return lambda test: float(w[right_after & test].sum()) - float(w[right_before & test].sum())

        folds = objective.episode_folds(self.train.episode)
        if not folds:
            return True  # one episode: nothing to hold out, and the in-sample gain has been checked
        return objective.held_out_gain(fit, folds) >= self.gain_per_atom(pair) * atoms - 1e-9

    def add_guard(self) -> bool:
        """The guard (guard.py) that gains most on held-out episodes, over every target without one."""
        st = self.state
        if self.guards_done:
            return False
        sources = guard.own_sources(st.policy, self.path)
        found: list[guard.Guard] = []
        for target in st.policy.domain.actions:
            if target in self.guarded or self.out_of_time():
                continue
            g = guard.find(st.policy, self.train, st.params, self.late_train, self.feature_set(), target, sources,
                           taken=self.taken_names(st), deadline=self.deadline, jobs=self.opts.jobs)
            if g is not None:
                found.append(g)
        for g in sorted(found, key=lambda g: -g.held_out):
            lines = [render.param_decl(p.name, p.dim, _num(p.default)) for p in g.params]
            edits = [edit.new_fn(st.comp, st.text, _fn_line(g.name, g.text)),
                     edit.guard_block(st.comp, st.text, g.sources, g.target, f"{g.name}()",
                                      after=len(self.guard_lines))]
            if lines:
                edits.append(edit.new_params(st.comp, st.text, lines))
            new = self._try(st, edits, guard.with_guard(st.policy, g, self.path, after=sum(self.guard_lines)), None)
            if new is None:
                continue
            detail = (f"new first line `to {g.target} when {g.name}()` from {', '.join(g.sources)}, "
                      f"{g.name}() = {g.text} (gains {g.gain:g} examples, {g.held_out:g} on held-out episodes)")
            cand = _Cand(new, "guard", (", ".join(g.sources), g.target, 0), detail,
                         "timeout" if g.timed_out else "ok", (), tuple(lines), g.atoms)
            if self.commit([cand]):
                self.guarded.add(g.target)
                self.guard_lines.append(len(g.sources))
                return True
        self.guards_done = True
        return False

    def add_missing(self) -> bool:
        st = self.state
        for m in st.loc.missing:
            if self.out_of_time():
                return False
            _, _, end = rule_masks(st.policy, self.train, st.params)
            actions = st.policy.domain.actions
            pos = end[m.source] & (self.train.next == actions.index(m.target))
            neg = end[m.source] & ~pos & ~self.late_train(actions.index(m.source), actions.index(m.target))
            if not pos.any():
                continue
            h = synthesize_predicate(
                self.feature_set(),
                pos,
                neg,
                self.train.weight,
                max_atoms=self.opts.max_atoms,
                param_prefix=f"{guard.snake(m.source)}_{guard.snake(m.target)}",
                taken_names=self.taken_names(st),
                deadline=self.deadline,
                jobs=self.opts.jobs,
            )
            hv = vector.eval_expr(h.pred, self.train, {p.name: _num(p.default) for p in h.params})
            w = self.train.weight
            if float(w[pos & hv].sum()) <= float(w[neg & hv].sum()):
                continue  # the line would take more wrong switches than right ones
            lines = [render.param_decl(p.name, p.dim, _num(p.default)) for p in h.params]
            edits = [edit.new_rule(st.comp, st.text, st.policy, m.source, m.target, h.text, order=1)]
            if lines:
                edits.append(edit.new_params(st.comp, st.text, lines))
            new = self._try(st, edits, with_rule(st.policy, m.source, m.target, h.pred, h.params), None,
                            atoms=ir.atom_count(h.pred), pair=(m.source, m.target))
            if new is None:
                continue
            k = sum(1 for r in st.policy.rules if r.source == m.source and r.target == m.target)
            cand = _Cand(
                new,
                "new_rule",
                (m.source, m.target, k),
                f"new line `to {m.target} when {h.text}`",
                "timeout" if h.timed_out else "ok",
                ((h.text, "??"),),
                tuple(lines),
            )
            if self.commit([cand]):
                return True
        return False

    def prune(self) -> bool:
        """Drop an operand repairs added to a line this repair extended whose atoms no longer pay
        (simplify.py): of the drops that lose fewer examples than their atoms' price, the one that saves most."""
        st = self.state
        self.prune_due = False
        best: tuple[float, _Cand] | None = None
        done: set[int] = set()
        for i, rule in enumerate(st.policy.rules):
            key = _key(st.policy, i)
            start = rule.pred_span.start_pos
            if key not in self.extended or rule.pred_span.file != self.path or start in done:
                continue
            done.add(start)
            price = self.gain_per_atom((rule.source, rule.target))
            pred = edit.rule_predicate(st.comp, rule)
            for d in simplify.drops(pred, self.protected):
                cand = self._dropped(st, rule, key, pred, d)
                if cand is None:
                    continue
                lost = (st.loc.lenient_satisfaction - cand.state.loc.lenient_satisfaction) * len(self.demos)
                saved = price * d.atoms - lost
                if saved > 1e-9 and (best is None or saved > best[0]):
                    best = saved, cand
        return best is not None and self.commit([best[1]])

    def _dropped(self, st: _State, rule: ir.Rule, key: tuple[str, str, int], pred: ast.Expr,
                 d: simplify.Drop) -> _Cand | None:
        """The candidate state with `d` applied to `rule`'s predicate (`pred`, as parsed) and the params it
        orphans removed."""
        span = rule.pred_span
        spliced = edit.replace_predicate(rule, _fitted(print_expr(d.pred), span.col - 1,
                                                      _rest_of_line(st.text, span.end_pos)), self.path)
        orphans = simplify.orphaned(edit.module_of(st.comp), pred, d)
        orphans &= {p.name for p in st.policy.params if _declared_in(st.policy, p.name, self.path)}
        edits = (spliced, *edit.drop_params(st.comp, st.text, orphans))
        text = edit.apply(st.text, edits)
        if hashlib.sha256(text.encode()).hexdigest() in self.seen:
            return None
        compiled = self._state(text)
        if compiled is None:
            return None
        if st.keep_sat is not None and compiled.keep_sat is not None and compiled.keep_sat < st.keep_sat - 1e-12:
            return None
        if len(compiled.loc.faulty) > len(st.loc.faulty):
            return None  # --min-score binds: a drop may cost examples, never a line its passing score
        state = replace(compiled, text=st.text, comp=st.comp, edits=edits)  # pending, as every candidate
        detail = f"dropped `{print_expr(d.dropped)}`" + (f", param {', '.join(sorted(orphans))}" if orphans else "")
        return _Cand(state, "simplify", key, detail, "ok", atoms=-float(d.atoms))

    def run(self) -> None:
        self.seen.add(hashlib.sha256(self.state.text.encode()).hexdigest())
        rounds = 4 * (len(self.state.policy.rules) + len(self.state.loc.missing)) + 4
        for _ in range(rounds):
            if self.out_of_time() or not self.step():
                break

    def fix(self, i: int) -> bool:
        """SRTR on line i; if that leaves it below --min-score, the best of SRTR alone, extending P as it
        was, and extending it after SRTR, by the line's score among the extensions that earn their atoms
        (`_earns`); ties go to the single, smaller change; a perfect plain extension wins."""
        st = self.state
        key = _key(st.policy, i)
        tuned = self.optimize(st, i)
        if tuned is not None and self.opts.params_only:
            return self.commit([tuned])
        if self.opts.params_only or self.out_of_time():
            return False
        extended: list[list[_Cand]] = []
        plain = self.extend_rule(st, i)
        if plain is not None:
            extended.append([plain])
        perfect = plain is not None and self.score_of(plain.state, key) == 1.0
        if tuned is not None and not perfect and not self.out_of_time():  # nothing to gain past a perfect P'
            on_top = self.extend_rule(tuned.state, i)
            if on_top is not None:
                extended.append([tuned, on_top])
        pair = (key[0], key[1])
        chains = [[tuned]] if tuned is not None else []
        chains += [c for c in extended if tuned is None or self._earns(c, tuned, pair)]

        def rank(c: list[_Cand]) -> tuple[float, float, int]:
            return self.score_of(c[-1].state, key) or 0.0, c[-1].state.loc.satisfaction, -len(c)

        return any(self.commit(c) for c in sorted(chains, key=rank, reverse=True))

    def _earns(self, chain: list[_Cand], tuned: _Cand, pair: tuple[str, str]) -> bool:
        """Whether an extension chain makes more demonstrations agree than SRTR alone (`tuned`) by what
        each of its atoms must earn (`_gains_enough`), as `_better` asks of it against the committed policy.

        Beating the committed policy is not enough: when SRTR alone gets a line nearly as right, an
        extension that fits a few more examples mostly fits this demonstration set's accidents. On ten
        short greedy demonstrations, Follow → Halt with its threshold moved from 2 m to 0.9 m scores 0.99;
        `(P && !human_present[0]) || human_pos[0].x > 1.7 m`, which drops P and halts far behind every
        walker a nice robot follows, scores 1.0: one example more for two atoms.
        """
        return self._gains_enough(chain[-1].state, tuned.state, sum(c.atoms for c in chain if c is not tuned), pair)

    def step(self) -> bool:
        """One accepted change (then the caller re-localizes), or False when nothing more helps.

        Guards first: where one condition explains the faults of several lines, it is the smaller change."""
        if not self.opts.params_only and self.add_guard():
            return True
        if self.prune_due and self.prune():
            return True
        for t in self.state.loc.faulty:  # file order: earlier lines decide what later lines see
            key = _key(self.state.policy, t.rule_index)
            if key in self.failed:
                continue
            if self.out_of_time():
                return False
            if self.fix(t.rule_index):
                return True
            self.failed.add(key)
        return not self.opts.params_only and not self.out_of_time() and self.add_missing()


def _rest_of_line(text: str, end: int) -> int:
    """How many characters follow position `end` on its line (`;` and any trailing comment)."""
    stop = text.find("\n", end)
    return len((text[end:] if stop < 0 else text[end:stop]).rstrip())


def _fitted(pred: str, column: int, tail: int = 1) -> str:
    """A predicate spliced in at `column`, followed on its last line by `tail` characters (the `;` and a
    trailing comment the line keeps): as written where its line still fits in MAX_COLUMNS (the user's own
    P stays byte-identical), else laid out as `idipsc fmt` would, the last line leaving room for the tail."""
    if "\n" not in pred and column + len(pred) + tail <= MAX_COLUMNS:
        return pred
    return wrap_condition(pred, column, tail=tail)


def _fn_line(name: str, body: str) -> str:
    """`fn NAME() -> bool = BODY;` as `idipsc fmt` writes it (the formatter itself lays it out: a long body
    on its own lines, indented 4, its `&&`/`||` leading the next)."""
    return format_text(f"fn {name}() -> bool = {body};").rstrip("\n")


def _num(x: float | None) -> float:
    return 0.0 if x is None else float(x)


def repair(
    path: str, text: str, demos: Examples, keep: Examples | None = None, opts: Options | None = None
) -> RepairResult:
    """Repair the policy `text` (standing for `path`) against `demos`, keeping `keep` working."""
    o = opts or Options()
    run = _Run(path, text, demos, keep, o)
    first = run.state
    run.run()
    final = run.state
    out = final.text
    if o.keep_holes:
        out = edit.resketch(out, compile_file(path, text=out), run.sketches, run.hole_params)
    scores = []
    for i, r in enumerate(final.policy.rules):
        key = _key(final.policy, i)
        scores.append(
            PredicateScore(r.source, r.target, r.line, run.score_of(first, key), final.loc.transitions[i].score)
        )
    reached = not final.loc.faulty and not final.loc.missing
    if run.timed_out:
        run.notes.append("out of time: this is the best policy found so far")
    return RepairResult(
        out,
        text,
        edit.unified_diff(text, out, path),
        tuple(run.changes),
        tuple(scores),
        first.loc,
        final.loc,
        first.keep_sat,
        final.keep_sat,
        reached,
        run.timed_out,
        tuple(run.notes),
    )


__all__ = ["Change", "Options", "PredicateScore", "RepairResult", "repair"]
