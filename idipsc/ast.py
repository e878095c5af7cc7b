"""The surface AST of `.asp` files: frozen dataclasses whose equality ignores source positions."""

from __future__ import annotations

from dataclasses import dataclass, field

from idipsc.span import NOWHERE, Span

# ---------------------------------------------------------------------------------------------- units


@dataclass(frozen=True, slots=True)
class UnitSym:
    """A unit symbol such as `m` or `deg`; validated against idipsc.units during resolution."""

    name: str
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class UnitOne:
    """The `1` of `1/s` or of `num[1]`."""

    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class DimVar:
    """A dimension variable `'D` in an `extern fn` or `fn` signature."""

    name: str
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class UnitMul:
    left: UnitExpr
    right: UnitExpr
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class UnitDiv:
    left: UnitExpr
    right: UnitExpr
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class UnitPow:
    """`u^k`; the exponent is kept as written (`2`, `-1`, `1/2`) so printing is exact."""

    base: UnitExpr
    exponent: str
    span: Span = field(default=NOWHERE, compare=False)


UnitExpr = UnitSym | UnitOne | DimVar | UnitMul | UnitDiv | UnitPow

# ---------------------------------------------------------------------------------------------- types


@dataclass(frozen=True, slots=True)
class NumType:
    unit: UnitExpr | None  # None: `num` alone, dimensionless
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class VecType:
    unit: UnitExpr | None
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class BoolType:
    span: Span = field(default=NOWHERE, compare=False)


TypeExpr = NumType | VecType | BoolType

# ---------------------------------------------------------------------------------------------- expressions


@dataclass(frozen=True, slots=True)
class Num:
    """A number literal as written (`2.0`, `1e-3`) with its optional unit (`m/s`, text kept for printing)."""

    text: str
    unit: str | None = None
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class Bool:
    value: bool
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class Name:
    """A reference to an input, param or `fn` argument."""

    name: str
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class Hole:
    """`??`: a predicate hole in a boolean position, a parameter hole in a numeric one."""

    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class Paren:
    """Parentheses as the user wrote them, kept so that `fmt` does not rewrite expressions."""

    expr: Expr
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class UnOp:
    op: str  # "-" or "!"
    operand: Expr
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class BinOp:
    op: str  # "||" "&&" "<" "<=" ">" ">=" "==" "!=" "+" "-" "*" "/" "^"
    left: Expr
    right: Expr
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class Call:
    func: str
    args: tuple[Expr, ...]
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class VecLit:
    """`vec(x, y)`."""

    x: Expr
    y: Expr
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class Field:
    """`v.x` or `v.y`."""

    expr: Expr
    name: str
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class Index:
    """`a[i]`: the index must be a constant in range (checked by dims)."""

    expr: Expr
    index: Expr
    span: Span = field(default=NOWHERE, compare=False)


Expr = Num | Bool | Name | Hole | Paren | UnOp | BinOp | Call | VecLit | Field | Index

# ---------------------------------------------------------------------------------------------- declarations


@dataclass(frozen=True, slots=True)
class Ident:
    """A declared or referenced name with its own position (for duplicate and unknown-name errors)."""

    name: str
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class Use:
    target: str  # a stdlib module name, or a relative path when `is_path`
    is_path: bool
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class DomainDecl:
    name: Ident
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class ActionDecl:
    names: tuple[Ident, ...]
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class InputDecl:
    name: Ident
    size: int | None
    type: TypeExpr
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class ParamDecl:
    """`param NAME: UNIT = LITERAL;`; the default is a Num, a negated Num, or a Hole."""

    name: Ident
    unit: UnitExpr
    default: Expr
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class FnParam:
    name: Ident
    type: TypeExpr
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class FnDecl:
    name: Ident
    params: tuple[FnParam, ...]
    ret: TypeExpr
    body: Expr
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class ExternFn:
    name: Ident
    params: tuple[FnParam, ...]
    ret: TypeExpr
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class Rule:
    """`to TARGET when PRED;`."""

    target: Ident
    pred: Expr
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class FromBlock:
    sources: tuple[Ident, ...]
    rules: tuple[Rule, ...]
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class AssumeDecl:
    """`assume PRED;`: a fact about the inputs that `idipsc verify` may rely on (docs/VERIFY.md)."""

    pred: Expr
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class PropertyDecl:
    """`property NAME: [from A, …] never|always to TARGET when PRED;`, a claim `idipsc verify` checks."""

    name: Ident
    sources: tuple[Ident, ...]  # empty: from every action
    mode: str  # "never" or "always"
    target: Ident
    pred: Expr
    span: Span = field(default=NOWHERE, compare=False)


Decl = Use | DomainDecl | ActionDecl | InputDecl | ParamDecl | FnDecl | ExternFn | FromBlock | AssumeDecl | PropertyDecl


@dataclass(frozen=True, slots=True)
class Comment:
    """A `//` or `/* */` comment, kept with its position so that `fmt` and `repair` never drop it."""

    text: str
    span: Span = field(default=NOWHERE, compare=False)


@dataclass(frozen=True, slots=True)
class Module:
    """One parsed file: its declarations in order, and its comments."""

    decls: tuple[Decl, ...]
    comments: tuple[Comment, ...] = field(default=(), compare=False)
    path: str = field(default="<string>", compare=False)
