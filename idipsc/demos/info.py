"""The facts `idipsc demos info` reports about demonstrations, as data (printing is the CLI's)."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from idipsc.demos.examples import Examples
from idipsc.demos.schema import describe_spec


@dataclass(frozen=True)
class Transition:
    source: str  # a1
    target: str  # a2
    count: int

    @property
    def stay(self) -> bool:
        return self.source == self.target


@dataclass(frozen=True)
class DemoInfo:
    files: tuple[str, ...]
    domain: str
    actions: tuple[str, ...]
    inputs: tuple[tuple[str, str], ...]  # (name, `vec[m] x3`)
    examples: int
    episodes: int
    switches: int  # examples with prev != next
    transitions: tuple[Transition, ...]  # every (a1, a2) pair seen, most frequent first
    sources: tuple[tuple[str, int], ...]  # source label -> examples, most frequent first
    t_min: float | None
    t_max: float | None
    duration: float  # the sum over episodes of (last t - first t), in seconds
    total_weight: float

    def to_json(self) -> dict[str, object]:
        out = asdict(self)
        out["transitions"] = [{"from": t.source, "to": t.target, "count": t.count} for t in self.transitions]
        out["sources"] = [{"source": s, "count": c} for s, c in self.sources]
        out["inputs"] = [{"name": n, "type": d} for n, d in self.inputs]
        return out


def demo_info(examples: Examples, files: Sequence[str] = ()) -> DemoInfo:
    d = examples.domain
    n_act = len(d.actions)
    pairs = np.bincount(examples.prev * n_act + examples.next, minlength=n_act * n_act)
    trans = [Transition(d.actions[i // n_act], d.actions[i % n_act], int(c))
             for i, c in enumerate(pairs) if c]
    trans.sort(key=lambda t: (-t.count, d.actions.index(t.source), d.actions.index(t.target)))
    sources = sorted(Counter(examples.source).items(), key=lambda kv: (-kv[1], kv[0]))
    duration = 0.0
    if len(examples):
        eps, inv = np.unique(examples.episode, return_inverse=True)
        lo = np.full(len(eps), np.inf)
        hi = np.full(len(eps), -np.inf)
        np.minimum.at(lo, inv, examples.t)
        np.maximum.at(hi, inv, examples.t)
        duration = float((hi - lo).sum())
    return DemoInfo(
        files=tuple(files), domain=d.name, actions=d.actions,
        inputs=tuple((s.name, describe_spec(s)) for s in d.inputs),
        examples=len(examples), episodes=len(np.unique(examples.episode)),
        switches=int((examples.prev != examples.next).sum()), transitions=tuple(trans),
        sources=tuple(sources),
        t_min=float(examples.t.min()) if len(examples) else None,
        t_max=float(examples.t.max()) if len(examples) else None,
        duration=duration, total_weight=float(examples.weight.sum()),
    )
