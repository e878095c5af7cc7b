"""The one in-memory form of demonstrations: per input a numpy array over all examples."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import cast

import numpy as np
import numpy.typing as npt

from idipsc.domain import Domain

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
InputArray = FloatArray | npt.NDArray[np.bool_]


def concat_input(columns: Sequence[InputArray]) -> InputArray:
    """One input's columns end to end. They share a dtype, which numpy keeps; its stubs widen a union's."""
    return cast(InputArray, np.concatenate(columns))
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True, eq=False)
class Examples:
    """Examples ⟨prev, state, next⟩ of one domain, stored column-wise.

    `inputs[name]` has shape `(n, *spec.shape)`: float64 for num/vec inputs, bool for bool inputs.
    `prev` and `next` are indices into `domain.actions`. `source` holds one free-text label per example.
    `extra` keeps unknown message keys per example (readers keep them, writers write them back).
    """

    domain: Domain
    inputs: dict[str, InputArray]
    prev: IntArray
    next: IntArray
    episode: IntArray
    t: FloatArray
    weight: FloatArray
    source: tuple[str, ...]
    extra: tuple[dict[str, object], ...] = field(default=())

    def __len__(self) -> int:
        return int(self.prev.shape[0])

    def subset(self, index: npt.NDArray[np.bool_] | npt.NDArray[np.int64] | Sequence[int]) -> Examples:
        """The examples selected by a boolean mask or an index array, in that order."""
        idx = np.asarray(index)
        if idx.dtype == np.bool_:
            idx = np.flatnonzero(idx)
        sel = [int(i) for i in idx]
        return Examples(
            domain=self.domain,
            inputs={k: v[idx] for k, v in self.inputs.items()},
            prev=self.prev[idx],
            next=self.next[idx],
            episode=self.episode[idx],
            t=self.t[idx],
            weight=self.weight[idx],
            source=tuple(self.source[i] for i in sel),
            extra=tuple(self.extra[i] for i in sel) if self.extra else (),
        )

    def state(self, i: int) -> dict[str, object]:
        """Example i's state as the JSON-shaped dict of DEMOS.md (lists for vectors and arrays)."""
        out: dict[str, object] = {}
        for spec in self.domain.inputs:
            value = self.inputs[spec.name][i]
            out[spec.name] = value.tolist() if isinstance(value, np.ndarray) else value.item()
        return out

    def equals(self, other: Examples) -> bool:
        """Exact equality of every column (used by round-trip tests)."""
        return (
            self.domain == other.domain
            and self.inputs.keys() == other.inputs.keys()
            and all(np.array_equal(self.inputs[k], other.inputs[k]) for k in self.inputs)
            and np.array_equal(self.prev, other.prev)
            and np.array_equal(self.next, other.next)
            and np.array_equal(self.episode, other.episode)
            and np.array_equal(self.t, other.t)
            and np.array_equal(self.weight, other.weight)
            and self.source == other.source
        )


def concat(parts: Sequence[Examples]) -> Examples:
    """All examples of several sets of the same domain, in order; episodes are renumbered to stay apart."""
    if not parts:
        raise ValueError("concat needs at least one Examples")
    domain = parts[0].domain
    episodes: list[IntArray] = []
    offset = 0
    for part in parts:
        if part.domain != domain:
            raise ValueError(f"cannot join examples of domains {domain.name!r} and {part.domain.name!r}")
        episodes.append(part.episode + offset)
        if len(part):
            offset = int(episodes[-1].max()) + 1
    keep_extra = all(p.extra for p in parts)
    return Examples(
        domain=domain,
        inputs={s.name: concat_input([p.inputs[s.name] for p in parts]) for s in domain.inputs},
        prev=np.concatenate([p.prev for p in parts]),
        next=np.concatenate([p.next for p in parts]),
        episode=np.concatenate(episodes),
        t=np.concatenate([p.t for p in parts]),
        weight=np.concatenate([p.weight for p in parts]),
        source=tuple(s for p in parts for s in p.source),
        extra=tuple(e for p in parts for e in p.extra) if keep_extra else (),
    )
