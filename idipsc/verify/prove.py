"""Prove or refute each property: the ideal model finds counterexamples, the sound model proves.

1. From each source action of the property, the **ideal** model (exact reals, floats.py) is asked briefly
   for a violating state; the doubles nearest its values are replayed on the interpreter, and a violation
   the interpreter confirms is the answer.
2. Else, from each source, the **sound** model (every rounding bounded) is asked the same, coarsest first
   (operations as free values, refined where a model's values were impossible and mattered, at last all
   exact). No state at some level: proved from this source. A state: replayed; if the interpreter does not
   violate the property there, the state exists only in the model's approximation of floating point, and
   the answer is "unknown" (never "proved"), after a self-check that the model admits what the interpreter
   does there (else an internal error is reported).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Literal

from idipsc import ir
from idipsc.recursion import deep_recursion
from idipsc.verify.encode import Encoder, Unsupported
from idipsc.verify.floats import Floats, conj
from idipsc.verify.query import claims, violation
from idipsc.verify.refine import culprits, impossible
from idipsc.verify.replay import Replay, admits, replay_signed, simplified, state_of
from idipsc.verify.solver import solve

Status = Literal["proved", "violated", "unknown"]

DEFAULT_TIMEOUT = 10.0  # seconds of z3 work per solver call (z3's rlimit; see synth/maxsmt.py)

# The ideal model only looks for plain counterexamples, which the sound model would find too (with uglier
# numbers): it gets at most this much of the budget, so a hard nonlinear query there wastes little.
_IDEAL_BUDGET = 1.0

# After this many rounds of refinement, every operation is encoded exactly.
_MAX_ROUNDS = 6

# What the sound model knows of each primitive it does not encode exactly (floats.py), for reasons.
_APPROXIMATED = {"^": "`^` (libm's pow)", "sin": "sin", "cos": "cos", "angle": "angle (atan2)",
                 "angle_diff": "angle_diff"}


@dataclass(frozen=True)
class Outcome:
    """A property's verdict. `counterexample` is the interpreter's replay of a violating state; `reason`
    says why a property is unknown; `bugs` are self-checks that failed (each an internal error)."""

    prop: ir.Property
    status: Status
    seconds: float
    counterexample: Replay | None = None
    reason: str | None = None
    bugs: tuple[str, ...] = ()
    limit: bool = False  # unknown because z3 reached its work limit (a larger budget may decide it)


@dataclass(frozen=True)
class _Source:
    status: Status
    counterexample: Replay | None = None
    reason: str | None = None
    bug: str | None = None
    limit: bool = False


def _limit(reason: str | None, budget_s: float) -> str:
    return (f"z3 reached its work limit ({budget_s:g} s of work per call, --timeout) before it could decide"
            + (f" ({reason})" if reason and reason not in ("canceled", "timeout", "max. resource limit exceeded")
               else ""))


def _spurious(enc: Encoder) -> str:
    used = enc.uses | enc.floats.uses
    approx = [what for u, what in (("rounding", "rounding"), ("zero sign", "the sign of a zero divisor"))
              if u in used] + [_APPROXIMATED[u] for u in sorted(used) if u in _APPROXIMATED]
    return ("the solver's model of floating point admits a violating state that the interpreter does not "
            f"reach; deciding it needs what the encoding only bounds: {', '.join(approx) or 'exact doubles'}")


def _search(policy: ir.Policy, prop: ir.Property, source: str, budget_s: float) -> Replay | None:
    """A violation from `source` in the ideal model that the interpreter confirms, if one is found quickly."""
    ideal = Encoder(Floats(sound=False, prefix="ideal", plain=True), policy.default_params())
    try:
        formula = violation(ideal, policy, prop, source)
    except Unsupported:
        return None  # the sound model says why
    first = solve(formula, ideal.floats.facts, budget_s=min(budget_s, _IDEAL_BUDGET))
    if first.verdict == "sat" and first.model is not None:
        r = replay_signed(policy, prop, source, state_of(first.model, ideal, policy.domain))
        if r.violates:
            return r
    return None


def _check_source(policy: ir.Policy, prop: ir.Property, source: str, budget_s: float) -> _Source:
    """Prove the property from `source` with the sound model, or find a violation it confirms."""
    params = policy.default_params()
    # The sound model, coarsest first: every operation a free value; then the nonlinear ones free but those
    # that models so far gave impossible values (refine.py); at last all exact. Each admits more states
    # than the next, so "no state" at any level is a proof, and the coarse ones are far cheaper to decide.
    floats = Floats(sound=True, prefix="free", free_linear=True, exact_nonlinear=frozenset())
    exact: frozenset[int] = frozenset()
    for level in range(_MAX_ROUNDS + 2):
        sound = Encoder(floats, params)
        try:
            formula = violation(sound, policy, prop, source)
        except Unsupported as exc:  # a hole: nothing to prove it of
            return _Source("unknown", reason=str(exc))
        answer = solve(formula, floats.facts, budget_s=budget_s)
        if answer.verdict == "unsat":
            return _Source("proved")
        if answer.verdict == "unknown" or answer.model is None:
            return _Source("unknown", reason=_limit(answer.reason, budget_s), limit=True)
        if not floats.left_free:
            break  # nothing was left free: the model's state is the candidate
        if not floats.free_linear:
            bad = impossible(answer.model, floats)
            if not bad:
                break  # every free value could be the true one: the candidate
            r = replay_signed(policy, prop, source, state_of(answer.model, sound, policy.domain))
            if r.violates:
                return _Source("violated", r)
            exact |= culprits(answer.model, formula, sound, r.state, params, bad)
        last = level >= _MAX_ROUNDS
        floats = Floats(sound=True, prefix=f"sound{level}", exact_nonlinear=None if last else exact)
    r = replay_signed(policy, prop, source, state_of(answer.model, sound, policy.domain))
    if r.violates:
        return _Source("violated", r)
    bug = None
    if admits(policy, prop, source, r.state, budget_s=budget_s) is False:
        bug = (f"the verifier's model of property {prop.name!r} from {source} excludes what the interpreter "
               f"does in the state {r.state}")
    return _Source("unknown", r, _spurious(sound), bug)


def check_property(policy: ir.Policy, prop: ir.Property, *, budget_s: float = DEFAULT_TIMEOUT) -> Outcome:
    """Prove or refute one property from each of its source actions: the first violation found is the
    answer (the ideal model is asked from every source before the sound one is); else unknown if any source
    is; else proved."""
    t0 = time.perf_counter()
    unknown: _Source | None = None
    bugs: list[str] = []
    with deep_recursion():  # the encoder walks expressions recursively, as the interpreter does
        for source in prop.sources:  # a quick look for a plain counterexample from each source first
            found = _search(policy, prop, source, budget_s)
            if found is not None:
                return Outcome(prop, "violated", time.perf_counter() - t0, simplified(policy, prop, found))
    for source in prop.sources:
        with deep_recursion():
            out = _check_source(policy, prop, source, budget_s)
        if out.bug is not None:
            bugs.append(out.bug)
        if out.status == "violated" and out.counterexample is not None:
            cex = simplified(policy, prop, out.counterexample)
            return Outcome(prop, "violated", time.perf_counter() - t0, cex, None, tuple(bugs))
        if out.status == "unknown" and unknown is None:
            unknown = out
    seconds = time.perf_counter() - t0
    if unknown is not None:
        reason = unknown.reason
        if unknown.counterexample is not None:
            reason = f"from {unknown.counterexample.source}, {reason}"
        return Outcome(prop, "unknown", seconds, None, reason, tuple(bugs), unknown.limit)
    return Outcome(prop, "proved", seconds, None, None, tuple(bugs))


def check_policy(policy: ir.Policy, *, budget_s: float = DEFAULT_TIMEOUT) -> list[Outcome]:
    return [check_property(policy, p, budget_s=budget_s) for p in policy.properties]


def vacuous(policy: ir.Policy, prop: ir.Property, *, budget_s: float = 1.0) -> bool:
    """Whether the property's `when` can never hold under the assumptions: no state of the sound model
    meets both (so none of the interpreter's). A limit reached says nothing, so it is not vacuous."""
    enc = Encoder(Floats(sound=True, prefix="vacuous"), policy.default_params())
    with deep_recursion():
        try:
            formula = conj(claims(enc, policy), enc.boolean(prop.pred))
        except Unsupported:
            return False
    return solve(formula, enc.floats.facts, budget_s=budget_s).verdict == "unsat"


def holds_all(policy: ir.Policy, properties: tuple[ir.Property, ...] | list[ir.Property],
              assumptions: tuple[ir.Assumption, ...] | list[ir.Assumption], *,
              budget_s: float = 2.0) -> list[str]:
    """The names of the properties that `policy` is not proved to keep (violated, or unknown within the
    budget), in order; [] when it keeps them all. For repair and synthesis: a candidate policy with the
    original program's properties and assumptions, which candidates do not carry themselves."""
    checked = replace(policy, properties=tuple(properties), assumptions=tuple(assumptions))
    return [o.prop.name for o in check_policy(checked, budget_s=budget_s) if o.status != "proved"]


__all__ = ["DEFAULT_TIMEOUT", "Outcome", "Status", "check_policy", "check_property", "holds_all", "vacuous"]
