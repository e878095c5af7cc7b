"""A domain: the actions and typed inputs a policy and its demonstrations share."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from idipsc.units import DIMENSIONLESS, LENGTH, TIME, Dim

InputKind = Literal["num", "vec", "bool"]


@dataclass(frozen=True, slots=True)
class InputSpec:
    """One declared input: `input NAME: num[UNIT]`, `vec[UNIT]`, `bool`, or an array of N of those."""

    name: str
    kind: InputKind
    dim: Dim = DIMENSIONLESS
    size: int | None = None

    @property
    def shape(self) -> tuple[int, ...]:
        """The numpy shape of one example's value: () for num/bool, (2,) for vec, (N, …) for arrays."""
        inner: tuple[int, ...] = (2,) if self.kind == "vec" else ()
        return inner if self.size is None else (self.size, *inner)


@dataclass(frozen=True, slots=True)
class Domain:
    """Actions in declaration order (the first is the initial action) and inputs in declaration order."""

    name: str
    actions: tuple[str, ...]
    inputs: tuple[InputSpec, ...]

    def input(self, name: str) -> InputSpec | None:
        for spec in self.inputs:
            if spec.name == name:
                return spec
        return None


_VEL = LENGTH / TIME

# The hallway domain of stdlib/socnav.asp, spelled out so that code which must not parse (the simulator's
# hot loop, the demo readers' tests) can use it; tests check it equals what the stdlib file declares.
SOCNAV = Domain(
    name="socnav",
    actions=("GoAlone", "Halt", "Follow", "Pass"),
    inputs=(
        InputSpec("goal", "vec", LENGTH),
        InputSpec("target", "vec", LENGTH),
        InputSpec("robot_vel", "vec", _VEL),
        InputSpec("human_pos", "vec", LENGTH, 3),
        InputSpec("human_vel", "vec", _VEL, 3),
        InputSpec("human_present", "bool", DIMENSIONLESS, 3),
        InputSpec("door_open", "bool"),
        InputSpec("door_pos", "vec", LENGTH),
    ),
)
