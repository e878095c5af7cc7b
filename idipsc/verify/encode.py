"""The typed IR as z3 terms, with the interpreter's meaning (idipsc/interp.py, idipsc/prims.py).

`fn` helpers are already inlined in the IR. A subexpression that occurs several times (the same `norm(p)`
in a `to` line and in a property) is encoded once, so that z3 sees one value and not two.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any, TypeAlias, assert_never

import z3

from idipsc import interp, ir
from idipsc.dims import ir_children
from idipsc.verify.floats import F, Floats, conj, disj, neg

Vec = tuple[F, F]
Value: TypeAlias = "F | Vec | Any"  # a number, a vector, or a z3 bool (z3 has no types for mypy)
Key = tuple[object, ...]


@dataclass(frozen=True, slots=True)
class InputVar:
    """A z3 variable standing for (one component of) an input: `name`, element `index`, `axis` 0/1 of a vec."""

    name: str
    index: int | None
    axis: int | None
    kind: str  # "num" or "bool"


def input_var_name(name: str, index: int | None, axis: int | None) -> str:
    elem = "" if index is None else f"[{index}]"
    comp = "" if axis is None else (".x" if axis == 0 else ".y")
    return f"{name}{elem}{comp}"


class Unsupported(Exception):
    """An IR node this encoder does not know (a hole): the property cannot be checked."""


@dataclass
class Encoder:
    """Encodes the expressions of one policy in one float model (ideal or sound)."""

    floats: Floats
    params: Mapping[str, float]
    inputs: dict[str, InputVar] = field(default_factory=dict)  # z3 name → what it stands for
    uses: set[str] = field(default_factory=set)  # which approximated primitives the encoding used
    # Per expression (by its key): the nonlinear operations left free within it (floats.Left.index), for
    # refinement; whether it is constant; its encoding; and the expression itself.
    _ops: dict[Key, frozenset[int]] = field(default_factory=dict)
    _constants: dict[Key, bool] = field(default_factory=dict)
    _memo: dict[Key, Value] = field(default_factory=dict)
    _nodes: dict[Key, ir.Expr] = field(default_factory=dict)
    _keys: dict[int, Key] = field(default_factory=dict)  # id of an IR node (alive with the policy) → key

    def boolean(self, e: ir.Expr) -> z3.BoolRef:
        out = self.value(e)
        assert not isinstance(out, F | tuple)
        return out

    def num(self, e: ir.Expr) -> F:
        out = self.value(e)
        assert isinstance(out, F)
        return out

    def vec(self, e: ir.Expr) -> Vec:
        out = self.value(e)
        assert isinstance(out, tuple)
        return out

    def key(self, e: ir.Expr) -> Key:
        """What makes two expressions one value: their structure, as IR equality has it, but with numbers by
        their text, so that `x / 0.0` and `x / -0.0` (+inf and -inf) stay apart (0.0 == -0.0 in Python)."""
        k = self._keys.get(id(e))
        if k is None:
            parts: list[object] = [type(e).__name__]
            for f in fields(e):
                if f.name == "span":
                    continue
                v = getattr(e, f.name)
                if isinstance(v, tuple) and v and not isinstance(v[0], float):  # a Prim's arguments
                    parts.append(tuple(self.key(a) for a in v))
                elif isinstance(v, ir.Expr):
                    parts.append(self.key(v))
                else:
                    parts.append(repr(v) if isinstance(v, float | tuple) else v)
            k = tuple(parts)
            self._keys[id(e)] = k
        return k

    def value(self, e: ir.Expr) -> Value:
        k = self.key(e)
        hit = self._memo.get(k)
        if hit is None:
            start = len(self.floats.left_free)
            hit = self._folded(e) if self._constant(e) else self._encode(e)
            self._memo[k] = hit
            self._nodes[k] = e
            own = {left.index for left in self.floats.left_free[start:] if left.index >= 0}
            for child in ir_children(e):  # a child met before was not encoded again, but its ops count
                own |= self._ops.get(self.key(child), frozenset())
            self._ops[k] = frozenset(own)
        return hit

    def ops_in(self, e: ir.Expr) -> frozenset[int]:
        """The nonlinear operations left free within an encoded expression."""
        return self._ops.get(self.key(e), frozenset())

    def _constant(self, e: ir.Expr) -> bool:
        """Whether `e` reads no input (params are constants here: verify uses their defaults)."""
        k = self.key(e)
        known = self._constants.get(k)
        if known is None:
            known = not isinstance(e, ir.InputRef | ir.PredHole) and all(self._constant(c) for c in ir_children(e))
            self._constants[k] = known
        return known

    def _folded(self, e: ir.Expr) -> Value:
        """A constant expression, computed as the interpreter computes it: exact, whatever it calls (pow,
        sin, …), where the encoding of the operations could only bound the result."""
        if isinstance(e, ir.ParamRef) and e.name not in self.params:
            raise Unsupported(f"parameter {e.name!r} has no value")
        value = interp.evaluate(e, {}, self.params)
        if isinstance(value, bool):
            return z3.BoolVal(value)
        if isinstance(value, tuple):
            return (self.floats.const(value[0]), self.floats.const(value[1]))
        return self.floats.const(float(value))

    def compares(self) -> list[tuple[ir.Compare, z3.BoolRef]]:
        """Every comparison encoded, with its term."""
        return [(e, self._memo[k]) for k, e in self._nodes.items() if isinstance(e, ir.Compare)]

    def _input(self, ref: ir.InputRef) -> Value:
        kind = ref.type.kind
        if kind == "bool":
            name = input_var_name(ref.name, ref.index, None)
            self.inputs[name] = InputVar(ref.name, ref.index, None, "bool")
            return z3.Bool(name)
        parts = []
        for axis in ((0, 1) if kind == "vec" else (None,)):
            name = input_var_name(ref.name, ref.index, axis)
            self.inputs[name] = InputVar(ref.name, ref.index, axis, "num")
            parts.append(self.floats.input(name))
        return (parts[0], parts[1]) if kind == "vec" else parts[0]

    def _const(self, value: float | bool | tuple[float, float]) -> Value:
        if isinstance(value, bool):
            return z3.BoolVal(value)
        if isinstance(value, tuple):
            return (self.floats.const(value[0]), self.floats.const(value[1]))
        return self.floats.const(value)

    def _encode(self, e: ir.Expr) -> Value:
        fl = self.floats
        match e:
            case ir.Const(value=value):
                return self._const(value)
            case ir.InputRef():
                return self._input(e)
            case ir.ParamRef(name=name):
                if name not in self.params:
                    raise Unsupported(f"parameter {name!r} has no value")
                return fl.const(float(self.params[name]))
            case ir.PredHole():
                raise Unsupported("the policy has a predicate hole `??`")
            case ir.Neg(operand=x):
                v = self.value(x)
                if isinstance(v, tuple):
                    return (fl.negate(v[0]), fl.negate(v[1]))
                assert isinstance(v, F)
                return fl.negate(v)
            case ir.Not(operand=x):
                return neg(self.boolean(x))
            case ir.Logic(op=op, left=a, right=b):
                la, lb = self.boolean(a), self.boolean(b)
                return conj(la, lb) if op == "&&" else disj(la, lb)
            case ir.Arith():
                return self._arith(e)
            case ir.Pow(base=base, exponent=k):
                if k != 0:
                    self.uses.add("^")
                return fl.power(self.num(base), k)
            case ir.Compare(op=op, left=a, right=b):
                return self._compare(op, a, b)
            case ir.Component(operand=x, axis=axis):
                return self.vec(x)[axis]
            case ir.MakeVec(x=x, y=y):
                return (self.num(x), self.num(y))
            case ir.Prim():
                return self._prim(e)
            case _:
                assert_never(e)

    def _arith(self, e: ir.Arith) -> Value:
        fl = self.floats
        a, b = self.value(e.left), self.value(e.right)
        if isinstance(a, tuple) and isinstance(b, tuple):
            op = fl.add if e.op == "+" else fl.sub
            return (op(a[0], b[0]), op(a[1], b[1]))
        if isinstance(a, tuple):
            assert isinstance(b, F)
            if e.op == "*":
                return (fl.mul(a[0], b), fl.mul(a[1], b))
            return (fl.div(a[0], b), fl.div(a[1], b))
        if isinstance(b, tuple):
            assert isinstance(a, F)
            return (fl.mul(a, b[0]), fl.mul(a, b[1]))
        assert isinstance(a, F) and isinstance(b, F)
        match e.op:
            case "+":
                return fl.add(a, b)
            case "-":
                return fl.sub(a, b)
            case "*":
                return fl.mul(a, b, square=self.key(e.left) == self.key(e.right))
            case "/":
                return fl.div(a, b)
        raise AssertionError(e.op)

    def _compare(self, op: str, a: ir.Expr, b: ir.Expr) -> z3.BoolRef:
        fl = self.floats
        la, lb = self.value(a), self.value(b)
        if not isinstance(la, F):  # `==` / `!=` on two bools
            assert not isinstance(la, tuple) and not isinstance(lb, F | tuple)
            return la == lb if op == "==" else la != lb
        assert isinstance(lb, F)
        match op:
            case "<":
                return fl.less(la, lb, strict=True)
            case "<=":
                return fl.less(la, lb, strict=False)
            case ">":
                return fl.less(lb, la, strict=True)
            case ">=":
                return fl.less(lb, la, strict=False)
            case "==":
                return fl.equal(la, lb)
            case "!=":
                return neg(fl.equal(la, lb))
        raise AssertionError(op)

    def _prim(self, e: ir.Prim) -> Value:
        fl = self.floats
        args = [self.value(a) for a in e.args]

        def num(i: int) -> F:
            v = args[i]
            assert isinstance(v, F)
            return v

        def vec(i: int) -> Vec:
            v = args[i]
            assert isinstance(v, tuple)
            return v

        def norm(x: F, y: F) -> F:  # prims.p_norm: sqrt(x*x + y*y), in that order
            return fl.sqrt(fl.add(fl.mul(x, x, square=True), fl.mul(y, y, square=True)))

        match e.name:
            case "abs":
                return fl.abs(num(0))
            case "sq":
                return fl.mul(num(0), num(0), square=True)
            case "sqrt":
                return fl.sqrt(num(0))
            case "min":  # a if a <= b else b, so that min(NaN, b) is b
                a, b = num(0), num(1)
                return fl.select(fl.less(a, b, strict=False), a, b)
            case "max":
                a, b = num(0), num(1)
                return fl.select(fl.less(b, a, strict=False), a, b)
            case "norm":
                x, y = vec(0)
                return norm(x, y)
            case "dist":
                (ax, ay), (bx, by) = vec(0), vec(1)
                return norm(fl.sub(ax, bx), fl.sub(ay, by))
            case "dot":
                (ax, ay), (bx, by) = vec(0), vec(1)
                return fl.add(fl.mul(ax, bx), fl.mul(ay, by))
            case "cross":
                (ax, ay), (bx, by) = vec(0), vec(1)
                return fl.sub(fl.mul(ax, by), fl.mul(ay, bx))
            case "angle":
                self.uses.add("angle")
                x, y = vec(0)
                return fl.atan2(y, x)
            case "angle_diff":
                self.uses.add("angle_diff")
                return fl.wrap(fl.sub(num(0), num(1)))
            case "sin" | "cos":
                self.uses.add(e.name)
                return fl.sin_cos(num(0), e.name)
        raise Unsupported(f"no encoding of the primitive {e.name!r}")


__all__ = ["Encoder", "InputVar", "Unsupported", "input_var_name"]
