"""The verifier against brute force, on generated policies: never "proved" where sampling finds a violation.

Each generated program (tests/backend/program_strategies.py: its own small domain, every operator and
primitive, constants from 1e-300 to 1e308) gets random properties (claims.py). Every verdict is checked:
a proved property on hundreds of sampled states, favouring the program's constants, their neighbouring
doubles, zeros and extremes; a counterexample by replay; and the sound model, with the inputs fixed, must
admit what the interpreter computes.
"""

from __future__ import annotations

import random

import pytest

from idipsc.pipeline import compile_file
from idipsc.verify import check_policy
from idipsc.verify.replay import admits, replay

from .claims import claim_constants, finite_states, with_properties


def _agree(seed: int, samples: int) -> dict[str, int]:
    text = with_properties(random.Random(seed))
    comp = compile_file("gen.asp", text)
    policy = comp.policy
    assert policy is not None, (text, [d.message for d in comp.diagnostics])
    consts = claim_constants(policy)
    counts: dict[str, int] = {}
    for o in check_policy(policy, budget_s=2):
        counts[o.status] = counts.get(o.status, 0) + 1
        assert o.bugs == (), (text, o.bugs)
        if o.status == "violated":
            assert o.counterexample is not None
            assert replay(policy, o.prop, o.counterexample.source, o.counterexample.state).violates, text
        if o.status == "proved":
            for state in finite_states(policy.domain, consts, samples, seed):
                for source in o.prop.sources:
                    assert not replay(policy, o.prop, source, state).violates, (text, o.prop.name, source, state)
        for state in finite_states(policy.domain, consts, 3, seed + 1):
            assert admits(policy, o.prop, o.prop.sources[0], state, budget_s=5) is not False, (text, state)
    return counts


def test_generated_policies_agree_with_sampling() -> None:
    total: dict[str, int] = {}
    for seed in range(12):
        for status, n in _agree(seed, 200).items():
            total[status] = total.get(status, 0) + n
    # the generator makes both kinds, and the verifier decides most
    assert total.get("proved", 0) >= 5 and total.get("violated", 0) >= 5
    assert total.get("unknown", 0) <= sum(total.values()) // 4


@pytest.mark.slow
@pytest.mark.parametrize("block", range(4))
def test_many_more_generated_policies(block: int) -> None:
    for seed in range(100 + 50 * block, 150 + 50 * block):
        _agree(seed, 300)
