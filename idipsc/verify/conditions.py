"""Whether a condition can hold, and whether it can fail, in the states a policy's assumptions allow.

Repair asks it of every line it writes: a condition that can never hold is a line that is never taken, and
one that always holds overrides everything after it, whatever the state; neither is a minimal change, and
a threshold past the end of what its feature can reach (a distance below 0 m) makes one. The sound model
(floats.py) decides: "never" only when no state of it satisfies the condition, so none of the
interpreter's does; z3 reaching its budget decides nothing.
"""

from __future__ import annotations

from dataclasses import replace

from idipsc import ir
from idipsc.verify.prove import check_property

BUDGET_S = 1.0  # z3 work per solver call (its rlimit, see synth/maxsmt.py): a line's condition is small


def _never(policy: ir.Policy, expr: ir.Expr, budget_s: float) -> bool:
    """Whether `expr` is proved to hold in no state the assumptions allow: the property "never to B" of a
    one-line policy `from A to B when expr`, so that the prover's coarse-to-exact models and its replayed
    counterexamples decide it (a state that satisfies `expr` is a counterexample)."""
    a, b = policy.domain.actions[0], policy.domain.actions[1]
    probe = replace(policy, rules=(ir.Rule(a, b, expr, 0),),
                    properties=(ir.Property("never", "never", (a,), b, ir.Const(True, ir.BOOL), 0),))
    return check_property(probe, probe.properties[0], budget_s=budget_s).status == "proved"


def constant_truth(policy: ir.Policy, expr: ir.Expr, *, budget_s: float = BUDGET_S) -> bool | None:
    """True: `expr` holds in every state the assumptions allow; False: in none; None: it can go either
    way, or z3 could not tell within the budget, or the encoder does not model some part of it."""
    if len(policy.domain.actions) < 2:
        return None  # one action: no line can be written, and no probe built
    if _never(policy, expr, budget_s):
        return False
    if _never(policy, ir.Not(expr), budget_s):
        return True
    return None


def constant_lines(policy: ir.Policy, before: ir.Policy | None = None, *, budget_s: float = BUDGET_S
                   ) -> list[tuple[ir.Rule, bool]]:
    """The `to` lines of `policy` not in `before` (same source, target and condition, as IR) whose
    condition is constant, each with its constant truth. A condition written as a constant (`false`: a
    sketch's hole with no demonstration of its switch) says so itself and is not counted: the question is
    for constants hidden in thresholds and assumptions."""
    old = set() if before is None else {(r.source, r.target, r.pred) for r in before.rules}  # IR ignores spans
    out: list[tuple[ir.Rule, bool]] = []
    for rule in policy.rules:
        if (rule.source, rule.target, rule.pred) in old or ir.const_bool(rule.pred) is not None:
            continue
        truth = constant_truth(policy, rule.pred, budget_s=budget_s)
        if truth is not None:
            out.append((rule, truth))
    return out


__all__ = ["BUDGET_S", "constant_lines", "constant_truth"]
