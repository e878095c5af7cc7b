"""pips operators as `.asp` expressions, under pips' own semantics or the operators' intended ones."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from idipsc.units import ANGLE, DIMENSIONLESS, LENGTH, Dim, format_dim

Semantics = Literal["pips", "fixed"]


def _f32(x: float) -> float:
    """pips read and computed every number as a C float."""
    return float(np.float32(x))


@dataclass(frozen=True)
class ObstacleInput:
    """The input holding pips' obstacle list (`human_states`), which StraightFreePathLength scans."""

    name: str
    size: int


@dataclass(frozen=True)
class _Tx:
    """A translated expression: its `.asp` text, kind, dimension, and precedence (for parentheses)."""

    text: str
    kind: str
    dim: Dim
    prec: int


# precedence levels of the .asp grammar, low to high
_OR, _AND, _CMP, _SUM, _PROD, _UNARY, _ATOM = range(1, 8)
_EPS = "0.000001"  # pips' geometry::kEpsilon margin of Gt/Lt, in the unit of the compared values
_CMP_OPS = {"Gt": ">", ">": ">", "Lt": "<", "<": "<", "Gte": ">=", ">=": ">=", "Lte": "<=", "<=": "<=",
            "Eq": "=="}
_FLIP = {">": "<", "<": ">", ">=": "<=", "<=": ">=", "==": "=="}
_SFPL = "StraightFreePathLength"
_HELPER = {">": "sfpl_gt", "<": "sfpl_lt", ">=": "sfpl_ge", "<=": "sfpl_le"}


def literal_unit(dim: Dim) -> str:
    """The unit written after a number of dimension `dim` (`m`, `m/s`, `m^2`; empty if dimensionless)."""
    if dim == DIMENSIONLESS:
        return ""
    text = format_dim(dim)
    if "(" in text:
        raise ValueError(f"a constant of dimension {text} cannot be written as a literal")
    # a unit token must start with a symbol: 1/s is written m/m/s
    return " " + ("m/m" + text[1:] if text.startswith("1/") else text)


def literal(value: float, dim: Dim) -> str:
    if not math.isfinite(value):
        raise ValueError(f"the constant {value} is not finite")
    return f"{value!r}{literal_unit(dim)}"


def _split_top(text: str, sep: str) -> list[str]:
    """`text` cut at each `sep` outside parentheses."""
    parts, depth, start, i = [], 0, 0, 0
    while i < len(text):
        ch = text[i]
        depth += (ch == "(") - (ch == ")")
        if depth == 0 and text.startswith(sep, i):
            parts.append(text[start:i])
            start = i = i + len(sep)
            continue
        i += 1
    return [*parts, text[start:]]


def wrap_rule(head: str, pred: str, indent: str, width: int = 100) -> str:
    """`head pred;` on one line, or broken before its top-level `||`, then `&&`, when too long."""
    if len(indent + head + pred) < width:
        return f"{indent}{head}{pred};"
    for sep in (" || ", " && "):
        parts = _split_top(pred, sep)
        if len(parts) > 1:
            return f"{indent}{head}{parts[0]}" + "".join(
                f"\n{indent}    {sep.strip()} {p}" for p in parts[1:]) + ";"
    return f"{indent}{head}{pred};"


def _wrap(t: _Tx, prec: int) -> str:
    return t.text if t.prec >= prec else f"({t.text})"


def _const_value(node: dict[str, Any]) -> float | None:
    """The value of a constant subtree (a Num, a filled Param, or float32 arithmetic on those)."""
    kind = node.get("node")
    if kind == "Num":
        return _f32(float(node["value"]))
    if kind in ("Param", "Feature"):
        inner = node.get("value")
        return _const_value(inner) if isinstance(inner, dict) else None
    if kind == "BinOp" and node.get("op") in ("Plus", "Minus", "Times", "DividedBy"):
        a, b = _const_value(node["left"]), _const_value(node["right"])
        if a is None or b is None:
            return None
        x, y = np.float32(a), np.float32(b)
        with np.errstate(all="ignore"):
            r = {"Plus": x + y, "Minus": x - y, "Times": x * y, "DividedBy": x / y}[node["op"]]
        return float(r)
    return None


def _param_name(node: dict[str, Any]) -> str | None:
    if node.get("node") == "Param":
        return str(node.get("name", "p"))
    if node.get("node") == "BinOp":
        return _param_name(node["left"]) or _param_name(node["right"])
    return None


def _is_const(node: dict[str, Any]) -> bool:
    return node.get("node") in ("Num", "Param") or (
        node.get("node") == "BinOp" and node.get("op") in ("Plus", "Minus", "Times", "DividedBy")
        and _is_const(node["left"]) and _is_const(node["right"]))


def _unfeature(node: dict[str, Any]) -> dict[str, Any]:
    while node.get("node") == "Feature" and isinstance(node.get("value"), dict):
        node = node["value"]
    return node


class Translator:
    """pips JSON trees → `.asp` expressions, collecting the inputs, params and helpers they need."""

    def __init__(self, semantics: Semantics, variables: dict[str, tuple[str, Dim]],
                 obstacles: ObstacleInput | None) -> None:
        self.pips = semantics == "pips"
        self.variables = variables
        self.obstacles = obstacles
        self.used: dict[str, None] = {}
        self.params: list[tuple[str, Dim, float | None, str]] = []
        self.helpers: set[str] = set()
        self._prefix = ""
        self._shared: dict[tuple[str, str, Dim, float | None], str] = {}

    # ---- the pieces of the output file ----
    def input_lines(self) -> list[str]:
        out = []
        for name in self.variables:
            if name in self.used:
                kind, dim = self.variables[name]
                out.append(f"input {name}: {kind if kind == 'bool' else f'{kind}[{format_dim(dim)}]'};")
        if self.helpers and self.obstacles is not None:
            o = self.obstacles
            out.append(f"input {o.name}[{o.size}]: vec[m];  // pips' obstacle list (the humans' poses)")
        return out

    def param_lines(self) -> list[str]:
        out = []
        for name, dim, value, note in self.params:
            default = "??" if value is None else literal(value, dim)
            out.append(f"param {name}: {format_dim(dim)} = {default};" + (f"  // {note}" if note else ""))
        return out

    def helper_lines(self) -> list[str]:
        if not self.helpers:
            return []
        o = self.obstacles
        assert o is not None
        elems = [f"{o.name}[{i}]" for i in range(o.size)]
        blocks = [f"sfpl_blocks({e}, v)" for e in elems]
        free = [f"{e}.x - 0.9 m" for e in elems]
        pairs = list(zip(blocks, free, strict=True))
        out = [
            "// pips' StraightFreePathLength(v): the robot (1 m long, 0.44 m wide, 0.4 m margins) drives",
            "// straight ahead; an obstacle p blocks it when |p.y| <= 0.62 m, p.x > 0 and p.x - 0.9 m < |v|.",
            "// Its value is the least p.x - 0.9 m of the blocking obstacles (at least 0 m), or 9999 m when",
            f"// none blocks. .asp has no loops: comparisons are unrolled over {o.name}[0..{o.size - 1}].",
            "fn sfpl_blocks(p: vec[m], v: vec[m]) -> bool = abs(p.y) <= 0.62 m && p.x > 0 m && p.x - 0.9 m < "
            "norm(v);",
            "fn sfpl_blocked(v: vec[m]) -> bool =",
            "    " + "\n    || ".join(blocks) + ";",
        ]
        for op in sorted(self.helpers):
            out.append(f"fn {_HELPER[op]}(v: vec[m], th: num[m]) -> bool =")
            out.append(f"    (!sfpl_blocked(v) && 9999 m {op} th)")
            if op in (">", ">="):  # every blocking obstacle is farther than th, or th is below 0 m
                every = "\n            && ".join(f"(!{b} || {f} {op} th)" for b, f in pairs)
                out.append(f"    || (sfpl_blocked(v) && (0 m {op} th\n        || ({every})));")
            else:  # some blocking obstacle is nearer than th, and th is above 0 m
                some = "\n        || ".join(f"({b} && {f} {op} th)" for b, f in pairs)
                out.append(f"    || (0 m {op} th && ({some}));")
        return out

    # ---- translation ----
    def predicate(self, tree: dict[str, Any], prefix: str) -> str:
        self._prefix = prefix
        t = self.tr(tree, None)
        if t.kind != "bool":
            raise ValueError(f"the predicate is a {t.kind}, not a bool")
        return t.text

    def _param(self, node: dict[str, Any], dim: Dim) -> _Tx:
        base = _param_name(node) or "c"
        value = _const_value(node)
        # pips names a sketch's parameters: a name that recurs in one predicate with the same value (a
        # sketch repeating an atom) is one parameter, which repair then tunes as one
        key = (self._prefix, base, dim, value)
        if key in self._shared:
            return _Tx(self._shared[key], "num", dim, _ATOM)
        name = f"{self._prefix}_{base}"
        taken = {p[0] for p in self.params}
        k = 2
        while name in taken:
            name, k = f"{self._prefix}_{base}_{k}", k + 1
        inner = node.get("value") if node.get("node") == "Param" else node
        note = ""
        if isinstance(inner, dict) and inner.get("node") == "BinOp":
            note = f"pips stored {self.pips_text(inner)}, summed in float32"
        self.params.append((name, dim, value, note))
        if value is not None:
            self._shared[key] = name
        return _Tx(name, "num", dim, _ATOM)

    def _operand(self, node: dict[str, Any], want: Dim | None) -> _Tx:
        if node.get("node") == "Param" or (node.get("node") == "BinOp" and _is_const(node)
                                           and _param_name(node)):
            return self._param(node, want if want is not None else DIMENSIONLESS)
        return self.tr(node, want)

    def _pair(self, node: dict[str, Any]) -> tuple[_Tx, _Tx]:
        """Both operands; a constant side takes the dimension of the other (pips' params carry none)."""
        left, right = node["left"], node["right"]
        if _is_const(left) and not _is_const(right):
            b = self._operand(right, None)
            return self._operand(left, b.dim), b
        a = self._operand(left, None)
        return a, self._operand(right, a.dim)

    def tr(self, node: dict[str, Any], want: Dim | None) -> _Tx:
        kind = node.get("node")
        if kind == "Feature":
            if not isinstance(node.get("value"), dict):
                raise ValueError("the predicate has an unfilled feature hole")
            return self.tr(node["value"], want)
        if kind == "Param":
            return self._param(node, want if want is not None else DIMENSIONLESS)
        if kind == "Num":
            dim = want if want is not None else DIMENSIONLESS
            return _Tx(literal(_f32(float(node["value"])), dim), "num", dim, _UNARY)
        if kind == "Bool":
            return _Tx("true" if node.get("value") else "false", "bool", DIMENSIONLESS, _ATOM)
        if kind == "Vec":
            dim = want if want is not None else DIMENSIONLESS
            x, y = (literal(_f32(float(c)), dim) for c in node["value"])
            return _Tx(f"vec({x}, {y})", "vec", dim, _ATOM)
        if kind == "Var":
            name = str(node["name"])
            self.used[name] = None
            k, dim = self.variables[name]
            return _Tx(name, k, dim, _ATOM)
        if kind == "UnOp":
            return self._unop(str(node.get("op")), node["input"])
        if kind == "BinOp":
            return self._binop(str(node.get("op")), node)
        raise ValueError(f"pips node {kind!r} has no .asp form")

    def _unop(self, op: str, arg: dict[str, Any]) -> _Tx:
        if op == _SFPL:
            raise ValueError("StraightFreePathLength is supported only compared with a threshold")
        x = self.tr(arg, None)
        a = _wrap(x, _ATOM)
        match op:
            case "Abs":
                return _Tx(f"abs({x.text})", "num", x.dim, _ATOM)
            case "Sq":
                return _Tx(f"sq({x.text})", "num", x.dim**2, _ATOM)
            case "Cos" | "Sin":
                return _Tx(f"{op.lower()}({x.text})", "num", DIMENSIONLESS, _ATOM)
            case "Heading":
                return _Tx(f"vec(cos({x.text}), sin({x.text}))", "vec", DIMENSIONLESS, _ATOM)
            case "Angle":
                return _Tx(f"angle({x.text})", "num", ANGLE, _ATOM)
            case "NormSq":
                return _Tx(f"dot({x.text}, {x.text})", "num", x.dim**2, _ATOM)
            case "Norm" if self.pips:  # pips' interpreter maps Norm to NormSq
                return _Tx(f"dot({x.text}, {x.text})", "num", x.dim**2, _ATOM)
            case "Norm":
                return _Tx(f"norm({x.text})", "num", x.dim, _ATOM)
            case "Perp":
                return _Tx(f"vec(-{a}.y, {a}.x)", "vec", x.dim, _ATOM)
            case "VecX" | "VecY":
                return _Tx(f"{a}.{op[-1].lower()}", "num", x.dim, _ATOM)
            case "Not":
                return _Tx(f"!{_wrap(x, _UNARY)}", "bool", DIMENSIONLESS, _UNARY)
        raise ValueError(f"pips operator {op!r} has no .asp form")

    def _binop(self, op: str, node: dict[str, Any]) -> _Tx:
        if op in _CMP_OPS:
            return self._compare(_CMP_OPS[op], node)
        if op in ("And", "&&", "Or", "||"):
            a, b = self.tr(node["left"], None), self.tr(node["right"], None)
            prec, sym = (_AND, "&&") if op in ("And", "&&") else (_OR, "||")
            return _Tx(f"{_wrap(a, prec)} {sym} {_wrap(b, prec + 1)}", "bool", DIMENSIONLESS, prec)
        a, b = self._pair(node)
        match op:
            case "Plus" | "Minus":
                sym = "+" if op == "Plus" else "-"
                return _Tx(f"{_wrap(a, _SUM)} {sym} {_wrap(b, _PROD)}", a.kind, a.dim, _SUM)
            case "Times":
                k = "vec" if "vec" in (a.kind, b.kind) else "num"
                return _Tx(f"{_wrap(a, _PROD)} * {_wrap(b, _UNARY)}", k, a.dim * b.dim, _PROD)
            case "DividedBy":
                return _Tx(f"{_wrap(a, _PROD)} / {_wrap(b, _UNARY)}", a.kind, a.dim / b.dim, _PROD)
            case "Dot":
                return _Tx(f"dot({a.text}, {b.text})", "num", a.dim * b.dim, _ATOM)
            case "Cross" if self.pips:  # pips' Cross adds the two products
                u, v = _wrap(a, _ATOM), _wrap(b, _ATOM)
                return _Tx(f"{u}.x * {v}.y + {u}.y * {v}.x", "num", a.dim * b.dim, _SUM)
            case "Cross":
                return _Tx(f"cross({a.text}, {b.text})", "num", a.dim * b.dim, _ATOM)
            case "SqDist" if self.pips:  # pips' SqDist returns the plain distance
                return _Tx(f"dist({a.text}, {b.text})", "num", a.dim, _ATOM)
            case "SqDist":
                return _Tx(f"sq(dist({a.text}, {b.text}))", "num", a.dim**2, _ATOM)
            case "AngleDist":
                x, y = (t.text if t.dim == ANGLE else f"{_wrap(t, _PROD)} * 1 rad" for t in (a, b))
                return _Tx(f"abs(angle_diff({x}, {y}))", "num", ANGLE, _ATOM)
        raise ValueError(f"pips operator {op!r} has no .asp form")

    def _compare(self, sym: str, node: dict[str, Any]) -> _Tx:
        left, right = _unfeature(node["left"]), _unfeature(node["right"])
        is_sfpl = [n.get("node") == "UnOp" and n.get("op") == _SFPL for n in (left, right)]
        if any(is_sfpl):
            if all(is_sfpl) or sym == "==":
                raise ValueError("StraightFreePathLength is supported only compared with a threshold")
            if is_sfpl[1]:
                left, right, sym = right, left, _FLIP[sym]
            return self._sfpl(sym, left["input"], right)
        a, b = self._pair(node)
        if a.kind == "bool" and sym != "==":
            raise ValueError(f"cannot compare booleans with {sym}")
        rhs = _wrap(b, _SUM)
        if self.pips and sym in (">", "<"):  # pips: Gt(a, b) is a - b > eps, Lt(a, b) is a - b < -eps
            rhs = f"{_wrap(b, _SUM)} {'+' if sym == '>' else '-'} {_EPS}{literal_unit(a.dim)}"
        return _Tx(f"{_wrap(a, _SUM)} {sym} {rhs}", "bool", DIMENSIONLESS, _CMP)

    def _sfpl(self, sym: str, arg: dict[str, Any], bound: dict[str, Any]) -> _Tx:
        if self.obstacles is None:
            raise ValueError("StraightFreePathLength scans pips' obstacle list: name the input that holds it")
        v = self.tr(arg, None)
        if v.kind != "vec" or v.dim != LENGTH:
            raise ValueError("StraightFreePathLength needs a position (vec[m])")
        th = self._operand(bound, LENGTH)
        text = th.text
        if self.pips and sym in (">", "<"):
            text = f"{_wrap(th, _SUM)} {'+' if sym == '>' else '-'} {_EPS} m"
        self.helpers.add(sym)
        return _Tx(f"{_HELPER[sym]}({v.text}, {text})", "bool", DIMENSIONLESS, _ATOM)

    def pips_text(self, node: dict[str, Any]) -> str:
        """pips' own notation of a tree, for the comments that say where each line came from."""
        kind = node.get("node")
        if kind in ("Feature", "Param"):
            inner = node.get("value")
            return self.pips_text(inner) if isinstance(inner, dict) else "??"
        if kind == "Num":
            return f"{_f32(float(node['value'])):.9g}"
        if kind == "Var":
            return str(node["name"])
        if kind in ("Bool", "Vec"):
            return json.dumps(node.get("value"))
        if kind == "UnOp":
            return f"{node.get('op')}({self.pips_text(node['input'])})"
        if kind == "BinOp":
            return f"{node.get('op')}({self.pips_text(node['left'])}, {self.pips_text(node['right'])})"
        return f"<{kind}>"


__all__ = ["ObstacleInput", "Semantics", "Translator", "literal", "literal_unit", "wrap_rule"]
