"""Random properties for random programs (tests/backend/program_strategies.py), and states to test them on."""

from __future__ import annotations

import math
import random
from collections.abc import Iterator
from typing import Any

from backend.program_strategies import SPECIAL_FLOATS, RandomChooser, _Gen, constants, program_text, unit_text

from idipsc import ir
from idipsc.domain import Domain, InputSpec
from idipsc.pipeline import compile_file


def _dims(spec_dim: Any) -> tuple[int, int, int]:
    return (int(spec_dim.L), int(spec_dim.T), int(spec_dim.A))


def with_properties(rng: random.Random, count: int = 3) -> str:
    """A random program (its own domain) with `count` random properties appended: each `when` is a rule's
    predicate, its negation, a conjunction with one, or a fresh random predicate, so that some hold and
    some do not; params the fresh predicates invent are declared too."""
    text = program_text(RandomChooser(rng), [])
    comp = compile_file("gen.asp", text)
    policy = comp.policy
    assert policy is not None, text
    gen = _Gen(RandomChooser(rng), [])
    gen.inputs = [(s.name, s.kind, _dims(s.dim), s.size) for s in policy.domain.inputs]
    gen.params = [(p.name, _dims(p.dim), "") for p in policy.params]
    known = {p.name for p in policy.params}
    preds = [text[r.pred_span.start_pos:r.pred_span.end_pos] for r in policy.rules]
    actions = policy.domain.actions
    lines = []
    for i in range(count):
        fresh = gen.boolean(rng.randint(0, 2))
        options = [fresh, f"!({fresh})"]
        if preds:
            p = rng.choice(preds)
            options += [p, p, f"!({p})", f"({p}) && ({fresh})", f"({p}) || ({fresh})"]
        when = rng.choice(options)
        sources = rng.sample(actions, rng.randint(1, len(actions))) if rng.random() < 0.6 else []
        head = f"from {', '.join(sources)} " if sources else ""
        mode = rng.choice(["never", "always"])
        lines.append(f"property prop{i}: {head}{mode} to {rng.choice(actions)} when {when};")
    params = [f"param {n}: {unit_text(d) or '1'} = {default};" for n, d, default in gen.params if n not in known]
    return text + "\n".join(params + lines) + "\n"


def _number(rng: random.Random, consts: list[float]) -> float:
    finite = [c for c in consts if math.isfinite(c)]
    pool = [x for x in SPECIAL_FLOATS if math.isfinite(x)]
    choice = rng.random()
    if choice < 0.3 and finite:
        c = rng.choice(finite)
        return rng.choice([c, -c, math.nextafter(c, math.inf), math.nextafter(c, -math.inf)])
    if choice < 0.5:
        return rng.choice(pool)
    if choice < 0.7:
        return float(rng.randint(-3, 3))
    return rng.uniform(-10.0, 10.0)


def _value(rng: random.Random, spec: InputSpec, consts: list[float]) -> object:
    def one() -> object:
        if spec.kind == "bool":
            return rng.random() < 0.5
        if spec.kind == "num":
            return _number(rng, consts)
        return [_number(rng, consts), _number(rng, consts)]

    return one() if spec.size is None else [one() for _ in range(spec.size)]


def finite_states(domain: Domain, consts: list[float], n: int, seed: int) -> Iterator[dict[str, object]]:
    """States of the verifier's domain (every number a finite double), favouring the program's constants,
    their neighbours, zeros and extremes."""
    rng = random.Random(seed)
    for _ in range(n):
        yield {spec.name: _value(rng, spec, consts) for spec in domain.inputs}


def claim_constants(policy: ir.Policy) -> list[float]:
    """The numbers of the rules, the properties and the assumptions, and the params' defaults."""
    extra = ir.Policy(policy.domain, policy.params,
                      (*policy.rules, *(ir.Rule("", "", p.pred, 0) for p in policy.properties),
                       *(ir.Rule("", "", a.pred, 0) for a in policy.assumptions)))
    return constants(extra)
