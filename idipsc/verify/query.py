"""What is asked of z3: "is there a state, meeting the assumptions, where a property fails from an action?".

The next action from `source` is the target of the first `to` line out of it whose predicate holds, else
`source` itself (the interpreter's `step`); a property fails where its `when` holds and that next action is
its target (`never`) or is not (`always`).
"""

from __future__ import annotations

import z3

from idipsc import ir
from idipsc.verify.encode import Encoder
from idipsc.verify.floats import conj, disj, neg


def picks(enc: Encoder, policy: ir.Policy, source: str, target: str) -> z3.BoolRef:
    """The condition under which the policy's next action from `source` is `target`."""
    options = []
    none_before: list[z3.BoolRef] = []  # no earlier line out of `source` holds
    for rule in policy.rules_from(source):
        pred = enc.boolean(rule.pred)
        if rule.target == target:
            options.append(conj(*none_before, pred))
        none_before.append(neg(pred))
    if source == target:  # no line holds: the action stays, which is choosing `target`
        options.append(conj(*none_before))
    return disj(*options)


def claims(enc: Encoder, policy: ir.Policy) -> z3.BoolRef:
    """Every assumption holds."""
    return conj(*(enc.boolean(a.pred) for a in policy.assumptions))


def violation(enc: Encoder, policy: ir.Policy, prop: ir.Property, source: str) -> z3.BoolRef:
    """A state where `prop` fails from `source` (with the assumptions, not with the encoder's facts)."""
    chosen = picks(enc, policy, source, prop.target)
    return conj(claims(enc, policy), enc.boolean(prop.pred), chosen if prop.mode == "never" else neg(chosen))


__all__ = ["claims", "picks", "violation"]
