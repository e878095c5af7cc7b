"""Type and dimension checking, which also lowers the surface AST to the typed IR (idipsc.ir)."""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from typing import Literal, cast

from idipsc import ast, ir
from idipsc.diagnostics import Diagnostic, error, warning
from idipsc.domain import Domain, InputSpec
from idipsc.parse import MAX_DEPTH
from idipsc.prims import PRIMS
from idipsc.resolve import Resolved, Symbol, suggest
from idipsc.span import Span
from idipsc.unitexpr import DimTemplate, template_of, unit_from_text
from idipsc.units import ANGLE, DIMENSIONLESS, EXPONENT_LIMIT, MAX_DIGITS, Dim, exact_decimal, format_dim, si_value

_CMP = ("<", "<=", ">", ">=", "==", "!=")
_ARITH = ("+", "-", "*", "/")

# `fn` helpers are inlined, and a helper that calls another twice doubles at each level: 40 levels would
# be 2^40 nodes. Past either bound, `too-large` at the call (the examples and the stdlib need a few hundred
# steps and nodes): inlining may take MAX_INLINE_STEPS checking steps in all (each is a few tens of µs),
# and neither one inlined body nor the rules that call helpers together may hold more than MAX_IR_NODES IR
# nodes counted as a tree, which is how the interpreter and the printers walk them.
MAX_INLINE_STEPS = 100_000
MAX_IR_NODES = 1_000_000


class _Overflow(Exception):
    """A limit was passed while lowering one rule or helper: its diagnostic, and nothing more of it."""

    def __init__(self, diagnostic: Diagnostic) -> None:
        super().__init__(diagnostic.message)
        self.diagnostic = diagnostic


@dataclass(frozen=True, slots=True)
class SigType:
    """A parameter or result type of a `fn`/`extern fn` signature, possibly with dimension variables."""

    kind: ir.Kind
    dim: DimTemplate


@dataclass
class Lowered:
    """The result of checking a resolved program."""

    policy: ir.Policy | None
    diagnostics: list[Diagnostic] = field(default_factory=list)
    pred_holes: int = 0

    @property
    def param_holes(self) -> int:
        return 0 if self.policy is None else sum(p.default is None for p in self.policy.params)


def _kind_of(t: ast.TypeExpr) -> ir.Kind:
    match t:
        case ast.NumType():
            return "num"
        case ast.VecType():
            return "vec"
        case ast.BoolType():
            return "bool"
    raise AssertionError(t)


class _Checker:
    def __init__(self, resolved: Resolved) -> None:
        self.r = resolved
        self.diags: list[Diagnostic] = []
        self._seen: set[tuple[str, str, Span | None]] = set()
        self.params: list[ir.Param] = []
        self.pred_holes = 0
        self.pred_hole_ids: dict[Span, int] = {}
        self.cycles_reported: set[frozenset[str]] = set()
        self.inlining: list[str] = []
        self.sigs: dict[str, tuple[tuple[SigType, ...], SigType] | None] = {}
        self._concrete: dict[int, ir.Type | None] = {}
        # Lookups that must not scan: a 4,000-term sum asks has_hole at every `+`, every `??` and param
        # reference looks its parameter up.
        self._holes: dict[int, bool] = {}  # id of an AST node (alive as long as the module) → holds a `??`
        self.param_by_name: dict[str, ir.Param] = {}
        self.hole_by_span: dict[Span, ir.Param] = {}
        # Bounds: how deep `expr` recurses, where inlining started, and what it has cost.
        self.level = 0
        self.call_sites: list[Span] = []  # the span of each call on the inlining stack, outermost first
        self.inline_steps = 0
        self.rule_nodes = 0  # the tree sizes of the predicates of the rules that call helpers, so far
        self.inlines = 0  # helper bodies inlined so far
        self.exhausted = False  # an inlining bound was passed and reported: no more inlining
        self._shape: dict[int, tuple[int, int, ir.Expr]] = {}  # id of an IR node → (height, tree size, node)

    # ------------------------------------------------------------------ helpers
    def report(self, d: Diagnostic) -> None:
        key = (d.code, d.message, d.span)  # a generic `fn` body is checked once per call: say things once
        if key not in self._seen:
            self._seen.add(key)
            self.diags.append(d)

    def sig_type(self, t: ast.TypeExpr, allow_vars: bool) -> SigType | None:
        match t:
            case ast.NumType(unit=unit) | ast.VecType(unit=unit):
                if unit is None:
                    return SigType(_kind_of(t), DimTemplate())
                tmpl, diags = template_of(unit, allow_vars)
                for d in diags:
                    self.report(d)
                return None if tmpl is None else SigType(_kind_of(t), tmpl)
            case ast.BoolType():
                return SigType("bool", DimTemplate())
        raise AssertionError(t)

    def concrete(self, t: ast.TypeExpr) -> ir.Type | None:
        # Every reference to an input asks for its declared type: work it out once per declaration.
        key = id(t)
        if key not in self._concrete:
            st = self.sig_type(t, allow_vars=False)
            self._concrete[key] = None if st is None else ir.Type(st.kind, st.dim.fixed)
        return self._concrete[key]

    def signature(self, sym: Symbol) -> tuple[tuple[SigType, ...], SigType] | None:
        if sym.name in self.sigs:
            return self.sigs[sym.name]
        decl = sym.decl
        assert isinstance(decl, ast.FnDecl | ast.ExternFn)
        params = [self.sig_type(p.type, True) for p in decl.params]
        ret = self.sig_type(decl.ret, True)
        sig = None
        if ret is not None and all(p is not None for p in params):
            sig = (tuple(cast(list[SigType], params)), ret)
        self.sigs[sym.name] = sig
        return sig

    # ------------------------------------------------------------------ declarations
    def inputs(self) -> list[InputSpec]:
        out: list[InputSpec] = []
        for sym in self.r.of_kind("input"):
            decl = sym.decl
            assert isinstance(decl, ast.InputDecl)
            t = self.concrete(decl.type)
            if t is None:
                continue
            if decl.size is not None and decl.size < 1:
                self.report(error("bad-index", f"input {sym.name!r} must have at least one element", decl.span))
                continue
            out.append(InputSpec(sym.name, t.kind, t.dim, decl.size))
        return out

    def param_decls(self) -> None:
        for sym in self.r.of_kind("param"):
            decl = sym.decl
            assert isinstance(decl, ast.ParamDecl)
            tmpl, diags = template_of(decl.unit, allow_vars=False)
            for d in diags:
                self.report(d)
            if tmpl is None:
                continue
            dim = tmpl.fixed
            if isinstance(decl.default, ast.Hole):
                self.add_param(ir.Param(sym.name, dim, None, decl.span))
                continue
            value = self.constant(decl.default, {})
            if value is None:
                continue
            if not isinstance(value.value, float) or value.type.kind != "num":
                self.report(error("type-mismatch", f"param {sym.name!r} needs a number", decl.default.span))
                continue
            if value.type.dim != dim:
                self.report(error("param-dim", f"param {sym.name!r} is declared in {format_dim(dim)} but its "
                                  f"default is in {format_dim(value.type.dim)}", decl.default.span,
                                  f"write the default with a unit of dimension {format_dim(dim)}"))
                continue
            self.add_param(ir.Param(sym.name, dim, value.value, decl.span))

    def add_param(self, param: ir.Param) -> None:
        self.params.append(param)
        self.param_by_name[param.name] = param
        if param.anonymous:
            self.hole_by_span[param.span] = param

    def constant(self, e: ast.Expr, env: dict[str, ir.Expr]) -> ir.Const | None:
        low = self.expr(e, env, None)
        if low is None:
            return None
        if not isinstance(low, ir.Const):
            self.report(error("type-mismatch", "a constant is needed here", e.span))
            return None
        return low

    # ------------------------------------------------------------------ expressions
    def expr(self, e: ast.Expr, env: dict[str, ir.Expr], expected: ir.Type | None) -> ir.Expr | None:
        """Lower one expression. The parser bounds the depth of the text; inlining `fn` bodies adds theirs,
        so the depth is bounded here too, and so is the work inlining does."""
        self.level += 1
        try:
            if self.level > MAX_DEPTH:
                raise _Overflow(self.too_deep(e.span))
            if self.inlining:
                self.inline_steps += 1
                if self.inline_steps > MAX_INLINE_STEPS:
                    raise _Overflow(self.too_large(e.span, f"more than {MAX_INLINE_STEPS} steps"))
            low = self.lower_expr(e, env, expected)
        finally:
            self.level -= 1
        if low is not None and not low.type.dim.within_limits():
            self.report(error("too-large", f"the dimension of this expression, {format_dim(low.type.dim)}, has "
                              f"exponents of {EXPONENT_LIMIT} or more", e.span))
            return None
        return low

    def outer_call(self, span: Span) -> tuple[Span, str]:
        """Where to report a limit passed while inlining: the outermost call, and the helpers it went through."""
        if not self.call_sites:
            return span, ""
        names = self.inlining
        shown = names if len(names) <= 6 else [*names[:3], "…", *names[-2:]]
        return self.call_sites[0], " -> ".join(shown) + ("" if len(names) <= 6 else f" ({len(names)} helpers)")

    def too_deep(self, span: Span) -> Diagnostic:
        site, chain = self.outer_call(span)
        if not chain:
            return error("too-deep", f"this expression nests more than {MAX_DEPTH} levels deep", span)
        return error("too-deep", f"inlining {self.inlining[0]}() here nests expressions more than {MAX_DEPTH} "
                     "levels deep", site, f"through {chain}", "fn helpers are inlined: their bodies nest "
                     "inside each other")

    def too_large(self, span: Span, what: str) -> Diagnostic:
        self.exhausted = True
        site, chain = self.outer_call(span)
        return error("too-large", f"inlining {self.inlining[0] if self.inlining else 'fn'}() here takes {what}",
                     site, *([f"through {chain}"] if chain else []),
                     "fn helpers are inlined at every call: one that calls another twice doubles at each "
                     "level")

    def lower_expr(self, e: ast.Expr, env: dict[str, ir.Expr], expected: ir.Type | None) -> ir.Expr | None:
        match e:
            case ast.Num(text=text, unit=unit, span=span):
                if unit is None:
                    return self.literal(text, Fraction(1), DIMENSIONLESS, span)
                u_span = Span(span.file, span.end_line, max(span.col, span.end_col - len(unit)), span.end_line,
                              span.end_col)
                u, diag = unit_from_text(unit, u_span)
                if diag is not None:
                    self.report(diag)
                    return None
                assert u is not None
                return self.literal(text, u.scale, u.dim, span)
            case ast.Bool(value=value, span=span):
                return ir.Const(value, ir.BOOL, span)
            case ast.Paren(expr=inner):
                return self.expr(inner, env, expected)
            case ast.Hole(span=span):
                return self.hole(span, expected)
            case ast.Name(name=name, span=span):
                return self.name(name, span, env)
            case ast.UnOp(op=op, operand=operand, span=span):
                return self.unop(op, operand, span, env, expected)
            case ast.BinOp(op=op, left=left, right=right, span=span):
                return self.binop(op, left, right, span, env, expected)
            case ast.Call(func=func, args=args, span=span):
                return self.call(func, args, span, env, expected)
            case ast.VecLit(x=x, y=y, span=span):
                want = None if expected is None or expected.kind != "vec" else ir.Type("num", expected.dim)
                lx, ly = self.pair(x, y, env, want)
                if lx is None or ly is None:
                    return None
                for part in (lx, ly):
                    if part.type.kind != "num":
                        self.report(error("type-mismatch", f"vec() takes numbers, not {part.type}", part.span))
                        return None
                if lx.type.dim != ly.type.dim:
                    self.report(self.mismatch("vec()", lx, ly, span))
                    return None
                return ir.MakeVec(lx, ly, ir.Type("vec", lx.type.dim), span)
            case ast.Field(expr=inner, name=fname, span=span):
                low = self.expr(inner, env, None)
                if low is None:
                    return None
                if low.type.kind != "vec":
                    self.report(error("type-mismatch", f".{fname} needs a vector, not {low.type}", span))
                    return None
                if fname not in ("x", "y"):
                    self.report(error("unknown-name", f"vectors have components .x and .y, not .{fname}", span))
                    return None
                axis: Literal[0, 1] = 0 if fname == "x" else 1
                return ir.Component(low, axis, ir.Type("num", low.type.dim), span)
            case ast.Index(expr=inner, index=index, span=span):
                return self.index(inner, index, span, env)
        raise AssertionError(e)

    def literal(self, text: str, scale: Fraction, dim: Dim, span: Span) -> ir.Const | None:
        try:
            value = si_value(text, scale)  # the exact value times the exact scale, rounded once
        except ValueError:
            self.report(error("bad-number", f"this number has more than {MAX_DIGITS} significant digits", span,
                              "a 64-bit float keeps about 17"))
            return None
        if value is None:
            self.report(error("bad-number", "this number is too large for a 64-bit float", span,
                              "the largest finite value is about 1.8e308"))
            return None
        return ir.Const(value, ir.Type("num", dim), span)

    def pair(self, a: ast.Expr, b: ast.Expr, env: dict[str, ir.Expr],
             expected: ir.Type | None) -> tuple[ir.Expr | None, ir.Expr | None]:
        """Lower two operands whose types must agree: the side with a hole in it is lowered second, expecting
        the other side's type, so that `norm(p) * ?? < 2 m` and `sqrt(??) < 1 m` infer their hole."""
        if self.has_hole(a) and not self.has_hole(b):
            lb = self.expr(b, env, expected)
            la = self.expr(a, env, lb.type if lb is not None else expected)
            return la, lb
        la = self.expr(a, env, expected)
        lb = self.expr(b, env, la.type if la is not None and self.has_hole(b) else expected)
        return la, lb

    def has_hole(self, e: ast.Expr) -> bool:
        """Whether a `??` stands anywhere in `e` (outside `fn` bodies, which are typed at their calls).
        Memoized for every node below `e`, so that asking at each level of a long chain stays linear."""
        memo = self._holes
        stack: list[tuple[ast.Expr, bool]] = [(e, False)]
        while stack:
            node, children_done = stack.pop()
            if id(node) in memo:
                continue
            kids = _operands(node)
            if children_done:
                memo[id(node)] = isinstance(node, ast.Hole) or any(memo[id(k)] for k in kids)
            else:
                stack.append((node, True))
                stack.extend((k, False) for k in kids if id(k) not in memo)
        return memo[id(e)]

    def hole(self, span: Span, expected: ir.Type | None) -> ir.Expr | None:
        if expected is None:
            self.report(error("uninferable-hole", "cannot infer what this `??` stands for", span,
                              "compare it with a value of known unit (`norm(p) < ??`), or declare a named "
                              "`param NAME: UNIT = ??;` and use that"))
            return None
        if expected.kind == "bool":
            # One `??` is one hole, however many times a `fn` that holds it is inlined.
            hole_id = self.pred_hole_ids.setdefault(span, len(self.pred_hole_ids) + 1)
            self.pred_holes = len(self.pred_hole_ids)
            return ir.PredHole(hole_id, ir.BOOL, span)
        if expected.kind == "vec":
            self.report(error("uninferable-hole", "a `??` stands for a number or a predicate, not a vector", span))
            return None
        p = self.hole_by_span.get(span)
        if p is not None:
            if p.dim != expected.dim:
                self.report(error("uninferable-hole", "this `??` would need two dimensions: "
                                  f"{format_dim(p.dim)} and {format_dim(expected.dim)}", span,
                                  "a generic `fn` uses it at two dimensions; declare a named param instead"))
                return None
            return ir.ParamRef(p.name, ir.Type("num", p.dim), span)
        name = f"hole{len(self.hole_by_span) + 1}"
        while name in self.r.symbols or name in self.param_by_name:
            name += "_"
        self.add_param(ir.Param(name, expected.dim, None, span, anonymous=True))
        return ir.ParamRef(name, ir.Type("num", expected.dim), span)

    def name(self, name: str, span: Span, env: dict[str, ir.Expr]) -> ir.Expr | None:
        if name in env:
            bound = env[name]
            return bound
        sym = self.r.symbols.get(name)
        if sym is None:
            close = suggest(name, [*env, *self.r.symbols])
            self.report(error("unknown-name", f"unknown name {name!r}", span,
                              *([f"did you mean {close!r}?"] if close else [])))
            return None
        match sym.kind:
            case "input":
                decl = sym.decl
                assert isinstance(decl, ast.InputDecl)
                t = self.concrete(decl.type)
                if t is None:
                    return None
                if decl.size is not None:
                    self.report(error("bad-index", f"input {name!r} is an array of {decl.size}; index it",
                                      span, f"e.g. {name}[0]"))
                    return None
                return ir.InputRef(name, None, t, span)
            case "param":
                p = self.param_by_name.get(name)
                if p is not None:
                    return ir.ParamRef(name, ir.Type("num", p.dim), span)
                return None  # its declaration had an error, already reported
            case "action" | "fn" | "extern":
                what = {"action": "an action", "fn": "a function", "extern": "a function"}[sym.kind]
                self.report(error("not-a-value", f"{name!r} is {what}, not a value", span))
                return None
        raise AssertionError(sym.kind)

    def index(self, inner: ast.Expr, index: ast.Expr, span: Span, env: dict[str, ir.Expr]) -> ir.Expr | None:
        base = _strip(inner)
        sym = self.r.symbols.get(base.name) if isinstance(base, ast.Name) and base.name not in env else None
        decl = sym.decl if sym is not None else None
        if not isinstance(decl, ast.InputDecl) or decl.size is None:
            self.report(error("bad-index", "only array inputs can be indexed", inner.span))
            return None
        low = self.expr(index, env, ir.NUM)
        if low is None:
            return None
        if not (isinstance(low, ir.Const) and isinstance(low.value, float) and low.type == ir.NUM
                and low.value.is_integer()):
            self.report(error("bad-index", "an index must be a constant whole number", index.span))
            return None
        i = int(low.value)
        if not 0 <= i < decl.size:
            self.report(error("bad-index", f"index {i} is out of range for {decl.name.name}[{decl.size}]",
                              index.span, f"valid indices are 0 to {decl.size - 1}"))
            return None
        t = self.concrete(decl.type)
        return None if t is None else ir.InputRef(decl.name.name, i, t, span)

    def unop(self, op: str, operand: ast.Expr, span: Span, env: dict[str, ir.Expr],
             expected: ir.Type | None) -> ir.Expr | None:
        if op == "!":
            low = self.expr(operand, env, ir.BOOL)
            if low is None:
                return None
            if low.type.kind != "bool":
                self.report(error("type-mismatch", f"`!` needs a bool, not {low.type}", span))
                return None
            return ir.Not(low, ir.BOOL, span)
        low = self.expr(operand, env, expected)
        if low is None:
            return None
        if low.type.kind == "bool":
            self.report(error("type-mismatch", "unary `-` needs a number or a vector, not bool", span))
            return None
        if isinstance(low, ir.Const) and isinstance(low.value, float):
            return ir.Const(-low.value, low.type, span)  # a negative literal stays a constant
        return ir.Neg(low, low.type, span)

    def mismatch(self, what: str, left: ir.Expr, right: ir.Expr, span: Span) -> Diagnostic:
        if left.type.kind != right.type.kind:
            return error("type-mismatch", f"{what} needs operands of one kind", span,
                         f"left side is {left.type}, right side is {right.type}")
        return error("dim-mismatch", f"{what} needs operands of the same dimension", span,
                     f"left side is {format_dim(left.type.dim)}, right side is {format_dim(right.type.dim)}")

    def binop(self, op: str, left: ast.Expr, right: ast.Expr, span: Span, env: dict[str, ir.Expr],
              expected: ir.Type | None) -> ir.Expr | None:
        if op in ("&&", "||"):
            la, lb = self.expr(left, env, ir.BOOL), self.expr(right, env, ir.BOOL)
            if la is None or lb is None:
                return None
            for side in (la, lb):
                if side.type.kind != "bool":
                    self.report(error("type-mismatch", f"`{op}` needs bools, not {side.type}", side.span))
                    return None
            return ir.Logic(cast(Literal["&&", "||"], op), la, lb, ir.BOOL, span)
        if op in _CMP:
            la, lb = self.pair(left, right, env, None)
            if la is None or lb is None:
                return None
            ok_bool = op in ("==", "!=") and la.type.kind == lb.type.kind == "bool"
            if not ok_bool:
                if la.type.kind != "num" or lb.type.kind != "num":
                    kinds = "numbers (or, with == and !=, two bools)"
                    self.report(error("type-mismatch", f"`{op}` compares {kinds}", span,
                                      f"left side is {la.type}, right side is {lb.type}"))
                    return None
                if la.type.dim != lb.type.dim:
                    self.report(self.mismatch(f"`{op}`", la, lb, span))
                    return None
            return ir.Compare(cast(Literal["<", "<=", ">", ">=", "==", "!="], op), la, lb, ir.BOOL, span)
        if op == "^":
            return self.power(left, right, span, env)
        return self.arith(op, left, right, span, env, expected)

    def arith(self, op: str, left: ast.Expr, right: ast.Expr, span: Span, env: dict[str, ir.Expr],
              expected: ir.Type | None) -> ir.Expr | None:
        if op in ("+", "-"):
            la, lb = self.pair(left, right, env, expected)
        else:
            la, lb = self.scaled(op, left, right, env, expected)
        if la is None or lb is None:
            return None
        ka, kb = la.type.kind, lb.type.kind
        if "bool" in (ka, kb):
            self.report(error("type-mismatch", f"`{op}` needs numbers or vectors, not bool", span))
            return None
        if op in ("+", "-"):
            if ka != kb or la.type.dim != lb.type.dim:
                self.report(self.mismatch(f"`{op}`", la, lb, span))
                return None
            t = la.type
        elif op == "*":
            if ka == kb == "vec":
                self.report(error("type-mismatch", "`*` of two vectors is not defined", span,
                                  "use dot(a, b) or cross(a, b)"))
                return None
            t = ir.Type("vec" if "vec" in (ka, kb) else "num", la.type.dim * lb.type.dim)
        else:
            if kb == "vec":
                self.report(error("type-mismatch", "`/` by a vector is not defined", span,
                                  "divide a vector by a number, or use norm()"))
                return None
            t = ir.Type(ka, la.type.dim / lb.type.dim)
        return ir.Arith(cast(Literal["+", "-", "*", "/"], op), la, lb, t, span)

    def scaled(self, op: str, left: ast.Expr, right: ast.Expr, env: dict[str, ir.Expr],
               expected: ir.Type | None) -> tuple[ir.Expr | None, ir.Expr | None]:
        """Operands of `*` and `/`: a hole on one side is inferred from the other and the expected result."""
        hole_left, hole_right = isinstance(_strip(left), ast.Hole), isinstance(_strip(right), ast.Hole)
        if hole_left == hole_right:
            return self.expr(left, env, None), self.expr(right, env, None)
        known = self.expr(right if hole_left else left, env, None)
        want: ir.Type | None = None
        if known is not None and expected is not None and expected.kind == "num" and known.type.kind == "num":
            if op == "*":
                want = ir.Type("num", expected.dim / known.type.dim)
            else:
                want = ir.Type("num", expected.dim * known.type.dim if hole_left else known.type.dim / expected.dim)
        hole = self.expr(left if hole_left else right, env, want)
        return (hole, known) if hole_left else (known, hole)

    def power(self, left: ast.Expr, right: ast.Expr, span: Span, env: dict[str, ir.Expr]) -> ir.Expr | None:
        try:
            k = _rational(right)
        except _Unbounded:
            self.report(error("bad-exponent", "the exponent of `^` is too large", right.span,
                              f"its numerator and denominator must be below {EXPONENT_LIMIT}"))
            return None
        if k is None:
            self.report(error("bad-exponent", "the exponent of `^` must be a constant number", right.span,
                              "e.g. x ^ 2, x ^ -1, x ^ (1/2)"))
            return None
        base = self.expr(left, env, None)
        if base is None:
            return None
        if base.type.kind != "num":
            self.report(error("type-mismatch", f"`^` needs a number, not {base.type}", span))
            return None
        t = ir.Type("num", base.type.dim**k)
        return ir.Pow(base, k, t, span)

    def call(self, func: str, args: tuple[ast.Expr, ...], span: Span, env: dict[str, ir.Expr],
             expected: ir.Type | None) -> ir.Expr | None:
        sym = self.r.symbols.get(func)
        if sym is None or sym.kind not in ("fn", "extern"):
            close = suggest(func, [s.name for s in self.r.symbols.values() if s.kind in ("fn", "extern")])
            what = "unknown function" if sym is None else f"{func!r} is {'an' if sym.kind == 'input' else 'a'} " \
                   f"{sym.kind}, not a function; unknown function"
            self.report(error("unknown-name", f"{what} {func!r}", span,
                              *([f"did you mean {close!r}?"] if close else [])))
            return None
        sig = self.signature(sym)
        if sig is None:
            return None
        params, ret = sig
        if len(args) != len(params):
            self.report(error("arity", f"{func}() takes {len(params)} argument{'s' * (len(params) != 1)}, "
                              f"given {len(args)}", span))
            return None
        lowered = self.unify_args(func, args, params, ret, span, env, expected)
        if lowered is None:
            return None
        low_args, binding = lowered
        ret_dim = ret.dim.substitute(binding)
        if ret_dim is None:
            self.report(error("uninferable-hole", f"cannot infer the dimension of {func}()'s result", span))
            return None
        rtype = ir.Type(ret.kind, ret_dim)
        if sym.kind == "extern":
            if func not in PRIMS:
                self.report(error("bad-extern", f"no backend implements extern fn {func!r}", span,
                                  "known primitives: " + ", ".join(sorted(PRIMS))))
                return None
            return ir.Prim(func, tuple(low_args), rtype, span)
        return self.inline(sym, low_args, rtype, span)

    def unify_args(self, func: str, args: tuple[ast.Expr, ...], params: tuple[SigType, ...], ret: SigType,
                   span: Span, env: dict[str, ir.Expr],
                   expected: ir.Type | None) -> tuple[list[ir.Expr], dict[str, Dim]] | None:
        binding: dict[str, Dim] = {}
        low: list[ir.Expr | None] = [None] * len(args)
        holes = [i for i, a in enumerate(args) if isinstance(_strip(a), ast.Hole)]
        for i, a in enumerate(args):
            if i not in holes:
                low[i] = self.expr(a, env, None)
        if any(low[i] is None for i in range(len(args)) if i not in holes):
            return None
        # Bind dimension variables from the known arguments, then from the expected result.
        progress = True
        while progress:
            progress = False
            for i, p in enumerate(params):
                arg = low[i]
                if arg is not None and p.dim.bind(arg.type.dim, binding):
                    progress = True
            if expected is not None and expected.kind == ret.kind and ret.dim.bind(expected.dim, binding):
                progress = True
        for i in holes:
            dim = params[i].dim.substitute(binding)
            low[i] = self.expr(args[i], env, None if dim is None else ir.Type(params[i].kind, dim))
            if low[i] is None:
                return None
        out = cast(list[ir.Expr], low)
        for i, (p, arg) in enumerate(zip(params, out, strict=True)):
            want = p.dim.substitute(binding)
            if arg.type.kind != p.kind:
                self.report(error("type-mismatch", f"argument {i + 1} of {func}() must be {p.kind}, "
                                  f"not {arg.type}", arg.span))
                return None
            if p.kind == "bool":
                continue
            angle_ok = want == ANGLE and arg.type.dim == DIMENSIONLESS  # radians are pure numbers too
            if want is not None and want != arg.type.dim and not angle_ok:
                self.report(error("dim-mismatch", f"argument {i + 1} of {func}() has the wrong dimension",
                                  arg.span, f"expected {format_dim(want)}, found {format_dim(arg.type.dim)}"))
                return None
        return out, binding

    def inline(self, sym: Symbol, args: list[ir.Expr], rtype: ir.Type, span: Span) -> ir.Expr | None:
        decl = sym.decl
        assert isinstance(decl, ast.FnDecl)
        if sym.name in self.inlining:
            cycle = [*self.inlining[self.inlining.index(sym.name):], sym.name]
            if frozenset(cycle) not in self.cycles_reported:
                self.cycles_reported.add(frozenset(cycle))
                how = "calls itself" if len(cycle) == 2 else "is recursive: " + " -> ".join(cycle)
                self.report(error("recursive-fn", f"fn {sym.name!r} {how}", span,
                                  "fn helpers are inlined, so they cannot be recursive"))
            return None
        if self.exhausted:  # the inlining budget is spent and reported: the program has an error already
            return None
        self.inlines += 1
        self.inlining.append(sym.name)
        self.call_sites.append(span)
        try:
            env = {p.name.name: a for p, a in zip(decl.params, args, strict=True)}
            body = self.expr(decl.body, env, rtype)
            if body is not None:
                self.bound_inlined(body, span)
        finally:
            self.inlining.pop()
            self.call_sites.pop()
        if body is None:
            return None
        if body.type != rtype:
            self.report(error("dim-mismatch" if body.type.kind == rtype.kind else "type-mismatch",
                              f"fn {sym.name!r} returns {body.type}, but its signature says {rtype}", decl.body.span))
            return None
        return body

    def bound_inlined(self, body: ir.Expr, span: Span) -> None:
        """Check an inlined body against the limits. Its arguments are shared, not copied, so the IR is a
        DAG whose tree (what the interpreter and the printers walk) can be far larger and deeper than the
        work that built it: `twice(twice(…(x)))` doubles at each level with three steps each."""
        height, size = self.shape(body)
        if self.level + height > MAX_DEPTH:
            raise _Overflow(self.too_deep(span))
        if size > MAX_IR_NODES:
            raise _Overflow(self.too_large(span, f"more than {MAX_IR_NODES} nodes"))

    def shape(self, e: ir.Expr) -> tuple[int, int]:
        """(height, tree size) of an IR expression, memoized per node so that a DAG costs its node count."""
        memo = self._shape
        stack: list[tuple[ir.Expr, bool]] = [(e, False)]
        while stack:
            node, children_done = stack.pop()
            if id(node) in memo:
                continue
            kids = ir_children(node)
            if children_done:
                height = 1 + max((memo[id(k)][0] for k in kids), default=0)
                memo[id(node)] = (height, 1 + sum(memo[id(k)][1] for k in kids), node)  # node: keep its id
            else:
                stack.append((node, True))
                stack.extend((k, False) for k in kids if id(k) not in memo)
        height, size, _node = memo[id(e)]
        return height, size

    def check_fn_bodies(self) -> None:
        """Check every non-generic `fn` once, so errors show even in helpers nobody calls."""
        for sym in self.r.of_kind("fn"):
            decl = sym.decl
            assert isinstance(decl, ast.FnDecl)
            sig = self.signature(sym)
            if sig is None or any(p.dim.vars for p in sig[0]) or sig[1].dim.vars:
                continue
            args: list[ir.Expr] = [ir.InputRef(f"<{p.name.name}>", None, ir.Type(s.kind, s.dim.fixed), p.span)
                                   for p, s in zip(decl.params, sig[0], strict=True)]
            try:
                self.inline(sym, args, ir.Type(sig[1].kind, sig[1].dim.fixed), decl.span)
            except _Overflow as exc:
                self.report(exc.diagnostic)

    # ------------------------------------------------------------------ the policy
    def rules(self) -> list[ir.Rule]:
        out: list[ir.Rule] = []
        settled: dict[str, Span] = {}  # source action → the `when true` line after which nothing is reached
        for module in self.r.modules:
            for decl in module.decls:
                if not isinstance(decl, ast.FromBlock):
                    continue
                for rule in decl.rules:
                    inlines_before = self.inlines
                    try:
                        pred = self.expr(rule.pred, {}, ir.BOOL)
                    except _Overflow as exc:
                        self.report(exc.diagnostic)
                        continue
                    if pred is None:
                        continue
                    if self.inlines != inlines_before:  # else its tree is no larger than its text
                        self.rule_nodes += self.shape(pred)[1]
                    if self.rule_nodes > MAX_IR_NODES:
                        self.report(error("too-large", f"with this rule the policy holds more than {MAX_IR_NODES} "
                                          "IR nodes once its fn helpers are inlined", rule.span,
                                          "fn helpers are inlined at every call"))
                        return out
                    if pred.type.kind != "bool":
                        self.report(error("type-mismatch", f"a `when` predicate must be bool, not {pred.type}",
                                          rule.pred.span))
                        continue
                    const = ir.const_bool(pred)
                    if const is False:
                        self.report(warning("unreachable", f"`to {rule.target.name}` can never be taken: its "
                                            "predicate is always false", rule.span))
                    for src in decl.sources:
                        if src.name in settled and const is not False:  # "always false" already said it
                            self.report(warning("unreachable", f"`to {rule.target.name}` from {src.name} is never "
                                                "reached: an earlier line always holds", rule.span))
                        out.append(ir.Rule(src.name, rule.target.name, pred, rule.span.line, rule.span,
                                           rule.pred.span))
                        if const is True:
                            settled.setdefault(src.name, rule.span)
        return out

    # ------------------------------------------------------------------ claims for `idipsc verify`
    def claims(self) -> tuple[list[ir.Property], list[ir.Assumption]]:
        """Every `property` and `assume` of every module, in file order, checked as `when` predicates are."""
        props: list[ir.Property] = []
        assumptions: list[ir.Assumption] = []
        for module in self.r.modules:
            for decl in module.decls:
                if not isinstance(decl, ast.AssumeDecl | ast.PropertyDecl):
                    continue
                pred = self.claim_pred(decl)
                if pred is None:
                    continue
                if isinstance(decl, ast.AssumeDecl):
                    assumptions.append(ir.Assumption(pred, decl.span.line, decl.span))
                    continue
                sources = tuple(s.name for s in decl.sources) or tuple(self.r.actions)
                mode = cast(Literal["never", "always"], decl.mode)
                props.append(ir.Property(decl.name.name, mode, sources, decl.target.name, pred, decl.span.line,
                                         decl.span))
        return props, assumptions

    def claim_pred(self, decl: ast.AssumeDecl | ast.PropertyDecl) -> ir.Expr | None:
        what = "an assumption" if isinstance(decl, ast.AssumeDecl) else f"property {decl.name.name!r}"
        # A claim with a hole would be a sketch of a claim: nothing could fill it, and verify needs it whole.
        if self.has_hole(decl.pred):
            self.report(error("has-holes", f"{what} cannot have a hole (`??`)", decl.pred.span,
                              "write the whole condition; holes are for `to` lines"))
            return None
        holes = (len(self.pred_hole_ids), len(self.hole_by_span))
        try:
            pred = self.expr(decl.pred, {}, ir.BOOL)
        except _Overflow as exc:
            self.report(exc.diagnostic)
            return None
        if pred is None:
            return None
        if pred.type.kind != "bool":
            self.report(error("type-mismatch", f"the condition of {what} must be bool, not {pred.type}",
                              decl.pred.span))
            return None
        if (len(self.pred_hole_ids), len(self.hole_by_span)) != holes:  # a hole inside a `fn` it calls
            self.report(error("has-holes", f"{what} calls a `fn` that has a hole (`??`)", decl.pred.span))
            return None
        return pred


def _strip(e: ast.Expr) -> ast.Expr:
    while isinstance(e, ast.Paren):
        e = e.expr
    return e


def _operands(e: ast.Expr) -> tuple[ast.Expr, ...]:
    """The subexpressions of an expression node."""
    match e:
        case ast.Paren(expr=x) | ast.UnOp(operand=x) | ast.Field(expr=x):
            return (x,)
        case ast.BinOp(left=x, right=y) | ast.VecLit(x=x, y=y) | ast.Index(expr=x, index=y):
            return (x, y)
        case ast.Call(args=args):
            return args
    return ()


def ir_children(e: ir.Expr) -> tuple[ir.Expr, ...]:
    """The operands of an IR node."""
    match e:
        case ir.Neg(operand=x) | ir.Not(operand=x) | ir.Component(operand=x) | ir.Pow(base=x):
            return (x,)
        case ir.Arith(left=x, right=y) | ir.Compare(left=x, right=y) | ir.Logic(left=x, right=y):
            return (x, y)
        case ir.MakeVec(x=x, y=y):
            return (x, y)
        case ir.Prim(args=args):
            return args
    return ()


class _Unbounded(Exception):
    """An exponent whose numerator or denominator reaches EXPONENT_LIMIT."""


def _rational(e: ast.Expr) -> Fraction | None:
    """A constant exponent: a plain number, negated, parenthesized, or a quotient of those; None if it is
    not one (or divides by zero). Raises _Unbounded for one too large to be a dimension's exponent."""
    e = _strip(e)
    match e:
        case ast.Num(text=text, unit=None):
            k = exact_decimal(text)
            if k is None:
                raise _Unbounded(text)
            return k
        case ast.UnOp(op="-", operand=inner):
            k = _rational(inner)
            return None if k is None else -k
        case ast.BinOp(op="/", left=a, right=b):
            ka, kb = _rational(a), _rational(b)
            if ka is None or kb is None or kb == 0:
                return None
            if abs((ka / kb).numerator) >= EXPONENT_LIMIT or (ka / kb).denominator >= EXPONENT_LIMIT:
                raise _Unbounded(f"{ka}/{kb}")
            return ka / kb
    return None


def lower(resolved: Resolved) -> Lowered:
    """Check dimensions and types of a resolved program; on success, its typed IR policy."""
    c = _Checker(resolved)
    inputs = c.inputs()
    c.param_decls()
    c.check_fn_bodies()
    rules = c.rules()
    properties, assumptions = c.claims()
    diags = c.diags
    if any(d.is_error for d in [*resolved.diagnostics, *diags]):
        return Lowered(None, diags, c.pred_holes)
    domain = Domain(resolved.domain_name, tuple(resolved.actions), tuple(inputs))
    path = resolved.root.path if resolved.root is not None else "<string>"
    policy = ir.Policy(domain, tuple(c.params), tuple(rules), path, tuple(properties), tuple(assumptions))
    return Lowered(policy, diags, c.pred_holes)
