"""Counterexamples as demonstrations (`verify --counterexamples FILE.jsonl`), for `idipsc repair` to learn from.

Each counterexample gives examples: itself and, along each input, the farthest violating states around it
(where the violation starts and stops: what a threshold must be moved past), each with `prev` the source
action and `next` the action the property demands there. For `always to C`, that is C. For `never to C`,
it is what the policy would choose without its lines to C: the first other line out of the source that
holds, else staying; a violation by staying in C itself (no line holds) demands no particular action,
and gives no example.
"""

from __future__ import annotations

import numpy as np

from idipsc import interp, ir
from idipsc.demos.examples import Examples, InputArray
from idipsc.verify.prove import Outcome
from idipsc.verify.replay import Replay, edges


def demanded(policy: ir.Policy, prop: ir.Property, r: Replay) -> str | None:
    """The action the property asks for in the counterexample's state (None: it names none)."""
    if prop.mode == "always":
        return prop.target
    params = policy.default_params()
    for rule in policy.rules_from(r.source):
        if rule.target != prop.target and interp.evaluate(rule.pred, r.state, params) is True:
            return rule.target
    return None if r.source == prop.target else r.source


def counterexample_demos(policy: ir.Policy, outcomes: list[Outcome]) -> tuple[Examples, list[str]]:
    """One example per counterexample, each its own episode, source `verify:PROPERTY`; and notes on the
    counterexamples that give none."""
    rows: list[tuple[Replay, str, str]] = []
    notes: list[str] = []
    for o in outcomes:
        r = o.counterexample
        if o.status != "violated" or r is None:
            continue
        label = demanded(policy, o.prop, r)
        if label is None:
            notes.append(f"property {o.prop.name}: the policy stays in {r.source}, which the property forbids, "
                         "and no other action is demanded there: no demonstration written")
            continue
        rows.append((r, label, o.prop.name))
        for edge in edges(policy, o.prop, r):  # where the violation starts and stops, around it
            edge_label = demanded(policy, o.prop, edge)
            if edge_label is not None and all(edge.state != other.state for other, _, _ in rows):
                rows.append((edge, edge_label, o.prop.name))
    d = policy.domain
    n = len(rows)
    inputs: dict[str, InputArray] = {}
    for spec in d.inputs:
        dtype = np.bool_ if spec.kind == "bool" else np.float64
        inputs[spec.name] = np.array([r.state[spec.name] for r, _, _ in rows], dtype=dtype).reshape(n, *spec.shape)
    examples = Examples(
        domain=d,
        inputs=inputs,
        prev=np.array([d.actions.index(r.source) for r, _, _ in rows], dtype=np.int64),
        next=np.array([d.actions.index(label) for _, label, _ in rows], dtype=np.int64),
        episode=np.arange(n, dtype=np.int64),
        t=np.zeros(n, dtype=np.float64),
        weight=np.ones(n, dtype=np.float64),
        source=tuple(f"verify:{name}" for _, _, name in rows),
    )
    return examples, notes


__all__ = ["counterexample_demos", "demanded"]
