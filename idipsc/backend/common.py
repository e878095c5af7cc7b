"""Lowering shared by the backends: vectors as scalars, constants folded, common subexpressions shared."""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, assert_never

from idipsc import ir, prims
from idipsc.diagnostics import ProgramError, error

# ---------------------------------------------------------------------------------------------- scalar nodes
# The backends see a DAG of scalar operations (a vector is two scalars). Children are node ids into one Graph,
# so equal subexpressions are one node (hash-consing) and hashing never walks a whole tree.

Fn = Literal["sqrt", "fabs", "sin", "cos", "atan2", "pow", "min", "max", "wrap"]
ScalarKind = Literal["num", "bool"]


@dataclass(frozen=True, slots=True)
class Num:
    value: float = field(compare=False)
    key: str = field(init=False)  # float.hex(): tells -0.0 from 0.0 and makes a NaN equal to itself

    def __post_init__(self) -> None:
        object.__setattr__(self, "key", float(self.value).hex())


@dataclass(frozen=True, slots=True)
class Bool:
    value: bool


@dataclass(frozen=True, slots=True)
class In:
    """One scalar of the state: input `name`, element `index` of an array input, component `axis` of a vec."""

    name: str
    index: int | None
    axis: Literal[0, 1] | None
    kind: ScalarKind


@dataclass(frozen=True, slots=True)
class Par:
    name: str


@dataclass(frozen=True, slots=True)
class Un:
    op: Literal["-", "!"]
    arg: int


@dataclass(frozen=True, slots=True)
class Bin:
    op: Literal["+", "-", "*", "/"]
    a: int
    b: int


@dataclass(frozen=True, slots=True)
class Cmp:
    op: Literal["<", "<=", ">", ">=", "==", "!="]
    a: int
    b: int


@dataclass(frozen=True, slots=True)
class Logic:
    op: Literal["&&", "||"]
    a: int
    b: int


@dataclass(frozen=True, slots=True)
class Call:
    fn: Fn
    args: tuple[int, ...]


Node = Num | Bool | In | Par | Un | Bin | Cmp | Logic | Call
Value = float | bool

# The reference meaning of each scalar function: the very functions idipsc.prims gives the interpreter.
CALLS: dict[str, Callable[..., float]] = {
    "sqrt": prims.ieee_sqrt, "fabs": math.fabs, "sin": prims.ieee_sin, "cos": prims.ieee_cos, "atan2": math.atan2,
    "pow": prims.ieee_pow, "min": prims.p_min, "max": prims.p_max, "wrap": prims.wrap_angle,
}


def children(node: Node) -> tuple[int, ...]:
    match node:
        case Num() | Bool() | In() | Par():
            return ()
        case Un(arg=a):
            return (a,)
        case Bin(a=a, b=b) | Cmp(a=a, b=b) | Logic(a=a, b=b):
            return (a, b)
        case Call(args=args):
            return args
        case _:
            assert_never(node)


def kind_of(node: Node) -> ScalarKind:
    match node:
        case Num() | Par() | Bin() | Call():
            return "num"
        case Bool() | Cmp() | Logic():
            return "bool"
        case Un(op=op):
            return "bool" if op == "!" else "num"
        case In(kind=kind):
            return kind
        case _:
            assert_never(node)


def apply(node: Node, args: Sequence[Value]) -> Value:
    """The value of an operation on constant operands, computed exactly as the interpreter computes it."""
    match node:
        case Num(value=v) | Bool(value=v):
            return v
        case In() | Par():
            raise ValueError("an input or parameter has no constant value")
        case Un(op=op):
            return -float(args[0]) if op == "-" else not args[0]
        case Bin(op=op):
            x, y = float(args[0]), float(args[1])
            if op == "+":
                return x + y
            if op == "-":
                return x - y
            return x * y if op == "*" else prims.ieee_div(x, y)
        case Cmp(op=op):
            a, b = args
            if op == "==":
                return a == b
            if op == "!=":
                return a != b
            x, y = float(a), float(b)
            return {"<": x < y, "<=": x <= y, ">": x > y, ">=": x >= y}[op]
        case Logic(op=op):
            return bool(args[0]) and bool(args[1]) if op == "&&" else bool(args[0]) or bool(args[1])
        case Call(fn=fn):
            return CALLS[fn](*(float(a) for a in args))
        case _:
            assert_never(node)


class Graph:
    """Scalar nodes, hash-consed and folded as they are made."""

    def __init__(self) -> None:
        self.nodes: list[Node] = []
        self._ids: dict[Node, int] = {}
        # The constant value of every constant node, including compound ones whose value is not finite (those
        # stay compound so the output needs no inf/NaN literal, while their parents still fold).
        self.values: dict[int, Value] = {}

    def _intern(self, node: Node) -> int:
        found = self._ids.get(node)
        if found is not None:
            return found
        i = len(self.nodes)
        self.nodes.append(node)
        self._ids[node] = i
        if isinstance(node, Num | Bool):
            self.values[i] = node.value
        return i

    def num(self, value: float) -> int:
        return self._intern(Num(float(value)))

    def bool(self, value: bool) -> int:
        return self._intern(Bool(bool(value)))

    def add(self, node: Node) -> int:
        """The id of `node`, folded: constant operands are evaluated, trivial logic is simplified."""
        args = children(node)
        if args and all(a in self.values for a in args):
            value = apply(node, [self.values[a] for a in args])
            if isinstance(value, bool):
                return self.bool(value)
            if math.isfinite(value):
                return self.num(value)
            i = self._intern(node)
            self.values[i] = value
            return i
        simpler = self._simplify(node)
        return simpler if simpler is not None else self._intern(node)

    def _simplify(self, node: Node) -> int | None:
        """Rewrites that cannot change a result: every operand is pure and total, so skipping one is safe."""
        val = self.values.get
        match node:
            case Un(op=op, arg=a) if isinstance(inner := self.nodes[a], Un) and inner.op == op:
                return inner.arg  # -(-x) is x bit for bit; !!b is b
            case Logic(op="&&", a=a, b=b):
                for x, y in ((a, b), (b, a)):
                    if val(x) is False:
                        return self.bool(False)
                    if val(x) is True:
                        return y
            case Logic(op="||", a=a, b=b):
                for x, y in ((a, b), (b, a)):
                    if val(x) is True:
                        return self.bool(True)
                    if val(x) is False:
                        return y
            case Cmp(op=op, a=a, b=b) if a == b:
                if op in ("<", ">"):
                    return self.bool(False)  # false for every float, NaN included
                if kind_of(self.nodes[a]) == "bool":
                    return self.bool(op in ("==", "<=", ">="))
            case Cmp(op="==" | "!=" as op, a=a, b=b) if kind_of(self.nodes[a]) == "bool":
                for x, y in ((a, b), (b, a)):
                    if isinstance(val(x), bool):
                        keep = (val(x) is True) == (op == "==")  # b == true, b != false → b
                        return y if keep else self.add(Un("!", y))
        return None

    def kind(self, i: int) -> ScalarKind:
        return kind_of(self.nodes[i])


# ---------------------------------------------------------------------------------------------- IR → scalars
Lowered = int | tuple[int, int]


class _Scalarizer:
    def __init__(self, graph: Graph) -> None:
        self.g = graph
        # fn helpers are inlined by sharing argument objects, so the IR is a DAG: memoize by object identity
        # (IR equality ignores the sign of a zero constant and must not be used here).
        self.memo: dict[int, Lowered] = {}

    def scalar(self, e: ir.Expr) -> int:
        v = self.expr(e)
        assert isinstance(v, int), e
        return v

    def vec(self, e: ir.Expr) -> tuple[int, int]:
        v = self.expr(e)
        assert isinstance(v, tuple), e
        return v

    def expr(self, e: ir.Expr) -> Lowered:
        key = id(e)
        if key not in self.memo:
            self.memo[key] = self._lower(e)
        return self.memo[key]

    def _lower(self, e: ir.Expr) -> Lowered:
        g = self.g
        match e:
            case ir.Const(value=value):
                if isinstance(value, bool):
                    return g.bool(value)
                if isinstance(value, tuple):
                    return (g.num(value[0]), g.num(value[1]))
                return g.num(value)
            case ir.InputRef(name=name, index=index, type=t):
                if t.kind == "vec":
                    return (g.add(In(name, index, 0, "num")), g.add(In(name, index, 1, "num")))
                return g.add(In(name, index, None, "bool" if t.kind == "bool" else "num"))
            case ir.ParamRef(name=name):
                return g.add(Par(name))
            case ir.PredHole():
                raise ProgramError(error("has-holes", "the policy has a predicate hole `??`", e.span))
            case ir.Neg(operand=operand):
                v = self.expr(operand)
                if isinstance(v, tuple):
                    return (g.add(Un("-", v[0])), g.add(Un("-", v[1])))
                return g.add(Un("-", v))
            case ir.Not(operand=operand):
                return g.add(Un("!", self.scalar(operand)))
            case ir.Arith(op=op, left=left, right=right):
                return self._arith(op, self.expr(left), self.expr(right))
            case ir.Pow(base=base, exponent=k):
                return g.add(Call("pow", (self.scalar(base), g.num(prims.exponent_value(k)))))
            case ir.Compare(op=op, left=left, right=right):
                return g.add(Cmp(op, self.scalar(left), self.scalar(right)))
            case ir.Logic(op=op, left=left, right=right):
                return g.add(Logic(op, self.scalar(left), self.scalar(right)))
            case ir.Component(operand=operand, axis=axis):
                return self.vec(operand)[axis]
            case ir.MakeVec(x=x, y=y):
                return (self.scalar(x), self.scalar(y))
            case ir.Prim(name=name, args=args):
                return self._prim(name, args)
            case _:
                assert_never(e)

    def _arith(self, op: Literal["+", "-", "*", "/"], a: Lowered, b: Lowered) -> Lowered:
        g = self.g
        # The interpreter's _arith, component by component.
        if isinstance(a, tuple) and isinstance(b, tuple):
            return (g.add(Bin(op, a[0], b[0])), g.add(Bin(op, a[1], b[1])))
        if isinstance(a, tuple):
            assert isinstance(b, int)
            return (g.add(Bin(op, a[0], b)), g.add(Bin(op, a[1], b)))
        if isinstance(b, tuple):
            return (g.add(Bin(op, a, b[0])), g.add(Bin(op, a, b[1])))
        return g.add(Bin(op, a, b))

    def _prim(self, name: str, args: tuple[ir.Expr, ...]) -> int:
        g = self.g
        # Each formula is the one in idipsc/prims.py, operation for operation.
        match name:
            case "abs":
                return g.add(Call("fabs", (self.scalar(args[0]),)))
            case "sq":
                x = self.scalar(args[0])
                return g.add(Bin("*", x, x))
            case "sqrt" | "sin" | "cos":
                return g.add(Call(name, (self.scalar(args[0]),)))
            case "min" | "max":
                return g.add(Call(name, (self.scalar(args[0]), self.scalar(args[1]))))
            case "norm":
                x, y = self.vec(args[0])
                return g.add(Call("sqrt", (g.add(Bin("+", g.add(Bin("*", x, x)), g.add(Bin("*", y, y)))),)))
            case "dist":
                (ax, ay), (bx, by) = self.vec(args[0]), self.vec(args[1])
                dx, dy = g.add(Bin("-", ax, bx)), g.add(Bin("-", ay, by))
                total = g.add(Bin("+", g.add(Bin("*", dx, dx)), g.add(Bin("*", dy, dy))))
                return g.add(Call("sqrt", (total,)))
            case "dot":
                (ax, ay), (bx, by) = self.vec(args[0]), self.vec(args[1])
                return g.add(Bin("+", g.add(Bin("*", ax, bx)), g.add(Bin("*", ay, by))))
            case "cross":
                (ax, ay), (bx, by) = self.vec(args[0]), self.vec(args[1])
                return g.add(Bin("-", g.add(Bin("*", ax, by)), g.add(Bin("*", ay, bx))))
            case "angle":
                x, y = self.vec(args[0])
                return g.add(Call("atan2", (y, x)))
            case "angle_diff":
                return g.add(Call("wrap", (g.add(Bin("-", self.scalar(args[0]), self.scalar(args[1]))),)))
        raise ValueError(f"no backend lowering for primitive {name!r}")


# ---------------------------------------------------------------------------------------------- blocks
@dataclass(frozen=True, slots=True)
class Let:
    """Compute a shared node once, into a local, before the test that first needs it."""

    node: int


@dataclass(frozen=True, slots=True)
class Guard:
    """`if (cond) return target;`; cond None is an unconditional return (the predicate folded to true)."""

    cond: int | None
    target: str
    line: int


Step = Let | Guard


@dataclass(frozen=True, slots=True)
class Block:
    """The straight-line code for the source actions `actions` (several when their code is the same)."""

    actions: tuple[str, ...]
    steps: tuple[Step, ...]
    shared: frozenset[int]  # nodes computed into locals (used more than once, or cut out of a deep expression)
    split: frozenset[int] = frozenset()  # the nodes cut out of deep expressions


@dataclass(frozen=True)
class Program:
    policy: ir.Policy
    graph: Graph
    blocks: tuple[Block, ...]  # actions without a `to` line that can fire have no block: they always stay

    def used_calls(self) -> set[str]:
        return {n.fn for i in self.reachable() if isinstance(n := self.graph.nodes[i], Call)}

    def reachable(self) -> set[int]:
        seen: set[int] = set()
        stack = [s.cond if isinstance(s, Guard) else s.node for b in self.blocks for s in b.steps]
        while stack:
            i = stack.pop()
            if i is None or i in seen:
                continue
            seen.add(i)
            stack.extend(children(self.graph.nodes[i]))
        return seen


def _is_leaf(node: Node) -> bool:
    return isinstance(node, Num | Bool | In | Par)


def _block(graph: Graph, action: str, rules: Sequence[tuple[int, str, int]],
           share_leaves: bool) -> Block | None:
    tests: list[tuple[int | None, str, int]] = []
    for cond, target, line in rules:
        value = graph.values.get(cond)
        if value is False:
            continue
        tests.append((None if value is True else cond, target, line))
        if value is True:
            break  # later lines out of this action are never reached
    if not tests:
        return None
    # Uses, counting a node's operands only once however often the node itself recurs: those are the
    # references the output will contain once each recurring node is computed into a local.
    uses: dict[int, int] = {}
    for test, _, _ in tests:
        stack = [] if test is None else [test]
        while stack:
            i = stack.pop()
            uses[i] = uses.get(i, 0) + 1
            if uses[i] == 1:
                stack.extend(children(graph.nodes[i]))
    shared = {i for i, n in uses.items() if n > 1 and not isinstance(graph.nodes[i], Num | Bool)
              and (share_leaves or not _is_leaf(graph.nodes[i]))}
    split = _split_deep(graph, [t for t, _, _ in tests if t is not None], shared)
    shared |= split
    steps: list[Step] = []
    defined: set[int] = set()
    for test, target, line in tests:
        if test is not None:
            steps.extend(Let(i) for i in define_order(graph, test, shared, defined))
        steps.append(Guard(test, target, line))
    return Block((action,), tuple(steps), frozenset(shared), frozenset(split))


# Expressions nested deeper than this are cut into locals: Python refuses more than 200 nested parentheses
# and compiles deep expressions recursively; C compilers have nesting limits of their own.
MAX_DEPTH = 48


def _split_deep(graph: Graph, roots: list[int], shared: set[int]) -> set[int]:
    """Nodes to compute into locals so that no printed expression nests deeper than MAX_DEPTH."""
    depth: dict[int, int] = {}
    split: set[int] = set()
    stack = [(r, False) for r in roots]
    while stack:
        i, ready = stack.pop()
        if i in depth:
            continue
        kids = children(graph.nodes[i])
        if not ready:
            stack.append((i, True))
            stack.extend((c, False) for c in kids if c not in depth)
            continue
        d = 1 + max((0 if c in shared or c in split else depth[c] for c in kids), default=0)
        if d > MAX_DEPTH:
            split.add(i)
        depth[i] = d
    return split


def define_order(graph: Graph, root: int, shared: Collection[int], defined: set[int]) -> list[int]:
    """The shared nodes under `root` not yet in `defined`, operands first; adds them to `defined`."""
    out: list[int] = []
    stack: list[tuple[int, bool]] = [(root, False)]
    while stack:
        i, expanded = stack.pop()
        if i in defined:
            continue
        if expanded:
            if i in shared:
                defined.add(i)
                out.append(i)
            continue
        stack.append((i, True))
        stack.extend((c, False) for c in reversed(children(graph.nodes[i])))
    return out


def lower_policy(policy: ir.Policy, *, share_leaves: bool) -> Program:
    """The policy as per-action straight-line blocks over one folded scalar graph.

    `share_leaves`: also compute inputs and params read more than once into locals (worth it in Python,
    where a read is a dict lookup; a C compiler does that itself).
    """
    holes = [p.name for p in policy.params if p.default is None]
    if holes:
        raise ProgramError(error("has-holes", f"the policy has parameter holes ({', '.join(holes)}); "
                                 "fill them with `idipsc synth` first", None))
    if not policy.domain.actions:
        raise ProgramError(error("unknown-action", f"{Path(policy.path).name} declares no actions: there is "
                                 "nothing to emit", None, "declare the actions with `action A, B;`"))
    graph = Graph()
    lower = _Scalarizer(graph)
    rules = [(r.source, lower.scalar(r.pred), r.target, r.line) for r in policy.rules]
    blocks: list[Block] = []
    for action in policy.domain.actions:
        block = _block(graph, action, [(c, t, ln) for s, c, t, ln in rules if s == action], share_leaves)
        if block is None:
            continue
        for k, other in enumerate(blocks):
            if other.steps == block.steps:  # `from A, B { … }`: one piece of code serves both
                blocks[k] = Block((*other.actions, action), other.steps, other.shared, other.split)
                break
        else:
            blocks.append(block)
    return Program(policy, graph, tuple(blocks))


# ------------------------------------------------------------------------------------------- names and text
def mangle_all(names: Iterable[str], reserved: Collection[str], taken: Iterable[str] = ()) -> dict[str, str]:
    """A deterministic, collision-free target name for each source name of one namespace.

    A name that is neither reserved nor starts with `_` keeps its spelling. Others, in order: a leading `_`
    becomes `u_…` (`_Bool` → `u_Bool`; a leading underscore is reserved in C and private in Python), a
    reserved word gets a trailing `_` (`int` → `int_`), and then `_` is appended until the name is free.
    Names that need no change are placed first, so mangling one name never renames another.
    """
    order = list(dict.fromkeys(names))
    used = set(taken)
    out: dict[str, str] = {}
    for name in order:
        if not name.startswith("_") and name not in reserved and name not in used:
            out[name] = name
            used.add(name)
    for name in order:
        if name in out:
            continue
        candidate = "u" + name if name.startswith("_") else name + "_"
        while candidate in reserved or candidate in used:
            candidate += "_"
        out[name] = candidate
        used.add(candidate)
    return {name: out[name] for name in order}  # in the source's order, which struct layouts follow


class Namer:
    """Fresh local names within one scope."""

    def __init__(self, reserved: Iterable[str]) -> None:
        self.used = set(reserved)

    def fresh(self, want: str) -> str:
        name = "u" + want if want.startswith("_") else want
        while name in self.used:
            name += "_"
        self.used.add(name)
        return name


def comment_text(text: str) -> str:
    """Text safe inside a C `/* */` comment, a Python `#` comment and a docstring: printable ASCII, one line,
    without comment delimiters, trigraphs, quotes or backslashes."""
    out = "".join(c if " " <= c <= "~" else "?" for c in text)
    out = out.replace("\\", "/").replace('"', "'")
    for bad, good in (("*/", "* /"), ("/*", "/ *"), ("??", "? ?")):
        while bad in out:
            out = out.replace(bad, good)
    return out


def source_name(policy: ir.Policy) -> str:
    """The source file's name as comments show it (no directories, so output does not depend on them)."""
    return comment_text(Path(policy.path).name)
