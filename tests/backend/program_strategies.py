"""Hypothesis strategies: well-dimensioned .asp program text over random small domains, and states for it."""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, TypeVar

from hypothesis import strategies as st

from idipsc import ir
from idipsc.domain import Domain, InputSpec

Dim = tuple[int, int, int]  # exponents of m, s and rad
ONE: Dim = (0, 0, 0)
RAD: Dim = (0, 0, 1)
BASE_DIMS: tuple[Dim, ...] = (ONE, (1, 0, 0), (0, 1, 0), (1, -1, 0), RAD)
# Literal units other than the SI one, for dimensions that are one base unit.
ALT_UNITS: dict[Dim, tuple[str, ...]] = {(1, 0, 0): ("cm", "mm", "km"), (0, 1, 0): ("ms", "min"),
                                         RAD: ("deg",)}
# Literal texts; the last ones are only written in SI units (1e308 km would not be a double).
SMALL_LITERALS = ("0", "0.0", "1", "2.5", "0.5", "3", "100", "1e-5", "7.25", "0.1", "1e-300")
BIG_LITERALS = ("1e300", "1e308")

# Identifiers that collide with C or C++ keywords and macros, Python keywords and builtins, names the
# generated code uses itself, or that start with underscores; all are plain identifiers in .asp.
NAME_POOL = (
    "int", "default", "NULL", "class", "None", "lambda", "_Bool", "__x", "_y", "step", "p", "s", "t1",
    "current", "float", "Action", "math", "x_t", "errno", "M_PI", "int_", "u_Bool", "def", "mro", "value",
    "name", "linux", "switch", "return", "if", "while", "not", "and", "True", "pass", "self", "ieee_div",
    "TWO_PI", "DEFAULT", "Params", "INITIAL", "state", "params", "x", "y", "a", "b", "NAN", "isnan",
)


def unit_text(d: Dim) -> str:
    """The SI unit of a dimension as .asp writes it after a number (`m*s^-1`); "" when dimensionless."""
    parts = [sym if k == 1 else f"{sym}^{k}" for sym, k in zip(("m", "s", "rad"), d, strict=True) if k]
    return "*".join(parts)


def _add(a: Dim, b: Dim) -> Dim:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _sub(a: Dim, b: Dim) -> Dim:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _scale(a: Dim, k: int) -> Dim:
    return (a[0] * k, a[1] * k, a[2] * k)


def _type_text(kind: str, d: Dim) -> str:
    if kind == "bool":
        return "bool"
    unit = unit_text(d)
    return f"{kind}[{unit}]" if unit else kind


def _paren(text: str) -> str:
    return text if text.replace("_", "a").replace(".", "a").isalnum() else f"({text})"


_Fn = tuple[str, list[tuple[str, str, Dim]], tuple[str, Dim]]  # name, parameters, result type


T = TypeVar("T")


class Chooser(Protocol):
    """Where the generator's choices come from: hypothesis draws (shrinkable), or a seeded random."""

    def choice(self, options: Sequence[T]) -> T: ...

    def integer(self, lo: int, hi: int) -> int: ...


@dataclass
class DrawChooser:
    draw: st.DrawFn

    def choice(self, options: Sequence[T]) -> T:
        return self.draw(st.sampled_from(options))

    def integer(self, lo: int, hi: int) -> int:
        return self.draw(st.integers(lo, hi))


@dataclass
class RandomChooser:
    rng: random.Random

    def choice(self, options: Sequence[T]) -> T:
        return self.rng.choice(options)

    def integer(self, lo: int, hi: int) -> int:
        return self.rng.randint(lo, hi)


@dataclass
class _Gen:
    c: Chooser
    names: list[str]
    inputs: list[tuple[str, str, Dim, int | None]] = field(default_factory=list)
    params: list[tuple[str, Dim, str]] = field(default_factory=list)  # name, dim, default text
    fns: list[_Fn] = field(default_factory=list)
    env: list[tuple[str, str, Dim]] = field(default_factory=list)  # a fn body's own parameters

    def name(self) -> str:
        return self.names.pop() if self.names else f"n{self.c.integer(0, 10**6)}"

    def pick(self, options: list[str]) -> str:
        return self.c.choice(options)

    def chance(self, p: float) -> bool:
        # Not st.floats(0, 1) < p: hypothesis favours 0.0 and 1.0 there, which would skew every choice.
        return self.c.integer(0, 99) < round(p * 100)

    # ----------------------------------------------------------------------------------- leaves
    def refs(self, kind: str, d: Dim) -> list[str]:
        out = [n for n, k, dd in self.env if k == kind and dd == d]
        for n, k, dd, size in self.inputs:
            if k == kind and (dd == d or kind == "bool"):
                out += [n] if size is None else [f"{n}[{i}]" for i in range(size)]
        return out

    def literal(self, d: Dim) -> str:
        text = self.pick([*SMALL_LITERALS, *BIG_LITERALS])
        unit = unit_text(d)
        if d in ALT_UNITS and text in SMALL_LITERALS and self.chance(0.3):
            unit = self.pick(list(ALT_UNITS[d]))
        sign = "-" if self.chance(0.3) else ""
        return f"{sign}{text} {unit}".strip() if unit else f"{sign}{text}"

    def param(self, d: Dim) -> str:
        known = [n for n, dd, _ in self.params if dd == d]
        if known and self.chance(0.8):
            return self.pick(known)
        name = self.name()
        self.params.append((name, d, self.literal(d)))
        return name

    def leaf_num(self, d: Dim) -> str:
        options: list[Callable[[], str]] = [lambda: self.literal(d), lambda: self.param(d)]
        nums, vecs = self.refs("num", d), self.refs("vec", d)
        if nums:
            options += [lambda: self.pick(nums)] * 3
        if vecs:
            options += [lambda: f"{self.pick(vecs)}.{self.pick(['x', 'y'])}"] * 2
        return self.c.choice(options)()

    def leaf_vec(self, d: Dim) -> str:
        vecs = self.refs("vec", d)
        if vecs and self.chance(0.8):
            return self.pick(vecs)
        return f"vec({self.leaf_num(d)}, {self.leaf_num(d)})"

    # ----------------------------------------------------------------------------------- expressions
    def num(self, d: Dim, depth: int) -> str:
        if depth <= 0 or self.chance(0.25):
            return self.leaf_num(d)
        n = depth - 1
        d1 = self.c.choice(BASE_DIMS)
        ops: list[Callable[[], str]] = [
            lambda: f"{_paren(self.num(d, n))} + {_paren(self.num(d, n))}",
            lambda: f"{_paren(self.num(d, n))} - {_paren(self.num(d, n))}",
            lambda: f"-{_paren(self.num(d, n))}",
            lambda: f"({self.num(d, n)})",
            lambda: f"{_paren(self.num(d1, n))} * {_paren(self.num(_sub(d, d1), n))}",
            lambda: f"{_paren(self.num(_add(d, d1), n))} / {_paren(self.num(d1, n))}",
            lambda: f"{_paren(self.num(_scale(d, 2), n))} ^ (1/2)",
            lambda: f"{_paren(self.num(_scale(d, -1), n))} ^ -1",
            lambda: f"abs({self.num(d, n)})",
            lambda: f"{self.pick(['min', 'max'])}({self.num(d, n)}, {self.num(d, n)})",
            lambda: f"sqrt({self.num(_scale(d, 2), n)})",
            lambda: f"norm({self.vec(d, n)})",
            lambda: f"dist({self.vec(d, n)}, {self.vec(d, n)})",
            lambda: f"{self.pick(['dot', 'cross'])}({self.vec(d1, n)}, {self.vec(_sub(d, d1), n)})",
            lambda: f"{_paren(self.vec(d, n))}.{self.pick(['x', 'y'])}",
        ]
        if all(k % 2 == 0 for k in d):
            half = (d[0] // 2, d[1] // 2, d[2] // 2)
            ops += [lambda: f"sq({self.num(half, n)})", lambda: f"{_paren(self.num(half, n))} ^ 2"]
        # The primitives of these two dimensions are listed thrice, so that they are not drowned out.
        if d == ONE:
            ops += [lambda: f"{_paren(self.num(ONE, n))} ^ {self.pick(['3', '-2', '0.5', '(-1/3)', '0'])}",
                    lambda: f"{self.pick(['sin', 'cos'])}({self.num(self.pick_dim([ONE, RAD]), n)})"] * 3
        if d == RAD:
            ops += [lambda: f"angle({self.vec(d1, n)})",
                    lambda: f"angle_diff({self.num(RAD, n)}, {self.num(RAD, n)})"] * 3
        ops += [self._caller(f, n) for f in self.fns if f[2] == ("num", d)]
        return self.c.choice(ops)()

    def pick_dim(self, dims: list[Dim]) -> Dim:
        return self.c.choice(dims)

    def vec(self, d: Dim, depth: int) -> str:
        if depth <= 0 or self.chance(0.3):
            return self.leaf_vec(d)
        n = depth - 1
        d1 = self.c.choice(BASE_DIMS)
        ops: list[Callable[[], str]] = [
            lambda: f"{_paren(self.vec(d, n))} + {_paren(self.vec(d, n))}",
            lambda: f"{_paren(self.vec(d, n))} - {_paren(self.vec(d, n))}",
            lambda: f"-{_paren(self.vec(d, n))}",
            lambda: f"{_paren(self.num(d1, n))} * {_paren(self.vec(_sub(d, d1), n))}",
            lambda: f"{_paren(self.vec(_sub(d, d1), n))} * {_paren(self.num(d1, n))}",
            lambda: f"{_paren(self.vec(_add(d, d1), n))} / {_paren(self.num(d1, n))}",
            lambda: f"vec({self.num(d, n)}, {self.num(d, n)})",
        ]
        ops += [self._caller(f, n) for f in self.fns if f[2] == ("vec", d)]
        return self.c.choice(ops)()

    def boolean(self, depth: int) -> str:
        bools = self.refs("bool", ONE)
        n = depth - 1
        if depth <= 0 or self.chance(0.2):
            if bools and self.chance(0.5):
                return ("!" if self.chance(0.3) else "") + self.pick(bools)
            if self.chance(0.05):
                return self.pick(["true", "false"])
            return self.compare(0)
        ops: list[Callable[[], str]] = [
            lambda: self.compare(n),
            lambda: self.compare(n),
            lambda: f"{_paren(self.boolean(n))} && {_paren(self.boolean(n))}",
            lambda: f"{_paren(self.boolean(n))} || {_paren(self.boolean(n))}",
            lambda: f"!{_paren(self.boolean(n))}",
            lambda: f"({self.boolean(n)}) {self.pick(['==', '!='])} ({self.boolean(n)})",
        ]
        ops += [self._caller(f, n) for f in self.fns if f[2][0] == "bool"]
        return self.c.choice(ops)()

    def compare(self, depth: int) -> str:
        dims = list(dict.fromkeys([*BASE_DIMS, *(dd for _, k, dd, _ in self.inputs if k != "bool")]))
        d = self.pick_dim(dims)
        op = self.pick(["<", "<=", ">", ">=", "==", "!="])
        return f"{self.num(d, depth)} {op} {self.num(d, depth)}"

    def _caller(self, fn: _Fn, depth: int) -> Callable[[], str]:
        return lambda: self.call(fn, depth)

    def call(self, fn: _Fn, depth: int) -> str:
        return f"{fn[0]}({', '.join(self.of(k, d, depth) for _, k, d in fn[1])})"

    def of(self, kind: str, d: Dim, depth: int) -> str:
        if kind == "bool":
            return self.boolean(depth)
        return self.num(d, depth) if kind == "num" else self.vec(d, depth)

    def fn_decl(self) -> str:
        params = [(self.name(), self.pick(["num", "vec", "bool"]), self.pick_dim(list(BASE_DIMS)))
                  for _ in range(self.c.integer(1, 2))]
        params = [(n, k, ONE if k == "bool" else d) for n, k, d in params]
        kind = self.pick(["num", "vec", "bool"])
        ret = (kind, ONE if kind == "bool" else self.pick_dim(list(BASE_DIMS)))
        self.env = params
        body = self.of(kind, ret[1], 2)
        self.env = []
        name = self.name()
        self.fns.append((name, params, ret))
        sig = ", ".join(f"{n}: {_type_text(k, d)}" for n, k, d in params)
        return f"fn {name}({sig}) -> {_type_text(*ret)} = {body};"


@st.composite
def programs(draw: st.DrawFn) -> str:
    """The text of a random, well-dimensioned program that declares its own domain.

    Half are driven by hypothesis draws (they shrink well), half by a random seed it draws (hypothesis
    favours small choices, so those reach the deeper and rarer constructs more evenly)."""
    if draw(st.booleans()):
        rng = random.Random(draw(st.integers(0, 2**32 - 1)))
        return program_text(RandomChooser(rng), rng.sample(NAME_POOL, len(NAME_POOL)))
    return program_text(DrawChooser(draw), list(draw(st.permutations(NAME_POOL))))


def program_text(c: Chooser, names: list[str]) -> str:
    gen = _Gen(c, names)
    actions = [gen.name() for _ in range(c.integer(2, 4))]
    for _ in range(c.integer(1, 6)):
        kind = gen.pick(["num", "num", "vec", "vec", "bool"])
        d = ONE if kind == "bool" else gen.pick_dim(list(BASE_DIMS))
        gen.inputs.append((gen.name(), kind, d, c.choice([None, None, 1, 2, 3])))
    for _ in range(c.integer(0, 2)):
        gen.param(gen.pick_dim(list(BASE_DIMS)))
    fns = [gen.fn_decl() for _ in range(c.integer(0, 2))]
    blocks = []
    for _ in range(c.integer(1, 4)):
        first = c.choice(actions)
        second = c.choice([None, *actions])
        sources = [first] if second in (None, first) else [first, second]
        rules = [f"    to {gen.pick(actions)} when {gen.boolean(c.integer(0, 3))};"
                 for _ in range(c.integer(1, 3))]
        blocks.append("from " + ", ".join(sources) + " {\n" + "\n".join(rules) + "\n}")
    lines = ["// generated by tests/backend/program_strategies.py", f"action {', '.join(actions)};"]
    for n, k, d, size in gen.inputs:
        lines.append(f"input {n}{'' if size is None else f'[{size}]'}: {_type_text(k, d)};")
    lines += [f"param {n}: {unit_text(d) or '1'} = {default};" for n, d, default in gen.params]
    return "\n".join([*lines, *fns, *blocks]) + "\n"


# ------------------------------------------------------------------------------------------------- states
SPECIAL_FLOATS = (0.0, -0.0, 1.0, -1.0, 100.0, 1e300, -1e300, 1e-300, -1e-300, 5e-324, 1e308, -1e308,
                  math.inf, -math.inf, math.nan)


def constants(policy: ir.Policy) -> list[float]:
    """Every number in the program (after folding by the front end) and every param default: state values
    equal to these make comparisons land exactly on their thresholds."""
    out = {p.default for p in policy.params if p.default is not None}
    stack: list[ir.Expr] = [r.pred for r in policy.rules]
    while stack:
        e = stack.pop()
        if isinstance(e, ir.Const):
            values = e.value if isinstance(e.value, tuple) else (e.value,)
            out.update(float(v) for v in values if not isinstance(v, bool))
        for name in ("operand", "left", "right", "base", "x", "y"):
            child = getattr(e, name, None)
            if child is not None:
                stack.append(child)
        stack.extend(getattr(e, "args", ()))
    return sorted(out, key=lambda v: (math.copysign(1.0, v), abs(v)))


def numbers(consts: list[float]) -> st.SearchStrategy[float]:
    near = [c for c in consts if math.isfinite(c)]
    near += [-c for c in near] + [math.nextafter(c, math.inf) for c in near]
    return st.one_of(
        st.sampled_from(SPECIAL_FLOATS),
        st.sampled_from(near) if near else st.just(2.0),
        st.floats(-10.0, 10.0),
        st.integers(-3, 3).map(float),
        st.floats(allow_nan=True, allow_infinity=True),
    )


def _value(spec: InputSpec, num: st.SearchStrategy[float], consts: list[float]) -> st.SearchStrategy[Any]:
    if spec.kind == "bool":
        one: st.SearchStrategy[Any] = st.booleans()
    elif spec.kind == "num":
        one = num
    else:
        finite = [c for c in consts if math.isfinite(c)]
        on_axis = [[c, 0.0] for c in finite] + [[0.0, c] for c in finite]
        one = st.one_of(st.lists(num, min_size=2, max_size=2), st.sampled_from([[0.0, 0.0], [-0.0, 0.0],
                                                                                 [0.0, -0.0], [-0.0, -0.0]]),
                        st.sampled_from(on_axis) if on_axis else st.just([1.0, 0.0]))
    return one if spec.size is None else st.lists(one, min_size=spec.size, max_size=spec.size)


def states(domain: Domain, consts: list[float]) -> st.SearchStrategy[dict[str, Any]]:
    """A state dict (DEMOS.md shape) for the domain, favouring zeros, extremes and the program's constants."""
    num = numbers(consts)
    return st.fixed_dictionaries({s.name: _value(s, num, consts) for s in domain.inputs})


def param_values(policy: ir.Policy, consts: list[float]) -> st.SearchStrategy[Mapping[str, float]]:
    num = numbers(consts)
    return st.fixed_dictionaries({p.name: num for p in policy.params})
