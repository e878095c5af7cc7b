"""pips demonstrations over an imported pips policy's domain, with the obstacle list filled in.

Workaround: `idipsc.demos.pips.read_pips` skips `human_states` (a list of poses of varying length) while
`idipsc.pips_import` declares it as `input human_states[10]` for StraightFreePathLength; here the first
ten poses of each step fill it, the rest with a far-away pose that blocks nothing (|y| > 0.62 m).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from idipsc.demos.examples import Examples
from idipsc.demos.pips import read_pips
from idipsc.domain import Domain

PIPS = Path(__file__).resolve().parents[3] / "shared" / "data" / "pips"
FAR = (10424.8, 9530.7)  # pips' own sentinel for a missing human


def pips_examples(path: str | Path, domain: Domain) -> Examples:
    own = read_pips(path)
    steps = json.loads(Path(path).read_text(encoding="utf-8"))
    inputs: dict[str, np.ndarray] = {}
    for spec in domain.inputs:
        if spec.name in own.inputs:
            inputs[spec.name] = own.inputs[spec.name]
            continue
        size = spec.size or 1
        poses = np.tile(np.array(FAR), (len(steps), size, 1))
        for i, s in enumerate(steps):
            for j, h in enumerate(s[spec.name][:size]):
                poses[i, j] = h["pose"]
        inputs[spec.name] = poses
    remap = np.array([domain.actions.index(a) for a in own.domain.actions], dtype=np.int64)
    return Examples(domain, inputs, remap[own.prev], remap[own.next], own.episode, own.t, own.weight, own.source)
