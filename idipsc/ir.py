"""The typed core IR: names resolved, `fn` helpers inlined, literals in SI, a type on every node.

Every evaluator (interpreter, vectorized scoring, emitted Python and C, the simulator's runner) works on
this IR, never on the surface AST, so they cannot disagree about what a name or a literal means.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Literal

from idipsc.domain import Domain
from idipsc.span import NOWHERE, Span
from idipsc.units import DIMENSIONLESS, Dim, format_dim

Kind = Literal["num", "vec", "bool"]


@dataclass(frozen=True, slots=True)
class Type:
    kind: Kind
    dim: Dim = DIMENSIONLESS

    def __str__(self) -> str:
        if self.kind == "bool":
            return "bool"
        return f"{self.kind}[{format_dim(self.dim)}]"


BOOL = Type("bool")
NUM = Type("num")


@dataclass(frozen=True, slots=True)
class Const:
    """A constant: float for num, bool for bool, (x, y) for vec; numbers in SI units."""

    value: float | bool | tuple[float, float]
    type: Type
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class InputRef:
    """An input, or one element `name[index]` of an array input."""

    name: str
    index: int | None
    type: Type
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class ParamRef:
    name: str
    type: Type
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class PredHole:
    """A predicate hole `??` in a boolean position; `id` numbers holes in source order."""

    id: int
    type: Type = BOOL
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class Neg:
    operand: Expr
    type: Type
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class Not:
    operand: Expr
    type: Type = BOOL
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class Arith:
    """`+ - * /` on numbers, vectors, and number×vector as the dimension rules allow."""

    op: Literal["+", "-", "*", "/"]
    left: Expr
    right: Expr
    type: Type
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class Pow:
    base: Expr
    exponent: Fraction
    type: Type
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class Compare:
    op: Literal["<", "<=", ">", ">=", "==", "!="]
    left: Expr
    right: Expr
    type: Type = BOOL
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class Logic:
    op: Literal["&&", "||"]
    left: Expr
    right: Expr
    type: Type = BOOL
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class Component:
    """`v.x` (axis 0) or `v.y` (axis 1)."""

    operand: Expr
    axis: Literal[0, 1]
    type: Type
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class MakeVec:
    x: Expr
    y: Expr
    type: Type
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class Prim:
    """A call of an `extern fn` primitive (idipsc.prims gives each its meaning in every backend)."""

    name: str
    args: tuple[Expr, ...]
    type: Type
    span: Span = field(default=NOWHERE, compare=False)


Expr = Const | InputRef | ParamRef | PredHole | Neg | Not | Arith | Pow | Compare | Logic | Component | MakeVec | Prim


@dataclass(frozen=True, slots=True)
class Param:
    """A tunable parameter; `default` None marks a named parameter hole (`param p: m = ??;`)."""

    name: str
    dim: Dim
    default: float | None
    span: Span = field(default=NOWHERE, compare=False)
    anonymous: bool = False  # made from a `??` in a numeric position rather than declared by name


@dataclass(frozen=True, slots=True)
class Rule:
    """One transition `from source: to target when pred`, with where it stands in the source text.

    `line` is the `to` line's line number (the key fault localization reports), and `pred_span` the span of
    the predicate as written, which repair replaces when it rewrites this rule.
    """

    source: str
    target: str
    pred: Expr
    line: int
    span: Span = field(default=NOWHERE, compare=False)
    pred_span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class Property:
    """`property NAME: [from A, …] never|always to TARGET when PRED;` (docs/VERIFY.md).

    `sources` are the actions listed, or every action when the property lists none. From each, in every
    state where `pred` holds (and the assumptions do), the next action is never / always `target`.
    """

    name: str
    mode: Literal["never", "always"]
    sources: tuple[str, ...]
    target: str
    pred: Expr
    line: int
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class Assumption:
    """`assume PRED;`: a fact about the inputs that `idipsc verify` may rely on."""

    pred: Expr
    line: int
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class Policy:
    """A whole checked program: its domain, parameters and transition rules in file order.

    Its properties and assumptions do not change what it does, so they take no part in equality.
    """

    domain: Domain
    params: tuple[Param, ...]
    rules: tuple[Rule, ...]
    path: str = field(default="<string>", compare=False)
    properties: tuple[Property, ...] = field(default=(), compare=False)
    assumptions: tuple[Assumption, ...] = field(default=(), compare=False)

    def rules_from(self, action: str) -> tuple[Rule, ...]:
        return tuple(r for r in self.rules if r.source == action)

    def param(self, name: str) -> Param | None:
        for p in self.params:
            if p.name == name:
                return p
        return None

    def default_params(self) -> dict[str, float]:
        """Defaults of every param that has one (holes have none)."""
        return {p.name: p.default for p in self.params if p.default is not None}


def const_bool(e: Expr) -> bool | None:
    """The value of a predicate made of boolean constants only (`true && !false`), else None."""
    match e:
        case Const(value=bool() as v):
            return v
        case Not(operand=inner):
            inner_value = const_bool(inner)
            return None if inner_value is None else not inner_value
        case Logic(op=op, left=a, right=b):
            va, vb = const_bool(a), const_bool(b)
            if op == "&&":
                return False if False in (va, vb) else (True if va is vb is True else None)
            return True if True in (va, vb) else (False if va is vb is False else None)
    return None


def children(e: Expr) -> tuple[Expr, ...]:
    """The direct subexpressions of `e`, left to right (a `Pow`'s exponent is a number, not one)."""
    match e:
        case Const() | InputRef() | ParamRef() | PredHole():
            return ()
        case Neg(operand=o) | Not(operand=o) | Pow(base=o) | Component(operand=o):
            return (o,)
        case Arith(left=a, right=b) | Compare(left=a, right=b) | Logic(left=a, right=b) | MakeVec(x=a, y=b):
            return (a, b)
        case Prim(args=args):
            return args
    raise AssertionError(f"not an expression: {e!r}")


def walk(e: Expr) -> Iterator[Expr]:
    """`e` and every subexpression, in source order (pre-order, left to right); iterative, so a condition
    nested as deep as the parser allows is walked without Python's recursion limit."""
    stack = [e]
    while stack:
        x = stack.pop()
        yield x
        stack.extend(reversed(children(x)))


def atom_count(e: Expr) -> int:
    """The atoms of a predicate: the comparisons and other boolean leaves `&&`, `||` and `!` combine."""
    match e:
        case Logic(left=a, right=b):
            return atom_count(a) + atom_count(b)
        case Not(operand=inner):
            return atom_count(inner)
    return 1
