"""`check`'s warning for a property that says nothing: no state meets its `when` and the assumptions."""

from __future__ import annotations

from idipsc import ir
from idipsc.diagnostics import Diagnostic, warning
from idipsc.verify.prove import vacuous


def vacuity_warnings(policy: ir.Policy, *, budget_s: float = 1.0) -> list[Diagnostic]:
    """A `vacuous` warning per property whose `when` can never hold under the assumptions (proved so with
    the sound model; a property z3 cannot decide within the budget is not warned about)."""
    under = " under the assumptions" if policy.assumptions else ""
    return [warning("vacuous", f"property {p.name!r} is vacuous: its `when` can never hold{under}", p.span,
                    "so it holds whatever the policy does; check its condition and the `assume` lines")
            for p in policy.properties if vacuous(policy, p, budget_s=budget_s)]


__all__ = ["vacuity_warnings"]
