"""Hypothesis strategies for well-dimensioned `.asp` programs, built as surface ASTs shaped like the parser's
(a Paren node wherever precedence needs parentheses), so that print → parse must give them back."""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction

from hypothesis import strategies as st

from idipsc import ast
from idipsc.domain import SOCNAV
from idipsc.units import ANGLE, DIMENSIONLESS, LENGTH, MASS, TIME, Dim

KEYWORDS = {"use", "domain", "action", "input", "param", "fn", "extern", "from", "to", "when", "true", "false",
            "num", "vec", "bool"}
PRELUDE = {"abs", "sq", "sqrt", "min", "max", "norm", "dot", "cross", "dist", "angle", "angle_diff", "sin", "cos"}
SOCNAV_NAMES = {spec.name for spec in SOCNAV.inputs} | set(SOCNAV.actions)

# Unit expressions as they appear in types and params, with their dimension and literal units of that
# dimension (None: a bare number). m^(1/2) has no literal: its params are holes.
_M, _S, _KG, _RAD = (ast.UnitSym(n) for n in ("m", "s", "kg", "rad"))
UNITS: list[tuple[ast.UnitExpr, Dim, tuple[str | None, ...]]] = [
    (_M, LENGTH, ("m", "cm", "mm", "km")),
    (_S, TIME, ("s", "ms", "min")),
    (ast.UnitDiv(_M, _S), LENGTH / TIME, ("m/s", "cm/s", "km/h")),
    (_RAD, ANGLE, ("rad", "deg")),
    (ast.UnitOne(), DIMENSIONLESS, (None,)),
    (ast.UnitPow(_M, "2"), LENGTH**2, ("m^2", "cm^2")),
    (ast.UnitDiv(ast.UnitMul(_KG, _M), ast.UnitPow(_S, "2")), MASS * LENGTH / TIME**2, ("N", "kg*m/s^2")),
    (ast.UnitDiv(ast.UnitOne(), _S), DIMENSIONLESS / TIME, ("Hz", "s^-1")),
    (ast.UnitPow(_M, "1/2"), LENGTH ** Fraction(1, 2), ()),
]
DIMS = [d for _u, d, _lits in UNITS]
_SYMBOL = {"L": "m", "T": "s", "M": "kg", "A": "rad"}

NUMBER_TEXT = st.one_of(
    st.integers(0, 999).map(str),
    st.builds(lambda a, b: f"{a}.{b}", st.integers(0, 99), st.integers(0, 99)),
    st.sampled_from(["0.5", "1e-3", "2.5E2", ".25", "3.", "1e2"]),
)


def literal_unit(d: Dim) -> str | None:
    """A literal unit text of dimension `d` (integer exponents only): `m/s^2`, `s^-1`; None if dimensionless."""
    pos: list[tuple[str, int]] = []
    neg: list[tuple[str, int]] = []
    for base, k in zip("LTMA", d.exponents(), strict=True):
        assert k.denominator == 1
        n = int(k)
        if n:
            (pos if n > 0 else neg).append((_SYMBOL[base], abs(n)))
    if not pos and not neg:
        return None

    def power(sym: str, n: int, sign: str = "") -> str:
        return sym if n == 1 and not sign else f"{sym}^{sign}{n}"

    if not pos:
        return "*".join(power(s, n, "-") for s, n in neg)
    return "*".join(power(s, n) for s, n in pos) + "".join("/" + power(s, n) for s, n in neg)


_PREC = {"||": 1, "&&": 2, "<": 3, "<=": 3, ">": 3, ">=": 3, "==": 3, "!=": 3, "+": 4, "-": 4, "*": 5, "/": 5,
         "^": 6}
_NEEDS = {1: (1, 2), 2: (2, 3), 3: (4, 4), 4: (4, 5), 5: (5, 6), 6: (7, 7)}


def prec(e: ast.Expr) -> int:
    if isinstance(e, ast.BinOp):
        return _PREC[e.op]
    if isinstance(e, ast.UnOp):
        return 7
    if isinstance(e, ast.Field | ast.Index):
        return 8
    return 9


def paren_if(e: ast.Expr, least: int) -> ast.Expr:
    return e if prec(e) >= least else ast.Paren(e)


def binop(op: str, left: ast.Expr, right: ast.Expr) -> ast.BinOp:
    least_left, least_right = _NEEDS[_PREC[op]]
    return ast.BinOp(op, paren_if(left, least_left), paren_if(right, least_right))


def unop(op: str, operand: ast.Expr) -> ast.UnOp:
    return ast.UnOp(op, paren_if(operand, 7))


def field_of(e: ast.Expr, name: str) -> ast.Field:
    return ast.Field(paren_if(e, 8), name)


@dataclass
class Scope:
    """What expressions may refer to: typed leaves by (kind, dim), and callable helpers."""

    leaves: dict[tuple[str, Dim], list[ast.Expr]] = field(default_factory=dict)
    bools: list[ast.Expr] = field(default_factory=list)
    fns: list[tuple[str, tuple[tuple[str, Dim], ...], tuple[str, Dim]]] = field(default_factory=list)

    def add(self, kind: str, dim: Dim, e: ast.Expr) -> None:
        if kind == "bool":
            self.bools.append(e)
        else:
            self.leaves.setdefault((kind, dim), []).append(e)


class Gen:
    """Typed expression generation, top-down from the wanted type, with a depth budget."""

    def __init__(self, draw: st.DrawFn, scope: Scope) -> None:
        self.draw = draw
        self.scope = scope

    def literal(self, d: Dim) -> ast.Expr:
        if all(k.denominator == 1 for k in d.exponents()):
            choices = [lits for _u, dim, lits in UNITS if dim == d and lits]
            unit = self.draw(st.sampled_from(choices[0])) if choices else literal_unit(d)
            num = ast.Num(self.draw(NUMBER_TEXT), unit)
            return unop("-", num) if self.draw(st.integers(0, 5)) == 0 else num
        return ast.Call("sqrt", (self.num(d * d, 0),))  # sqrt halves the exponents

    def num(self, d: Dim, depth: int) -> ast.Expr:
        options = ["lit"] + (["leaf"] if ("num", d) in self.scope.leaves else [])
        if depth > 0:
            options += ["add", "neg", "paren", "abs", "minmax", "norm", "comp", "mul", "div", "sqrt", "call",
                        "dot"]
            if d == ANGLE:
                options += ["angle", "angle_diff"]
            if d == DIMENSIONLESS:
                options += ["trig"]
            if d == LENGTH**2:
                options += ["sq", "pow"]
        pick = self.draw(st.sampled_from(options))
        sub = depth - 1
        if pick == "leaf":
            return self.draw(st.sampled_from(self.scope.leaves[("num", d)]))
        if pick == "add":
            return binop(self.draw(st.sampled_from(["+", "-"])), self.num(d, sub), self.num(d, sub))
        if pick == "neg":
            return unop("-", self.num(d, sub))
        if pick == "paren":
            return ast.Paren(self.num(d, sub))
        if pick == "abs":
            return ast.Call("abs", (self.num(d, sub),))
        if pick == "minmax":
            return ast.Call(self.draw(st.sampled_from(["min", "max"])), (self.num(d, sub), self.num(d, sub)))
        if pick == "norm":
            return ast.Call("norm", (self.vec(d, sub),))
        if pick == "comp":
            return field_of(self.vec(d, sub), self.draw(st.sampled_from(["x", "y"])))
        if pick in ("mul", "div", "dot"):
            k = self.draw(st.sampled_from([x for x in DIMS if x.exponents()[0].denominator == 1]))
            if pick == "mul":
                return binop("*", self.num(k, sub), self.num(d / k, sub))
            if pick == "div":
                return binop("/", self.num(d * k, sub), self.num(k, sub))
            return ast.Call(self.draw(st.sampled_from(["dot", "cross"])), (self.vec(k, sub), self.vec(d / k, sub)))
        if pick == "sqrt":
            return ast.Call("sqrt", (self.num(d * d, sub),))
        if pick == "angle":
            return ast.Call("angle", (self.vec(self.draw(st.sampled_from(DIMS)), sub),))
        if pick == "angle_diff":
            return ast.Call("angle_diff", (self.num(ANGLE, sub), self.num(ANGLE, sub)))
        if pick == "trig":
            arg = self.draw(st.sampled_from([ANGLE, DIMENSIONLESS]))
            return ast.Call(self.draw(st.sampled_from(["sin", "cos"])), (self.num(arg, sub),))
        if pick == "sq":
            return ast.Call("sq", (self.num(LENGTH, sub),))
        if pick == "pow":
            return binop("^", paren_if(self.num(LENGTH, sub), 7), ast.Num("2"))
        if pick == "call":
            fns = [f for f in self.scope.fns if f[2] == ("num", d)]
            if fns:
                name, params, _ret = self.draw(st.sampled_from(fns))
                return ast.Call(name, tuple(self.typed(kind, pd, sub) for kind, pd in params))
        return self.literal(d)

    def vec(self, d: Dim, depth: int) -> ast.Expr:
        options = ["lit"] + (["leaf"] if ("vec", d) in self.scope.leaves else [])
        if depth > 0:
            options += ["add", "neg", "paren", "scale", "div"]
        pick = self.draw(st.sampled_from(options))
        sub = depth - 1
        if pick == "leaf":
            return self.draw(st.sampled_from(self.scope.leaves[("vec", d)]))
        if pick == "add":
            return binop(self.draw(st.sampled_from(["+", "-"])), self.vec(d, sub), self.vec(d, sub))
        if pick == "neg":
            return unop("-", self.vec(d, sub))
        if pick == "paren":
            return ast.Paren(self.vec(d, sub))
        if pick == "scale":
            k = self.draw(st.sampled_from(DIMS[:5]))
            if self.draw(st.booleans()):
                return binop("*", self.num(k, sub), self.vec(d / k, sub))
            return binop("*", self.vec(d / k, sub), self.num(k, sub))
        if pick == "div":
            k = self.draw(st.sampled_from(DIMS[:5]))
            return binop("/", self.vec(d * k, sub), self.num(k, sub))
        return ast.VecLit(self.num(d, sub), self.num(d, sub))

    def boolean(self, depth: int, holes: bool = True) -> ast.Expr:
        options = ["cmp", "const"] + (["leaf"] if self.scope.bools else [])
        if holes:
            options += ["pred_hole", "param_hole"]
        if depth > 0:
            options += ["and", "or", "not", "paren", "eq", "call", "cmp", "cmp"]
        pick = self.draw(st.sampled_from(options))
        sub = depth - 1
        if pick == "leaf":
            return self.draw(st.sampled_from(self.scope.bools))
        if pick == "const":
            return ast.Bool(self.draw(st.booleans()))
        if pick == "pred_hole":
            return ast.Hole()
        if pick == "param_hole":
            d = self.draw(st.sampled_from(DIMS))
            op = self.draw(st.sampled_from(["<", "<=", ">", ">="]))
            hole: ast.Expr = ast.Hole()
            known = self.num(d, max(sub, 0))
            return binop(op, hole, known) if self.draw(st.booleans()) else binop(op, known, hole)
        if pick in ("and", "or"):
            return binop("&&" if pick == "and" else "||", self.boolean(sub, holes), self.boolean(sub, holes))
        if pick == "not":
            return unop("!", self.boolean(sub, holes))
        if pick == "paren":
            return ast.Paren(self.boolean(sub, holes))
        if pick == "eq":
            # one side at most may be a hole: `?? == ??` has nothing to infer from
            return binop(self.draw(st.sampled_from(["==", "!="])), self.boolean(sub, holes),
                         self.boolean(sub, holes=False))
        if pick == "call":
            fns = [f for f in self.scope.fns if f[2][0] == "bool"]
            if fns:
                name, params, _ret = self.draw(st.sampled_from(fns))
                return ast.Call(name, tuple(self.typed(kind, pd, sub) for kind, pd in params))
        d = self.draw(st.sampled_from(DIMS))
        op = self.draw(st.sampled_from(["<", "<=", ">", ">=", "==", "!="]))
        return binop(op, self.num(d, max(sub, 0)), self.num(d, max(sub, 0)))

    def typed(self, kind: str, d: Dim, depth: int) -> ast.Expr:
        if kind == "num":
            return self.num(d, depth)
        if kind == "vec":
            return self.vec(d, depth)
        return self.boolean(depth, holes=False)


def _names(draw: st.DrawFn, n: int, taken: set[str], upper: bool = False) -> list[str]:
    pattern = r"[A-Z][A-Za-z0-9_]{0,6}" if upper else r"[a-z_][a-z0-9_]{0,6}"
    out: list[str] = []
    for _ in range(n):
        name = draw(st.from_regex(pattern, fullmatch=True).filter(
            lambda s: s not in taken and s not in KEYWORDS and s not in PRELUDE and s not in SOCNAV_NAMES))
        taken.add(name)
        out.append(name)
    return out


def _type_expr(kind: str, unit: ast.UnitExpr) -> ast.TypeExpr:
    if kind == "bool":
        return ast.BoolType()
    if isinstance(unit, ast.UnitOne) and kind == "num":
        return ast.NumType(None)  # `num` alone is `num[1]`
    return ast.NumType(unit) if kind == "num" else ast.VecType(unit)


@st.composite
def programs(draw: st.DrawFn, max_depth: int = 3) -> ast.Module:
    """A whole well-dimensioned program: a domain (socnav, or declared inline), params, helpers and blocks."""
    taken: set[str] = set()
    scope = Scope()
    decls: list[ast.Decl] = []
    if draw(st.booleans()):
        decls.append(ast.Use("socnav", False))
        actions = list(SOCNAV.actions)
        for spec in SOCNAV.inputs:
            ref: ast.Expr = ast.Name(spec.name)
            for i in range(spec.size or 1):
                if spec.size is not None:
                    ref = ast.Index(ast.Name(spec.name), ast.Num(str(i)))
                scope.add(spec.kind, spec.dim, ref)
    else:
        decls.append(ast.DomainDecl(ast.Ident(_names(draw, 1, taken)[0])))
        actions = _names(draw, draw(st.integers(1, 4)), taken, upper=True)
        decls.append(ast.ActionDecl(tuple(ast.Ident(a) for a in actions)))
    for name in _names(draw, draw(st.integers(0, 4)), taken):
        kind = draw(st.sampled_from(["num", "vec", "bool"]))
        unit, dim, _lits = draw(st.sampled_from(UNITS))
        size = draw(st.one_of(st.none(), st.integers(1, 3)))
        decls.append(ast.InputDecl(ast.Ident(name), size, _type_expr(kind, unit)))
        dim = DIMENSIONLESS if kind == "bool" else dim
        for i in range(size or 1):
            scope.add(kind, dim, ast.Name(name) if size is None else ast.Index(ast.Name(name), ast.Num(str(i))))
    gen = Gen(draw, scope)
    for name in _names(draw, draw(st.integers(0, 4)), taken):
        unit, dim, lits = draw(st.sampled_from(UNITS))
        default: ast.Expr = ast.Hole() if not lits or draw(st.integers(0, 4)) == 0 else \
            ast.Num(draw(NUMBER_TEXT), draw(st.sampled_from(lits)))
        if isinstance(default, ast.Num) and draw(st.integers(0, 3)) == 0:
            default = ast.UnOp("-", default)
        decls.append(ast.ParamDecl(ast.Ident(name), unit, default))
        scope.add("num", dim, ast.Name(name))
    for name in _names(draw, draw(st.integers(0, 2)), taken):
        params = []
        inner = Scope({k: list(v) for k, v in scope.leaves.items()}, list(scope.bools), list(scope.fns))
        for arg in _names(draw, draw(st.integers(0, 2)), taken):
            kind = draw(st.sampled_from(["num", "vec", "bool"]))
            unit, dim, _lits = draw(st.sampled_from(UNITS))
            dim = DIMENSIONLESS if kind == "bool" else dim
            params.append((arg, kind, unit, dim))
            inner.add(kind, dim, ast.Name(arg))
        ret_kind = draw(st.sampled_from(["num", "bool"]))
        ret_unit, ret_dim, _lits = draw(st.sampled_from(UNITS))
        ret_dim = DIMENSIONLESS if ret_kind == "bool" else ret_dim
        body_gen = Gen(draw, inner)
        body = body_gen.num(ret_dim, 2) if ret_kind == "num" else body_gen.boolean(2, holes=False)
        decls.append(ast.FnDecl(ast.Ident(name),
                                tuple(ast.FnParam(ast.Ident(a), _type_expr(k, u)) for a, k, u, _d in params),
                                _type_expr(ret_kind, ret_unit), body))
        scope.fns.append((name, tuple((k, d) for _a, k, _u, d in params), (ret_kind, ret_dim)))
    if draw(st.booleans()):  # a generic extern declaration (never called: no backend implements it)
        name = _names(draw, 1, taken)[0]
        dv = ast.DimVar("D")
        decls.append(ast.ExternFn(ast.Ident(name), (ast.FnParam(ast.Ident("v"), ast.VecType(dv)),),
                                  ast.NumType(ast.UnitMul(dv, ast.UnitPow(_M, "-1")))))
    for _ in range(draw(st.integers(1, 3))):
        sources = draw(st.lists(st.sampled_from(actions), min_size=1, max_size=2, unique=True))
        rules = tuple(ast.Rule(ast.Ident(draw(st.sampled_from(actions))), gen.boolean(draw(st.integers(0, max_depth))))
                      for _ in range(draw(st.integers(0, 3))))
        decls.append(ast.FromBlock(tuple(ast.Ident(s) for s in sources), rules))
    order = draw(st.permutations(range(1, len(decls))))  # declarations come in any order (the first stays)
    return ast.Module((decls[0], *(decls[i] for i in order)))


# Printable ASCII: a comment's text never holds a line break (the lexer's `\n` nor Python's other ones).
COMMENT_TEXT = st.text(st.characters(min_codepoint=0x20, max_codepoint=0x7E), max_size=20)


@st.composite
def comments(draw: st.DrawFn) -> str:
    """A `//` comment, or a `/* */` comment that may span lines."""
    text = draw(COMMENT_TEXT)
    if draw(st.booleans()):
        return "// " + text
    body = text.replace("*/", "* /")
    if draw(st.integers(0, 3)) == 0:
        body += "\n" + draw(COMMENT_TEXT).replace("*/", "* /")
    return f"/* {body} */"


__all__ = ["UNITS", "Gen", "Scope", "binop", "comments", "literal_unit", "programs", "unop"]
