"""A verdict as people and programs read it: a summary line, diagnostics at the property, a JSON object."""

from __future__ import annotations

from typing import Any

from idipsc import ir
from idipsc.diagnostics import Diagnostic, Severity, error, warning
from idipsc.domain import InputSpec
from idipsc.units import format_dim
from idipsc.verify.prove import Outcome
from idipsc.verify.replay import Replay


def number(x: float) -> str:
    """A double as its shortest exact text, without a trailing `.0`."""
    text = repr(float(x))
    return text[:-2] if text.endswith(".0") else text


def input_text(spec: InputSpec, value: Any) -> str:
    """`door_pos = (1.56, 0) m`, `human_present = [true, false, false]`: a value with its SI unit."""
    unit = "" if spec.kind == "bool" or format_dim(spec.dim) == "1" else " " + format_dim(spec.dim)

    def one(v: Any) -> str:
        if spec.kind == "bool":
            return "true" if v else "false"
        if spec.kind == "vec":
            return f"({number(v[0])}, {number(v[1])})"
        return number(v)

    body = one(value) if spec.size is None else "[" + ", ".join(one(v) for v in value) + "]"
    return f"{spec.name} = {body}{unit}"


def _choice(prop: ir.Property, r: Replay) -> str:
    how = f"chooses {r.chosen}" if r.rule is not None else f"stays in {r.chosen}"
    return f"from {r.source} the policy {how}" + (f", not {prop.target}" if prop.mode == "always" else "")


def counterexample_notes(policy: ir.Policy, r: Replay) -> list[str]:
    fired = (f"line {r.rule.line} (`to {r.rule.target}`) is the first line out of {r.source} that holds"
             if r.rule is not None else f"no line out of {r.source} holds")
    return [f"replayed on the interpreter: {fired}",
            *(input_text(spec, r.state[spec.name]) for spec in policy.domain.inputs)]


def diagnostics(policy: ir.Policy, outcome: Outcome) -> list[Diagnostic]:
    """A violated property is an error at it, with its counterexample; an unknown one a warning; a failed
    self-check an internal error."""
    prop = outcome.prop
    out: list[Diagnostic] = []
    if outcome.status == "violated" and outcome.counterexample is not None:
        r = outcome.counterexample
        out.append(error("violated", f"property {prop.name!r} is violated: {_choice(prop, r)}", prop.span,
                         *counterexample_notes(policy, r)))
    elif outcome.status == "unknown":
        out.append(warning("unproved", f"property {prop.name!r} is neither proved nor refuted: {outcome.reason}",
                           prop.span, "a larger --timeout may decide it" if outcome.limit else
                           "the encoding bounds rounding, sin, cos, angle, angle_diff and ^ loosely "
                           "(docs/VERIFY.md): a property that depends on their exact values is not proved"))
    for bug in outcome.bugs:
        out.append(Diagnostic("internal-error", bug, prop.span,
                              ("this is a bug in idipsc, not in your program; please report it with this file",),
                              Severity.ERROR))
    return out


def summary_line(path: str, outcome: Outcome) -> str:
    prop = outcome.prop
    head = f"{path}:{prop.line}: property {prop.name}: {outcome.status} ({outcome.seconds:.2f} s)"
    if outcome.status == "violated" and outcome.counterexample is not None:
        return f"{head}: {_choice(prop, outcome.counterexample)}"
    return head


def totals_line(path: str, outcomes: list[Outcome]) -> str:
    n = len(outcomes)
    counts = {s: sum(o.status == s for o in outcomes) for s in ("proved", "violated", "unknown")}
    return (f"{path}: {n} propert{'y' if n == 1 else 'ies'}: {counts['proved']} proved, {counts['violated']} "
            f"violated, {counts['unknown']} unknown")


def outcome_json(outcome: Outcome) -> dict[str, Any]:
    """One entry of the document's `properties` (docs/JSON.md)."""
    r = outcome.counterexample
    return {
        "name": outcome.prop.name,
        "line": outcome.prop.line,
        "status": outcome.status,
        "seconds": round(outcome.seconds, 3),
        "reason": outcome.reason,
        "counterexample": None if r is None else {"from": r.source, "chosen": r.chosen, "state": r.state,
                                                   "line": None if r.rule is None else r.rule.line},
    }


__all__ = ["counterexample_notes", "diagnostics", "input_text", "number", "outcome_json", "summary_line",
           "totals_line"]
