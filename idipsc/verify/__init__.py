"""`idipsc verify`: prove a policy's properties with z3, or refute them with a replayed counterexample.

floats.py models doubles, encode.py the IR, query.py the question asked, solver.py the z3 call,
replay.py the interpreter's side and prove.py the procedure; docs/VERIFY.md says what is proved.
"""

from __future__ import annotations

from idipsc.verify.prove import DEFAULT_TIMEOUT, Outcome, Status, check_policy, check_property, holds_all, vacuous

__all__ = ["DEFAULT_TIMEOUT", "Outcome", "Status", "check_policy", "check_property", "holds_all", "vacuous"]
