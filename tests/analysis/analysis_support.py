"""Builders shared by the analysis tests: Examples straight from numpy, policies straight from text."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from idipsc import ir
from idipsc.demos.examples import Examples
from idipsc.domain import Domain, InputSpec
from idipsc.pipeline import compile_file
from idipsc.units import LENGTH

# A three-action policy and twelve examples whose every count test_localize.py spells out.
TOY = """domain toy;
action A, B, C;
input x: num[m];
input ok: bool;
from A {
    to B when x > 1 m;
    to C when x > 0.5 m;
}
from B {
    to A when x < 0 m || ok;
}
"""

# (prev, next, x, ok): the comments give what each line makes of the example
ROWS = [
    ("A", "B", 2.0, False),   # 1: line 6 true positive
    ("A", "B", 0.7, False),   # 2: line 6 false negative; line 7 false positive (it picks C)
    ("A", "C", 0.7, False),   # 3: line 6 true negative; line 7 true positive
    ("A", "C", 3.0, False),   # 4: line 6 false positive (line 7 never sees it)
    ("A", "A", 0.0, False),   # 5: true negative for both
    ("A", "A", 0.6, False),   # 6: line 7 false positive
    ("B", "A", -1.0, False),  # 7: line 10 true positive
    ("B", "B", 5.0, True),    # 8: line 10 false positive
    ("B", "C", 5.0, False),   # 9: B → C has no line: unexplained
    ("C", "A", 0.0, False),   # 10: C has no block: unexplained
    ("C", "C", 0.0, False),   # 11: stays, right
    ("B", "B", 1.0, False),   # 12: line 10 true negative
]


def policy_from_text(text: str, name: str = "policy.asp") -> ir.Policy:
    """A checked policy from `.asp` text (the file name only labels spans)."""
    comp = compile_file(name, text)
    assert comp.ok, comp.diagnostics
    assert comp.policy is not None
    return comp.policy


def build_examples(domain: Domain, states: Sequence[Mapping[str, object]], prev: Sequence[str],
                   nxt: Sequence[str], *, episode: Sequence[int] | None = None,
                   t: Sequence[float] | None = None, weight: Sequence[float] | None = None) -> Examples:
    """Examples from JSON-shaped states (as Examples.state gives them) and action names."""
    n = len(states)
    index = {a: i for i, a in enumerate(domain.actions)}
    inputs: dict[str, np.ndarray] = {}
    for spec in domain.inputs:
        dtype = np.bool_ if spec.kind == "bool" else np.float64
        inputs[spec.name] = np.array([s[spec.name] for s in states], dtype=dtype).reshape((n, *spec.shape))
    return Examples(
        domain=domain,
        inputs=inputs,  # type: ignore[arg-type]
        prev=np.array([index[a] for a in prev], dtype=np.int64),
        next=np.array([index[a] for a in nxt], dtype=np.int64),
        episode=np.zeros(n, dtype=np.int64) if episode is None else np.array(episode, dtype=np.int64),
        t=np.arange(n, dtype=np.float64) if t is None else np.array(t, dtype=np.float64),
        weight=np.ones(n) if weight is None else np.array(weight, dtype=np.float64),
        source=("test",) * n,
    )


PIPS_SENTINEL = (10424.828125, 9530.740234375)  # where pips stores an empty human slot


def pips_examples(path: str | Path, obstacles: int = 10) -> Examples:
    """A pips demonstration file over its own domain plus the obstacle list `human_states[N]: vec[m]`
    (which pips' StraightFreePathLength scans), as idipsc.demos.pips.read_pips fills it."""
    from idipsc.demos.pips import pips_domain, read_pips

    d = pips_domain(path).domain
    domain = Domain(d.name, d.actions, (*d.inputs, InputSpec("human_states", "vec", LENGTH, obstacles)))
    return read_pips(path, target_domain=domain)
