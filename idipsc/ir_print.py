"""The typed IR as readable text (`idipsc check --dump-after lower`): SI constants, every type explicit."""

from __future__ import annotations

from fractions import Fraction
from typing import assert_never

from idipsc import ir
from idipsc.units import format_dim

_Work = str | ir.Expr


def _const(c: ir.Const) -> str:
    v = c.value
    if isinstance(v, bool):
        return "true" if v else "false"
    unit = "" if c.type.dim.dimensionless else " " + format_dim(c.type.dim)
    if isinstance(v, tuple):
        return f"vec({v[0]!r}, {v[1]!r}){unit}"
    return f"{v!r}{unit}"


def _exponent(k: Fraction) -> str:
    return str(k.numerator) if k.denominator == 1 else f"({k.numerator}/{k.denominator})"


def _parts(e: ir.Expr) -> list[_Work]:
    """Every compound node in parentheses, so the dump shows exactly how the checker grouped things."""
    match e:
        case ir.Const():
            return [_const(e)]
        case ir.InputRef(name=name, index=index):
            return [name if index is None else f"{name}[{index}]"]
        case ir.ParamRef(name=name):
            return [name]
        case ir.PredHole(id=hole_id):
            return [f"??{hole_id}"]
        case ir.Neg(operand=operand):
            return ["-(", operand, ")"]
        case ir.Not(operand=operand):
            return ["!(", operand, ")"]
        case ir.Arith(op=op, left=left, right=right):
            return ["(", left, f" {op} ", right, ")"]
        case ir.Compare(op=op, left=left, right=right) | ir.Logic(op=op, left=left, right=right):
            return ["(", left, f" {op} ", right, ")"]
        case ir.Pow(base=base, exponent=k):
            return ["(", base, f" ^ {_exponent(k)})"]
        case ir.Component(operand=operand, axis=axis):
            field = "." + ("x" if axis == 0 else "y")
            return ["(", operand, ")" + field] if isinstance(operand, ir.Neg) else [operand, field]
        case ir.MakeVec(x=x, y=y):
            return ["vec(", x, ", ", y, ")"]
        case ir.Prim(name=name, args=args):
            out: list[_Work] = [name + "("]
            for i, a in enumerate(args):
                if i:
                    out.append(", ")
                out.append(a)
            return [*out, ")"]
        case _:
            assert_never(e)


def format_expr(e: ir.Expr) -> str:
    """One IR expression on one line; an explicit stack, so deep nesting does not recurse."""
    out: list[str] = []
    stack: list[_Work] = [e]
    while stack:
        item = stack.pop()
        if isinstance(item, str):
            out.append(item)
        else:
            stack.extend(reversed(_parts(item)))
    return "".join(out)


def format_param(p: ir.Param) -> str:
    default = "??" if p.default is None else repr(p.default)
    origin = "  (from a `??`)" if p.anonymous else ""
    return f"param {p.name}: {format_dim(p.dim)} = {default}{origin}"


def format_policy(policy: ir.Policy) -> str:
    """The whole lowered program: domain, inputs, params with SI defaults, and the rules in trial order."""
    d = policy.domain
    lines = [f"policy {policy.path}", f"domain {d.name}",
             "actions " + ", ".join(d.actions) + (f"  (initial {d.actions[0]})" if d.actions else "")]
    for spec in d.inputs:
        shape = "" if spec.size is None else f"[{spec.size}]"
        typ = "bool" if spec.kind == "bool" else f"{spec.kind}[{format_dim(spec.dim)}]"
        lines.append(f"input {spec.name}{shape}: {typ}")
    lines.extend(format_param(p) for p in policy.params)
    for r in policy.rules:
        lines.append(f"rule line {r.line}: {r.source} -> {r.target} when {format_expr(r.pred)}")
    return "\n".join(lines) + "\n"


__all__ = ["format_expr", "format_param", "format_policy"]
