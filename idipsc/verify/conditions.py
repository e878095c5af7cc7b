"""Whether a condition can hold, and whether it can fail, in the states a policy's assumptions allow.

Repair asks it of every line it writes: a condition that can never hold is a line that is never taken, and
one that always holds overrides everything after it, whatever the state; neither is a minimal change, and
a threshold past the end of what its feature can reach (a distance below 0 m) makes one. The sound model
(floats.py) decides: "never" only when no state of it satisfies the condition, so none of the
interpreter's does; z3 reaching its budget decides nothing.
"""

from __future__ import annotations

from collections.abc import Mapping

from idipsc import ir
from idipsc.recursion import deep_recursion
from idipsc.verify.encode import Encoder, Unsupported
from idipsc.verify.floats import Floats, conj, neg
from idipsc.verify.query import claims
from idipsc.verify.solver import solve

BUDGET_S = 1.0  # z3 work per question (its rlimit, see synth/maxsmt.py): a line's condition is small


def constant_truth(policy: ir.Policy, expr: ir.Expr, params: Mapping[str, float] | None = None, *,
                   budget_s: float = BUDGET_S) -> bool | None:
    """True: `expr` holds in every state the assumptions allow; False: in none; None: it can go either
    way, or z3 could not tell within the budget, or the encoder does not model some part of it."""
    enc = Encoder(Floats(sound=True, prefix="cond"), dict(params or policy.default_params()))
    with deep_recursion():
        try:
            facts = claims(enc, policy)
            holds = enc.boolean(expr)
        except Unsupported:
            return None
    if solve(conj(facts, holds), enc.floats.facts, budget_s=budget_s).verdict == "unsat":
        return False
    if solve(conj(facts, neg(holds)), enc.floats.facts, budget_s=budget_s).verdict == "unsat":
        return True
    return None


def constant_lines(policy: ir.Policy, before: ir.Policy | None = None, *, budget_s: float = BUDGET_S
                   ) -> list[tuple[ir.Rule, bool]]:
    """The `to` lines of `policy` not in `before` (same source, target and condition as printed) whose
    condition is constant, each with its constant truth."""
    from idipsc.synth.render import render  # the printer, to compare conditions as the file shows them

    old = set() if before is None else {(r.source, r.target, render(r.pred)) for r in before.rules}
    out: list[tuple[ir.Rule, bool]] = []
    for rule in policy.rules:
        if (rule.source, rule.target, render(rule.pred)) in old:
            continue
        truth = constant_truth(policy, rule.pred, budget_s=budget_s)
        if truth is not None:
            out.append((rule, truth))
    return out


__all__ = ["BUDGET_S", "constant_lines", "constant_truth"]
