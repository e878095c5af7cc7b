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
from idipsc.analysis.vector import Value, eval_expr, rule_values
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
    """Every disjunct of every `||` line of `policy`, on the examples `loc` localized (same `params`)."""
    merged = {**policy.default_params(), **(params or {})}
    memo: dict[int, Value] = {}
    values = rule_values(policy, examples, merged, memo=memo)
    reach = reach_masks(policy, examples, values)
    index = {a: k for k, a in enumerate(policy.domain.actions)}
    out: list[PartScore] = []
    for t in loc.transitions:
        rule = policy.rules[t.rule_index]
        chain = disjuncts(rule.pred)
        if len(chain) < 2:
            continue
        held = [np.asarray(eval_expr(d, examples, merged, memo=memo), dtype=np.bool_) for d in chain]
        positive = reach[t.rule_index] & (examples.next == index[rule.target])
        wrong = np.zeros(len(examples), dtype=np.bool_)
        wrong[t.false_positive_examples] = True
        only_one: BoolArray = np.sum(held, axis=0) == 1  # where exactly one part holds, that part decides
        for k, (d, h) in enumerate(zip(chain, held, strict=True)):
            alone = h & only_one
            out.append(PartScore(t.rule_index, k, len(chain), d, int((positive & alone).sum()),
                                 int((wrong & alone).sum())))
    return tuple(out)


__all__ = ["PartScore", "disjuncts", "part_scores"]
