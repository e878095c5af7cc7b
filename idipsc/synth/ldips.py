"""LDIPS: a whole policy from demonstrations (one predicate per observed switch), and sketch filling."""

from __future__ import annotations

import re
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import assert_never

import numpy as np
import numpy.typing as npt

from idipsc import ir
from idipsc.analysis import vector
from idipsc.analysis.lenient import SYNTH_LENIENCY, LateStays
from idipsc.demos.examples import Examples
from idipsc.domain import Domain
from idipsc.pipeline import Compilation
from idipsc.resources import stdlib_path
from idipsc.synth import params as P
from idipsc.synth.enumerate import FeatureSet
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


def synthesize_policy(examples: Examples, features: FeatureSet, opts: Options) -> tuple[
        list[tuple[str, str, SynthResult]], list[RuleReport], bool]:
    """Rules in first-match order, per source action in domain order.

    As LDIPS does, each observed switch a1 → a2 first gets a predicate of its own on all examples of a1;
    the lines are ordered by that score (the most reliable first, then domain order: a specific case such
    as Pass must come before the general Follow it lies within), and each later line is learned again on
    the examples that still reach it (no earlier line of a1 fired on them), as the policy will run it.
    """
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
    return "".join(out)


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
           "policy_text", "synthesize_policy", "to_formula"]
