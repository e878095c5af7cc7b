"""Predicate repair: classify a faulty predicate's errors and extend it (P kept) with synthesized holes."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
import numpy.typing as npt

from idipsc import ir
from idipsc.analysis import vector
from idipsc.analysis.lenient import LateStays
from idipsc.demos.examples import Examples
from idipsc.synth.enumerate import FeatureSet
from idipsc.synth.predicates import SynthResult, synthesize_predicate

BoolArray = npt.NDArray[np.bool_]
FloatArray = npt.NDArray[np.float64]
Fault = Literal["none", "false_positives", "false_negatives", "both"]
Shape = Literal["P && ??", "P || ??", "(P && ??) || ??", "??"]


@dataclass(frozen=True)
class Extension:
    """A repaired predicate: the IR, the text that replaces P's span, the sketch, and its new params."""

    fault: Fault
    shape: Shape
    pred: ir.Expr
    text: str
    sketch: str
    params: tuple[ir.Param, ...]
    before: float
    after: float
    holds: BoolArray
    timed_out: bool


def score(holds: BoolArray, positive: BoolArray, negative: BoolArray, weight: FloatArray) -> float:
    """Weighted share of the examples the predicate gets right (1 when it has none)."""
    total = float(weight[positive | negative].sum())
    if total == 0:
        return 1.0
    return float(weight[(positive & holds) | (negative & ~holds)].sum()) / total


def classify(holds: BoolArray, positive: BoolArray, negative: BoolArray) -> Fault:
    """False positives (P holds on a negative), false negatives (P fails a positive), both, or none."""
    fp = bool((negative & holds).any())
    fn = bool((positive & ~holds).any())
    if fp and fn:
        return "both"
    return "false_positives" if fp else ("false_negatives" if fn else "none")


def _is_or(e: ir.Expr) -> bool:
    return isinstance(e, ir.Logic) and e.op == "||"


def _wrap(text: str, e: ir.Expr) -> str:
    """Parenthesize an operand of `&&` when it is a top-level `||` (precedence: `&&` binds tighter). The
    text decides, not the IR: a call of a `fn` whose body is an `||` is one operand as written."""
    return f"({text})" if _is_or(e) and _or_outside_parens(text) else text


def _or_outside_parens(text: str) -> bool:
    depth = 0
    for i, ch in enumerate(text):
        depth += (ch == "(") - (ch == ")")
        if depth == 0 and text.startswith("||", i):
            return True
    return False


def extend(
    pred: ir.Expr,
    pred_text: str,
    holds: BoolArray,
    positive: BoolArray,
    negative: BoolArray,
    weight: FloatArray,
    examples: Examples,
    features: FeatureSet,
    *,
    max_atoms: int = 3,
    prefix: str = "p",
    taken: frozenset[str] = frozenset(),
    deadline: float | None = None,
    jobs: int = 1,
) -> Extension | None:
    """The best extension of P that raises its score on (positive, negative), or None.

    `holds` is P's value on every example of `examples` (which `features` was built from). P is kept in
    every shape; a constant P (`false`, `true`) is replaced by the hole instead, since `false || H` is H —
    which is also why a `false` start ends after one bounded synthesis rather than looping as pips does.
    """
    before = score(holds, positive, negative, weight)
    fault = classify(holds, positive, negative)
    if fault == "none":
        return None
    names = set(taken)

    def hole(where: BoolArray) -> tuple[SynthResult, BoolArray]:
        h = synthesize_predicate(
            features,
            positive & where,
            negative & where,
            weight,
            max_atoms=max_atoms,
            param_prefix=prefix,
            taken_names=frozenset(names),
            deadline=deadline,
            jobs=jobs,
        )
        names.update(p.name for p in h.params)
        return h, _values(h, examples)

    def result(
        shape: Shape,
        new: ir.Expr,
        text: str,
        sketch: str,
        params: tuple[ir.Param, ...],
        truth: BoolArray,
        timed_out: bool,
    ) -> Extension | None:
        after = score(truth, positive, negative, weight)
        if after <= before:
            return None
        return Extension(fault, shape, new, text, sketch, params, before, after, truth, timed_out)

    if isinstance(pred, ir.Const):
        h, hv = hole(np.ones_like(holds))
        return result("??", h.pred, h.text, "??", h.params, hv, h.timed_out)
    p_and = _wrap(pred_text, pred)
    strengthen = weaken = None
    q = holds
    if fault in ("false_positives", "both"):
        # Positives where P holds must keep the hole true; negatives where P holds should make it false.
        h, hv = hole(holds)
        if score(holds & hv, positive, negative, weight) > before:
            strengthen, q = h, holds & hv
    if fault in ("false_negatives", "both"):
        # Negatives where P (so far) is false must keep the hole false; positives there should make it true.
        h, hv = hole(~q)
        if score(q | hv, positive, negative, weight) > score(q, positive, negative, weight):
            weaken, q = h, q | hv
    timed_out = any(h.timed_out for h in (strengthen, weaken) if h is not None)
    if strengthen is not None and weaken is not None:  # both: strengthen first, then weaken; P stays inside
        s1, s2 = strengthen, weaken
        return result(
            "(P && ??) || ??",
            ir.Logic("||", ir.Logic("&&", pred, s1.pred), s2.pred),
            f"({p_and} && {_wrap(s1.text, s1.pred)}) || {s2.text}",
            f"({p_and} && ??) || ??",
            s1.params + s2.params,
            q,
            timed_out,
        )
    if strengthen is not None:
        return result(
            "P && ??",
            ir.Logic("&&", pred, strengthen.pred),
            f"{p_and} && {_wrap(strengthen.text, strengthen.pred)}",
            f"{p_and} && ??",
            strengthen.params,
            q,
            timed_out,
        )
    if weaken is not None:
        return result(
            "P || ??",
            ir.Logic("||", pred, weaken.pred),
            f"{pred_text} || {weaken.text}",
            f"{pred_text} || ??",
            weaken.params,
            q,
            timed_out,
        )
    return None


def _values(h: SynthResult, examples: Examples) -> BoolArray:
    """The synthesized hole's value on every example, at its new params' values."""
    params = {p.name: p.default for p in h.params if p.default is not None}
    return np.asarray(vector.eval_expr(h.pred, examples, params), dtype=np.bool_)


def with_predicate(policy: ir.Policy, rules: Sequence[int], pred: ir.Expr, params: Sequence[ir.Param]) -> ir.Policy:
    """The policy with these rules' predicate replaced and the new params declared (no recompiling)."""
    new = tuple(replace(r, pred=pred) if j in rules else r for j, r in enumerate(policy.rules))
    return replace(policy, params=policy.params + tuple(params), rules=new)


def with_rule(policy: ir.Policy, source: str, target: str, pred: ir.Expr, params: Sequence[ir.Param]) -> ir.Policy:
    """The policy with a new line `to target when pred` after the source's last line."""
    last = max((j for j, r in enumerate(policy.rules) if r.source == source), default=len(policy.rules) - 1)
    rule = ir.Rule(source, target, pred, 0)
    rules = (*policy.rules[: last + 1], rule, *policy.rules[last + 1 :])
    return replace(policy, params=policy.params + tuple(params), rules=rules)


def rule_masks(
    policy: ir.Policy, ex: Examples, params: dict[str, float], late: LateStays | None = None
) -> tuple[dict[int, BoolArray], list[tuple[BoolArray, BoolArray]], dict[str, BoolArray]]:
    """Each rule's value, its (positive, negative) examples among those reaching it, and what reaches
    the end of each source's lines. With `late`, the stays just before a demonstrated switch of a
    rule's pair are not among its negatives (see analysis/lenient.py).

    A stay line (`from Halt { to Halt when … }`) decides a stay only where the lines after it would leave:
    elsewhere the robot stays without it. So its positives are those stays alone. Counted on every stay (a
    hundred to each exit), "stay whenever" looked right: `|| abs(goal.y) < 0.01 m` grown onto a GoAlone
    stay line kept a robot from ever halting.
    """
    values = vector.rule_values(policy, ex, params)
    index = {a: k for k, a in enumerate(policy.domain.actions)}
    taken = {a: np.zeros(len(ex), dtype=np.bool_) for a in policy.domain.actions}
    out: list[tuple[BoolArray, BoolArray]] = []
    for i, r in enumerate(policy.rules):
        reach = (ex.prev == index[r.source]) & ~taken[r.source]
        wanted = ex.next == index[r.target]
        neg = reach & ~wanted
        if late is not None:
            neg &= ~late(index[r.source], index[r.target])
        pos = reach & wanted
        if r.source == r.target:
            pos &= _later_lines_leave(policy, values, i)
        out.append((pos, neg))
        taken[r.source] = taken[r.source] | (reach & values[i])
    end = {a: (ex.prev == index[a]) & ~taken[a] for a in policy.domain.actions}
    return values, out, end


def _later_lines_leave(policy: ir.Policy, values: dict[int, BoolArray], i: int) -> BoolArray:
    """Where the first of the lines after line i (of its source) that holds goes elsewhere."""
    source = policy.rules[i].source
    decided = np.zeros_like(values[i])
    leave = np.zeros_like(values[i])
    for j in range(i + 1, len(policy.rules)):
        r = policy.rules[j]
        if r.source != source:
            continue
        fire = values[j] & ~decided
        if r.target != source:
            leave |= fire
        decided |= fire
    return leave


__all__ = ["Extension", "Fault", "Shape", "classify", "extend", "rule_masks", "score", "with_predicate", "with_rule"]
