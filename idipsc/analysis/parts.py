"""What each part of a `||` line decides on its own: where the check report points at a disjunct that does
more harm than good.

A line's score counts its stays, and stays dominate, so a line can score well while one of its parts only
misfires. Repair only ever adds to a predicate (`|| ??`), and a part added in one round for a few switches
stays when later demonstrations show it firing wrongly: in the door experiment's last round NiceDoor-I's
Halt → GoAlone scored 0.94, but its `abs(dot(goal, human_vel[2])) > 32 m²/s` alone made 9 of the line's
switches and 106 of its wrong ones at the closed door; deleting it by hand lifted door success from 85.5%
to 94.0%. (The experiment's rounds now hold a line to localize.ROUND_MIN_SCORE, where that line is faulty
and SRTR retunes the part.) Letting repair delete such parts did worse on average (README), but a person
reading the report can judge which to delete or retune.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from idipsc import ir
from idipsc.analysis.localize import MIN_MISSES, Localization, reach_masks
from idipsc.analysis.vector import CHUNK, Value, eval_expr, rule_values
from idipsc.demos.examples import BoolArray, Examples


@dataclass(frozen=True)
class PartScore:
    """One disjunct of a `to` line's top-level `||` chain, judged where it alone holds."""

    rule_index: int
    part: int  # its place in the chain, from 0
    parts: int  # how many disjuncts the chain has
    expr: ir.Expr
    alone_right: int  # the line's switches that only this part makes
    alone_wrong: int  # the line's false positives that only this part causes

    @property
    def harmful(self) -> bool:
        """Misfires at least MIN_MISSES times where it alone holds, and more often than it switches rightly."""
        return self.alone_wrong >= MIN_MISSES and self.alone_wrong > self.alone_right

    def to_json(self) -> dict[str, object]:
        return {"part": self.part, "parts": self.parts, "alone_right": self.alone_right,
                "alone_wrong": self.alone_wrong, "harmful": self.harmful}


def disjuncts(e: ir.Expr) -> list[ir.Expr]:
    """The operands of a predicate's top-level `||` chain (just the predicate when it is no `||`)."""
    if isinstance(e, ir.Logic) and e.op == "||":
        return disjuncts(e.left) + disjuncts(e.right)
    return [e]


def part_scores(policy: ir.Policy, examples: Examples, loc: Localization,
                params: Mapping[str, float] | None = None) -> tuple[PartScore, ...]:
    """Every disjunct of every `||` line of `policy`, on the examples `loc` localized (same `params`).

    The counts are sums over examples, so the examples go a chunk at a time (vector.CHUNK): every
    subexpression's value is kept while a chunk is scored, which over all of a long recording would be most
    of a check's memory."""
    merged = {**policy.default_params(), **(params or {})}
    index = {a: k for k, a in enumerate(policy.domain.actions)}
    lines = [(t, disjuncts(policy.rules[t.rule_index].pred)) for t in loc.transitions]
    lines = [(t, chain) for t, chain in lines if len(chain) >= 2]
    if not lines:
        return ()
    n = len(examples)
    wrong_at: dict[int, BoolArray] = {}
    for t, _ in lines:
        wrong = np.zeros(n, dtype=np.bool_)
        wrong[t.false_positive_examples] = True
        wrong_at[t.rule_index] = wrong
    counts = {(t.rule_index, k): [0, 0] for t, chain in lines for k in range(len(chain))}
    for lo in range(0, n, CHUNK):
        rows = np.arange(lo, min(n, lo + CHUNK))
        part = examples.subset(rows)
        memo: dict[int, Value] = {}
        values = rule_values(policy, part, merged, memo=memo)
        reach = reach_masks(policy, part, values)
        for t, chain in lines:
            rule = policy.rules[t.rule_index]
            held = [np.asarray(eval_expr(d, part, merged, memo=memo), dtype=np.bool_) for d in chain]
            positive = reach[t.rule_index] & (part.next == index[rule.target])
            wrong = wrong_at[t.rule_index][rows]
            only_one: BoolArray = np.sum(held, axis=0) == 1  # where exactly one part holds, that part decides
            for k, h in enumerate(held):
                alone = h & only_one
                counts[(t.rule_index, k)][0] += int((positive & alone).sum())
                counts[(t.rule_index, k)][1] += int((wrong & alone).sum())
    return tuple(PartScore(t.rule_index, k, len(chain), d, *counts[(t.rule_index, k)])
                 for t, chain in lines for k, d in enumerate(chain))


__all__ = ["PartScore", "disjuncts", "part_scores"]
