"""Python backend: one standard-library module per policy, with an Action enum, Params and a fast step()."""

from __future__ import annotations

import builtins
import inspect
import keyword
import math
import types
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from idipsc import ir, prims
from idipsc.backend.claims import claims_note
from idipsc.backend.common import (
    Bin,
    Block,
    Bool,
    Call,
    Cmp,
    Graph,
    Guard,
    In,
    Logic,
    Namer,
    Num,
    Par,
    Program,
    Un,
    children,
    comment_text,
    define_order,
    lower_policy,
    mangle_all,
    source_name,
)
from idipsc.pipeline import load_policy
from idipsc.recursion import deep_recursion
from idipsc.units import format_dim

# Names a generated module must not rebind: keywords, and `mro`, which an Enum refuses as a member name.
PY_RESERVED = frozenset(keyword.kwlist) | {"mro"}

# Scalar function → (its name in the generated module, the idipsc.prims helper copied in for it, if any).
_CALL_NAMES: dict[str, tuple[str, Callable[..., float] | None]] = {
    "sqrt": ("ieee_sqrt", prims.ieee_sqrt),
    "fabs": ("math.fabs", None),
    "sin": ("ieee_sin", prims.ieee_sin),
    "cos": ("ieee_cos", prims.ieee_cos),
    "atan2": ("math.atan2", None),
    "pow": ("ieee_pow", prims.ieee_pow),
    "min": ("p_min", prims.p_min),
    "max": ("p_max", prims.p_max),
    "wrap": ("wrap_angle", prims.wrap_angle),
}
# Copied in this fixed order, so that the output is deterministic.
_HELPERS = (prims.ieee_div, prims.ieee_sqrt, prims.ieee_pow, prims.ieee_sin, prims.ieee_cos, prims.wrap_angle,
            prims.p_min, prims.p_max)
_GLOBALS = {"enum", "math", "dataclass", "fields", "Mapping", "Action", "Params", "DEFAULT", "INITIAL", "step",
            "TWO_PI", *(h.__name__ for h in _HELPERS)}
_LOCAL_RESERVED = PY_RESERVED | _GLOBALS | set(dir(builtins)) | {"s", "p", "current", "state", "params"}

# Precedence levels of Python's grammar, low to high.
_OR, _AND, _NOT, _CMP, _ADD, _MUL, _UNARY, _ATOM = range(1, 9)


def _float(v: float) -> tuple[str, int]:
    if math.isnan(v):
        return "math.nan", _ATOM
    if math.isinf(v):
        return ("math.inf", _ATOM) if v > 0 else ("-math.inf", _UNARY)
    text = repr(float(v))
    return text, _UNARY if text.startswith("-") else _ATOM


def _local_name(node: object, params: Mapping[str, str], count: int) -> str:
    match node:
        case In(name=name, index=index, axis=axis):
            return name + ("" if index is None else f"_{index}") + ("" if axis is None else "_" + "xy"[axis])
        case Par(name=name):
            return params[name]
    return f"t{count}"


class _Printer:
    """Python source for the expressions of one function, printed in evaluation order."""

    def __init__(self, graph: Graph, params: Mapping[str, str]) -> None:
        self.g = graph
        self.params = params
        self.helpers: set[str] = set()
        self._nonneg: dict[int, bool] = {}
        self.start()

    def start(self) -> None:
        self.names: dict[int, str] = {}  # nodes already held in a local
        self.inline: frozenset[int] = frozenset()  # nodes to assign with `:=` where first evaluated
        self.namer = Namer(_LOCAL_RESERVED)
        self.temps = 0

    def local(self, i: int) -> str:
        node = self.g.nodes[i]
        if not isinstance(node, In | Par):
            self.temps += 1
        name = self.namer.fresh(_local_name(node, self.params, self.temps))
        self.names[i] = name
        return name

    def at(self, i: int, level: int, cond: bool = False, strict: bool = False) -> str:
        text, prec = self.expr(i, cond)
        return f"({text})" if prec < level or (strict and prec == level) else text

    def expr(self, i: int, cond: bool = False) -> tuple[str, int]:
        """`cond`: the value is only tested for truth, so a bool input need not be made a real bool."""
        if i in self.names:
            return self.names[i], _ATOM
        if i in self.inline:
            text = self.node(i, False)[0]
            return f"({self.local(i)} := {text})", _ATOM
        return self.node(i, cond)

    def node(self, i: int, cond: bool) -> tuple[str, int]:
        node = self.g.nodes[i]
        match node:
            case Num(value=v):
                return _float(v)
            case Bool(value=v):
                return ("True" if v else "False"), _ATOM
            case In():
                return self.read(node, cond), _ATOM
            case Par(name=name):
                return f"p.{self.params[name]}", _ATOM
            case Un(op=op, arg=a):
                if op == "!":
                    return f"not {self.at(a, _ATOM, cond=True)}", _NOT
                inner = self.at(a, _UNARY)
                return ("-" + (f"({inner})" if inner.startswith("-") else inner)), _UNARY
            case Bin(op="/", a=a, b=b) if not isinstance(d := self.g.nodes[b], Num) or d.value == 0.0:
                self.helpers.add("ieee_div")
                return f"ieee_div({self.expr(a)[0]}, {self.expr(b)[0]})", _ATOM
            case Bin(op=op, a=a, b=b):  # a `/` here divides by a non-zero constant, which cannot raise
                level = _ADD if op in "+-" else _MUL
                return f"{self.at(a, level)} {op} {self.at(b, level, strict=True)}", level
            case Cmp(op=op, a=a, b=b):
                # Comparisons chain in Python (`a < b == c`), so an operand that is one gets parentheses.
                return f"{self.at(a, _CMP, strict=True)} {op} {self.at(b, _CMP, strict=True)}", _CMP
            case Logic(op=op, a=a, b=b):
                level, word = (_AND, "and") if op == "&&" else (_OR, "or")
                return f"{self.at(a, level, cond)} {word} {self.at(b, level, cond, strict=True)}", level
            case Call(fn="sqrt", args=(a,)) if self.nonneg(a):
                return f"math.sqrt({self.expr(a)[0]})", _ATOM
            case Call(fn=fn, args=args):
                name, helper = _CALL_NAMES[fn]
                if helper is not None:
                    self.helpers.add(name)
                return f"{name}({', '.join(self.expr(x)[0] for x in args)})", _ATOM

    def read(self, node: In, cond: bool) -> str:
        # As the interpreter reads a state: float() or bool() of the element, so that ints, numpy scalars
        # or other truthy values in the dict give exactly the interpreter's answer.
        path = f"s[{node.name!r}]" + "".join(f"[{k}]" for k in (node.index, node.axis) if k is not None)
        if node.kind == "bool":
            return path if cond else f"bool({path})"
        return f"float({path})"

    def nonneg(self, i: int) -> bool:
        """Whether the value is >= 0 or NaN in every state: then math.sqrt cannot raise and equals ieee_sqrt,
        without the extra call (a norm's x*x + y*y is the common case)."""
        if i not in self._nonneg:
            match self.g.nodes[i]:
                case Num(value=v):
                    ok = v >= 0.0
                case Bin(op="*", a=a, b=b):
                    ok = a == b or (self.nonneg(a) and self.nonneg(b))
                case Bin(op="+", a=a, b=b):
                    ok = self.nonneg(a) and self.nonneg(b)
                case Call(fn="sqrt" | "fabs"):
                    ok = True
                case _:
                    ok = False
            self._nonneg[i] = ok
        return self._nonneg[i]


def _reach(g: Graph, root: int | None, shared: frozenset[int]) -> set[int]:
    seen: set[int] = set()
    stack = [] if root is None else [root]
    while stack:
        i = stack.pop()
        if i not in seen:
            seen.add(i)
            stack.extend(children(g.nodes[i]))
    return seen & shared


def _occurrences(g: Graph, root: int, defined: set[int], cands: set[int]) -> dict[int, list[tuple[int, ...]]]:
    """Where each candidate is evaluated in `root`, in evaluation order, as the path of `and`/`or` right
    operands it sits under (a right operand is evaluated only sometimes)."""
    occ: dict[int, list[tuple[int, ...]]] = {}
    seen: set[int] = set()
    guard = 0
    stack: list[tuple[int, tuple[int, ...]]] = [(root, ())]
    while stack:
        i, path = stack.pop()
        if i in defined:
            continue
        if i in cands:
            occ.setdefault(i, []).append(path)
            if i in seen:
                continue  # later occurrences are the local's name
            seen.add(i)
        node = g.nodes[i]
        if isinstance(node, Logic):
            guard += 1
            stack += [(node.b, (*path, guard)), (node.a, path)]
        else:
            stack.extend((c, path) for c in reversed(children(node)))
    return occ


def _schedule(g: Graph, block: Block) -> list[tuple[list[int], Guard, frozenset[int]]]:
    """Per `to` line: the shared values to compute before it, and those to compute inline with `:=`.

    A value goes inline when only this line needs it and it is first evaluated only sometimes (right of an
    `and`/`or`) but before every other use: then a line that short-circuits does no work in vain.
    """
    tests = [s for s in block.steps if isinstance(s, Guard)]
    reach = [_reach(g, t.cond, block.shared) for t in tests]
    later: list[set[int]] = [set() for _ in range(len(tests) + 1)]
    for k in range(len(tests) - 1, -1, -1):
        later[k] = later[k + 1] | reach[k]
    defined: set[int] = set()
    out: list[tuple[list[int], Guard, frozenset[int]]] = []
    for k, t in enumerate(tests):
        lets: list[int] = []
        if t.cond is None:
            out.append((lets, t, frozenset()))
            continue
        # Needed by later lines too, or cut out of a deep expression: computed before this line.
        for i in sorted(((reach[k] & later[k + 1]) | (reach[k] & block.split)) - defined):
            lets += define_order(g, i, block.shared, defined)
        cands = reach[k] - defined
        while True:
            occ = _occurrences(g, t.cond, defined, cands)
            cands = {i for i in cands if len(occ.get(i, ())) > 1}
            bad = sorted(i for i in cands if not occ[i][0] or any(p[:len(occ[i][0])] != occ[i][0]
                                                                  for p in occ[i][1:]))
            if not bad:
                break
            for i in bad:  # needed on every path, or not first where it is first needed: compute it before
                lets += define_order(g, i, block.shared, defined)
            cands -= defined
        out.append((lets, t, frozenset(cands)))
    return out


def _branch(prog: Program, printer: _Printer, block: Block, action: str) -> list[str]:
    """`step`'s code for one current action: its `to` lines in order, each shared value computed once."""
    src = source_name(prog.policy)
    lines = [f"    if current == {action!r}:"]
    printer.start()
    for lets, test, inline in _schedule(prog.graph, block):
        printer.inline = frozenset()
        for i in lets:
            text = printer.expr(i)[0]
            lines.append(f"        {printer.local(i)} = {text}")
        lines.append(f"        # {src}:{test.line}: to {test.target}")
        if test.cond is None:
            lines.append(f"        return _to_{test.target}")
            return lines
        printer.inline = inline
        lines += [f"        if {printer.expr(test.cond, cond=True)[0]}:", f"            return _to_{test.target}"]
    return [*lines, f"        return _to_{action}"]


def emit_python(policy: ir.Policy, *, name: str) -> str:
    """The policy as one Python module that needs only the standard library."""
    with deep_recursion():
        prog = lower_policy(policy, share_leaves=True)
        params = mangle_all([p.name for p in policy.params], PY_RESERVED)
        printer = _Printer(prog.graph, params)
        block_of = {a: b for b in prog.blocks for a in b.actions}
        # One function with a branch per current action: a second call per decision would cost more than
        # the string comparisons. A block serving several actions is repeated: staying returns the action.
        branches: list[str] = []
        for action in policy.domain.actions:
            block = block_of.get(action)
            branches += ([f"    if current == {action!r}:", f"        return _to_{action}  # no `to` line leaves it"]
                         if block is None else _branch(prog, printer, block, action))
        return "\n".join(_module(policy, name, params, printer.helpers, branches)) + "\n"


def _module(policy: ir.Policy, name: str, params: Mapping[str, str], helpers: set[str],
            branches: list[str]) -> list[str]:
    actions = policy.domain.actions
    members = mangle_all(actions, PY_RESERVED)
    label = comment_text(name)
    out = [
        f"# {label}.py: generated by idipsc from {source_name(policy)}; do not edit (regenerate it with",
        "# `idipsc emit --target python`). Needs only the Python standard library.",
        "# ruff: noqa",
        f'"""The action selection policy {label} (domain {comment_text(policy.domain.name)}).',
        "",
        "step(current, state, params=DEFAULT) gives the next Action: the first `to` line out of `current`",
        "whose predicate holds, else `current`. `state` maps each input name to a number, [x, y], a bool,",
        "or a list of those for an array input, in SI base units.",
        *(["", *claims_note(policy)] if claims_note(policy) else []),
        '"""',
        "",
        "import enum",
        "import math",
        "from collections.abc import Mapping",
        "from dataclasses import dataclass, fields",
        "",
    ]
    if "wrap_angle" in helpers:
        out += ["TWO_PI = 2.0 * math.pi", ""]
    for helper in _HELPERS:
        if helper.__name__ in helpers:  # copied from idipsc/prims.py, so that there is one definition
            out += ["", inspect.getsource(helper).rstrip(), ""]
    out += ["", "class Action(str, enum.Enum):",
            '    """The actions in declaration order; the first is the initial action."""', ""]
    out += [f"    {members[a]} = {a!r}" for a in actions]
    out += ["", "", "@dataclass(frozen=True, slots=True)", "class Params:",
            '    """The tunable parameters, in SI units, with their defaults."""', ""]
    for p in policy.params:
        assert p.default is not None
        unit = comment_text(format_dim(p.dim))
        out.append(f"    {params[p.name]}: float = {_float(p.default)[0]}  # {unit}")
    if policy.params:
        out += ["",
                "    def __post_init__(self) -> None:",
                "        # As the interpreter reads params: Params(near=2) computes as near=2.0 would.",
                "        for f in fields(self):",
                "            object.__setattr__(self, f.name, float(getattr(self, f.name)))"]
    else:
        out.append("    pass")
    out += ["", "", "DEFAULT = Params()", f"INITIAL = Action.{members[actions[0]]}", ""]
    out += [f"_to_{a} = Action.{members[a]}" for a in actions]
    out += ["", "",
            "def step(current: Action | str, state: Mapping[str, object],",
            "         params: Params = DEFAULT) -> Action:",
            '    """The next action after `current` (an Action, or its name) in `state`."""',
            "    s, p = state, params",
            *branches,
            '    raise ValueError(f"unknown action {current!r}")']
    return out


def load_module(source: str, name: str) -> types.ModuleType:
    """Execute emitted Python as a fresh module (not entered in sys.modules)."""
    module = types.ModuleType(name)
    module.__file__ = f"<idipsc emitted {name}>"
    # dont_inherit: this module's `from __future__ import annotations` must not leak into the emitted code.
    exec(compile(source, module.__file__, "exec", dont_inherit=True), module.__dict__)
    return module


class EmittedPolicy:
    """`step(current_name, state) -> next_name` of an .asp policy as its emitted Python source (default
    params). Picklable: the source travels and the module is built on first use in the process that runs
    it, so a worker process or another machine needs neither the .asp file nor the files it `use`s."""

    def __init__(self, source: str, name: str) -> None:
        self.source, self.name = source, name
        self._step: Callable[..., Any] | None = None

    def __call__(self, current: str, state: Mapping[str, object]) -> str:
        if self._step is None:
            self._step = load_module(self.source, self.name).step
        return str(self._step(current, state).value)

    def __getstate__(self) -> tuple[str, str]:
        return self.source, self.name

    def __setstate__(self, state: tuple[str, str]) -> None:
        self.source, self.name = state
        self._step = None


def step_function_from_file(path: str | Path) -> EmittedPolicy:
    """Compile an .asp file to Python and return `step(current_name, state) -> next_name` (default params)."""
    policy, _ = load_policy(path)
    return EmittedPolicy(emit_python(policy, name=Path(path).stem), Path(path).stem)
