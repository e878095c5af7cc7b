"""C99 backend: NAME.h (the interface) and NAME.c (the step function), self-contained, no heap, no state."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping

from idipsc import ir
from idipsc.backend.claims import claims_note
from idipsc.backend.common import (
    Bin,
    Bool,
    Call,
    Cmp,
    Graph,
    Guard,
    In,
    Let,
    Logic,
    Namer,
    Num,
    Par,
    Program,
    Step,
    Un,
    comment_text,
    lower_policy,
    mangle_all,
    source_name,
)
from idipsc.domain import InputSpec
from idipsc.recursion import deep_recursion
from idipsc.units import format_dim


# Keywords of C89 to C23 and of C++ (robot code often includes the header from C++), the macros of the
# headers the output includes or that robot code commonly includes, and macros GCC predefines in GNU modes.
# A struct field, param or action with one of these names is renamed (see common.mangle_all).
def _words(text: str) -> frozenset[str]:
    return frozenset(text.split())


C_RESERVED = _words("""
    auto break case char const continue default do double else enum extern float for goto if inline int
    long register restrict return short signed sizeof static struct switch typedef union unsigned void
    volatile while
    alignas alignof bool constexpr false nullptr static_assert thread_local true typeof typeof_unqual
    and and_eq asm bitand bitor catch char8_t char16_t char32_t class compl concept consteval constinit
    const_cast co_await co_return co_yield decltype delete dynamic_cast explicit export friend mutable
    namespace new noexcept not not_eq operator or or_eq private protected public reinterpret_cast requires
    static_cast template this throw try typeid typename using virtual wchar_t xor xor_eq
    NULL EOF errno assert offsetof stdin stdout stderr complex imaginary noreturn
    HUGE_VAL HUGE_VALF HUGE_VALL INFINITY NAN FP_INFINITE FP_NAN FP_NORMAL FP_SUBNORMAL FP_ZERO FP_FAST_FMA
    FP_FAST_FMAF FP_FAST_FMAL FP_ILOGB0 FP_ILOGBNAN MATH_ERRNO MATH_ERREXCEPT math_errhandling fpclassify
    isfinite isinf isnan isnormal signbit isgreater isgreaterequal isless islessequal islessgreater
    isunordered M_E M_LOG2E M_LOG10E M_LN2 M_LN10 M_PI M_PI_2 M_PI_4 M_1_PI M_2_PI M_2_SQRTPI M_SQRT2
    M_SQRT1_2 linux unix i386
""")

_TWO_PI = repr(2.0 * math.pi)  # prims.TWO_PI; repr gives the shortest text that reads back as the same double

# libm functions, and the static helpers that give min, max, ^ and angle wrapping the interpreter's meaning.
_LIBM = {"sqrt": "sqrt", "fabs": "fabs", "sin": "sin", "cos": "cos", "atan2": "atan2"}
_HELPER_TEXT = {
    "min": ["/* min as the interpreter defines it: a when a <= b, else b (so min(NaN, b) is b). */",
            "static double {name}(double a, double b)", "{{", "    return a <= b ? a : b;", "}}"],
    "max": ["/* max as the interpreter defines it: a when a >= b, else b. */",
            "static double {name}(double a, double b)", "{{", "    return a >= b ? a : b;", "}}"],
    "pow": ["/* x ^ k through libm's pow, as the interpreter computes it. The exponent passes through a",
            "   volatile so that the compiler cannot rewrite pow(x, 2.0) as x * x or pow(x, -1.0) as",
            "   1.0 / x: those round differently from pow in about one case in a thousand. */",
            "static double {name}(double x, double k)", "{{", "    volatile double k_ = k;",
            "    return pow(x, k_);", "}}"],
    "wrap": ["/* d wrapped to (-pi, pi] as d - 2 pi ceil((d - pi) / 2 pi). The + 0.0 turns ceil's -0.0",
             "   into +0.0 as Python's integer-valued math.ceil does, so that angle_diff(-0.0, 0.0) is +0.0",
             "   in both; a non-finite d gives NaN here as in the interpreter. */",
             "static double {name}(double d)", "{{",
             f"    return d - {_TWO_PI} * (ceil((d - {math.pi!r}) / {_TWO_PI}) + 0.0);", "}}"],
}

# C99 (5.2.4.1) promises only that a compiler translates a program with one object of 65,535 bytes: a
# larger NAME_state_t (`input x[10000]: vec[m];` is 160,000 bytes) may be refused by a compiler (gcc draws
# its line at PTRDIFF_MAX, small-target compilers far lower), or overflow the small stack of the robot
# controller that holds it as a local. So the output's structs stay within the promise.
C_OBJECT_LIMIT = 65_535


class CLimitError(ValueError):
    """The policy would need a C struct larger than C_OBJECT_LIMIT; `kind` and `name` say which
    declaration makes it so (an "input" or a "param")."""

    def __init__(self, kind: str, name: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind
        self.name = name


# Precedence levels of C, low to high.
_OR, _AND, _EQ, _REL, _ADD, _MUL, _UNARY, _ATOM = range(1, 9)


def c_identifier(name: str) -> str | None:
    """Why `name` cannot prefix the C output's identifiers, or None if it can."""
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name):
        return "it must be a C identifier that starts with a letter"
    return None


def _float(v: float) -> tuple[str, int]:
    if math.isnan(v):
        return "NAN", _ATOM
    if math.isinf(v):
        return ("HUGE_VAL", _ATOM) if v > 0 else ("-HUGE_VAL", _UNARY)
    text = repr(float(v))  # the shortest text that reads back as the same double
    return text, _UNARY if text.startswith("-") else _ATOM


class _Names:
    """Every identifier of one output, decided once, so header and source agree."""

    def __init__(self, policy: ir.Policy, name: str) -> None:
        self.prefix = name
        taken = {f"{name}_{s}" for s in ("action_t", "state_t", "params_t", "default_params", "action_name",
                                         "step")}
        actions = policy.domain.actions
        self.actions = dict(zip(actions, _scoped([f"{name}_{a}" for a in actions], taken), strict=True))
        taken |= set(self.actions.values())
        helpers = _scoped([f"{name}_{h}_" for h in ("min", "max", "pow", "wrap_angle")], taken)
        self.helpers = dict(zip(("min", "max", "pow", "wrap"), helpers, strict=True))
        taken |= set(helpers)
        self.guard = _scoped([name.upper() + "_H"], taken)[0]
        self.fields = mangle_all([s.name for s in policy.domain.inputs], C_RESERVED)
        self.params = mangle_all([p.name for p in policy.params], C_RESERVED)
        self.file_scope = taken | {self.guard}


def _scoped(names: list[str], taken: set[str]) -> list[str]:
    out: list[str] = []
    for n in names:
        while n in taken or n in C_RESERVED or n in out:
            n += "_"
        out.append(n)
    return out


class _Printer:
    def __init__(self, graph: Graph, names: _Names) -> None:
        self.g = graph
        self.n = names
        self.locals: dict[int, str] = {}

    def at(self, i: int, level: int, strict: bool = False) -> str:
        text, prec = self.expr(i)
        return f"({text})" if prec < level or (strict and prec == level) else text

    def operand(self, i: int, level: int, right: bool) -> str:
        text, prec = self.expr(i)
        # The tree's own grouping, and `&&` inside `||` in parentheses too, as -Wparentheses asks.
        paren = prec < level or (right and prec == level) or (level == _OR and prec == _AND)
        return f"({text})" if paren else text

    def expr(self, i: int) -> tuple[str, int]:
        if i in self.locals:
            return self.locals[i], _ATOM
        node = self.g.nodes[i]
        match node:
            case Num(value=v):
                return _float(v)
            case Bool(value=v):
                return ("true" if v else "false"), _ATOM
            case In(name=name, index=index, axis=axis):
                subscripts = "".join(f"[{k}]" for k in (index, axis) if k is not None)
                return f"s->{self.n.fields[name]}{subscripts}", _ATOM
            case Par(name=name):
                return f"p->{self.n.params[name]}", _ATOM
            case Un(op=op, arg=a):
                text = self.at(a, _ATOM if op == "!" else _UNARY)
                return op + (f"({text})" if text.startswith("-") else text), _UNARY  # never `--x`
            case Bin(op=op, a=a, b=b):
                level = _ADD if op in "+-" else _MUL
                return f"{self.at(a, level)} {op} {self.at(b, level, strict=True)}", level
            case Cmp(op=op, a=a, b=b):
                # A bool operand that is not a single name gets parentheses: `a < b == c` and `!a == b` are
                # what -Wparentheses and -Wlogical-not-parentheses warn about.
                side = _ATOM if self.g.kind(a) == "bool" else _ADD
                return f"{self.at(a, side)} {op} {self.at(b, side)}", _EQ if op in ("==", "!=") else _REL
            case Logic(op=op, a=a, b=b):
                level = _AND if op == "&&" else _OR
                return f"{self.operand(a, level, False)} {op} {self.operand(b, level, True)}", level
            case Call(fn=fn, args=args):
                name = _LIBM.get(fn) or self.n.helpers[fn]
                return f"{name}({', '.join(self.expr(x)[0] for x in args)})", _ATOM


def _field(spec: InputSpec, field: str) -> str:
    ctype = "bool" if spec.kind == "bool" else "double"
    dims = ("" if spec.size is None else f"[{spec.size}]") + ("[2]" if spec.kind == "vec" else "")
    return f"{ctype} {field}{dims};"


def _unit(spec: InputSpec) -> str:
    return "bool" if spec.kind == "bool" else f"{spec.kind}[{format_dim(spec.dim)}]"


def _aligned(rows: list[tuple[str, str]], indent: str = "    ") -> list[str]:
    width = max((len(code) for code, _ in rows), default=0)
    return [f"{indent}{code.ljust(width)}  /* {comment} */" for code, comment in rows]


def _struct_sizes(policy: ir.Policy, name: str) -> None:
    """Raise CLimitError at the first input (or param) that makes its struct larger than C_OBJECT_LIMIT,
    counting each field at its alignment (bool 1 byte, as every ABI idipsc targets has it; double 8)."""
    size = 0
    for spec in policy.domain.inputs:
        width = 1 if spec.kind == "bool" else 8
        size = -(-size // width) * width + width * (spec.size or 1) * (2 if spec.kind == "vec" else 1)
        if size > C_OBJECT_LIMIT:
            raise CLimitError("input", spec.name, f"with input {spec.name!r} the C struct {name}_state_t would "
                              f"be {size} bytes; C guarantees objects of {C_OBJECT_LIMIT} bytes")
    for k, q in enumerate(policy.params, start=1):
        if 8 * k > C_OBJECT_LIMIT:
            raise CLimitError("param", q.name, f"with param {q.name!r} the C struct {name}_params_t would be "
                              f"{8 * k} bytes; C guarantees objects of {C_OBJECT_LIMIT} bytes")


def emit_c(policy: ir.Policy, *, name: str) -> tuple[str, str]:
    """The policy as C99: (NAME.h, NAME.c). Raises CLimitError for a policy whose structs would be larger
    than C compilers promise to take."""
    problem = c_identifier(name)
    if problem is not None:
        raise ValueError(f"cannot name the C output {name!r}: {problem}")
    _struct_sizes(policy, name)
    with deep_recursion():
        prog = lower_policy(policy, share_leaves=False)
        names = _Names(policy, name)
        return _header(policy, names), _source(prog, names)


def _header(policy: ir.Policy, n: _Names) -> str:
    p = n.prefix
    src = source_name(policy)
    actions = policy.domain.actions
    out = [
        f"/* {p}.h: generated by idipsc from {src}; do not edit (regenerate it with",
        " * `idipsc emit --target c`). The action selection policy"
        f" {p} (domain {comment_text(policy.domain.name)}).",
        " *",
        " * All values are in SI base units. Build as C99 without -ffast-math, with -ffp-contract=off",
        " * where the target has fused multiply-add, and with SSE2 rather than x87 arithmetic on 32-bit",
        " * x86: then the policy chooses exactly the actions idipsc's interpreter chooses (sin, cos, atan2",
        " * and ^ call libm: agreement to the last bit needs the libm the interpreter uses).",
        f" * No heap, no state: {p}_step is a pure function of its arguments.",
        " *",
        " * A name that is a C or C++ keyword or a standard macro gets a trailing _, and one that starts",
        " * with _ gets a u before it (`int` -> `int_`, `_Bool` -> `u_Bool`); the comment on each field",
        " * gives the name in the source.",
        *([" *", *(f" * {line}" for line in claims_note(policy))] if claims_note(policy) else []),
        " */",
        f"#ifndef {n.guard}",
        f"#define {n.guard}",
        "",
        "#include <stdbool.h>",
        "",
        "#ifdef __cplusplus",
        'extern "C" {',
        "#endif",
        "",
        f"/* The actions in declaration order; {n.actions[actions[0]]} is the initial action. */",
        "typedef enum {",
        *_aligned([(f"{n.actions[a]} = {k},", f"action {a}") for k, a in enumerate(actions)]),
        f"}} {p}_action_t;",
        "",
        "/* One decision's inputs. */",
        "typedef struct {",
    ]
    rows = [(_field(s, n.fields[s.name]), f"input {s.name}{'' if s.size is None else f'[{s.size}]'}: "
             f"{comment_text(_unit(s))}") for s in policy.domain.inputs]
    out += _aligned(rows) if rows else ["    char unused_;  /* the domain has no inputs; C needs a member */"]
    out += [f"}} {p}_state_t;", "", f"/* The tunable parameters, in SI units; see {p}_default_params. */",
            "typedef struct {"]
    rows = [(f"double {n.params[q.name]};", f"param {q.name}: {comment_text(format_dim(q.dim))}")
            for q in policy.params]
    out += _aligned(rows) if rows else ["    char unused_;  /* the policy has no params; C needs a member */"]
    out += [
        f"}} {p}_params_t;",
        "",
        "/* The parameters as the source declares them. */",
        f"extern const {p}_params_t {p}_default_params;",
        "",
        '/* The action\'s name as the source spells it ("?" for a value that is not an action). */',
        f"const char *{p}_action_name({p}_action_t action);",
        "",
        "/* The next action: the first `to` line out of `current` whose predicate holds, else `current`. */",
        f"{p}_action_t {p}_step({p}_action_t current, const {p}_state_t *s, const {p}_params_t *p);",
        "",
        "#ifdef __cplusplus",
        "}",
        "#endif",
        "",
        f"#endif /* {n.guard} */",
    ]
    return "\n".join(out) + "\n"


def _source(prog: Program, n: _Names) -> str:
    policy = prog.policy
    p = n.prefix
    calls = prog.used_calls()
    out = [f"/* {p}.c: generated by idipsc from {source_name(policy)}; do not edit. See {p}.h. */",
           f'#include "{p}.h"', ""]
    if calls or _nonfinite(policy, prog):
        out += ["#include <math.h>", ""]
    for fn in ("min", "max", "pow", "wrap"):
        if fn in calls:
            out += [line.format(name=n.helpers[fn]) for line in _HELPER_TEXT[fn]] + [""]
    rows = [(f".{n.params[q.name]} = {_float(q.default)[0]},", comment_text(format_dim(q.dim)))
            for q in policy.params if q.default is not None]
    out += [f"const {p}_params_t {p}_default_params = {{"]
    out += _aligned(rows) if rows else ["    0"]
    out += ["};", "", f"const char *{p}_action_name({p}_action_t action)", "{", "    switch (action) {"]
    out += [f'    case {n.actions[a]}: return "{a}";' for a in policy.domain.actions]
    out += ['    default: return "?";', "    }", "}", "",
            f"{p}_action_t {p}_step({p}_action_t current, const {p}_state_t *s, const {p}_params_t *p)", "{",
            "    (void)s; /* not every policy reads every argument */", "    (void)p;"]
    if prog.blocks:
        out.append("    switch (current) {")
        for block in prog.blocks:
            out += _block(prog, n, block.actions, block.steps)
        out += ["    default:", "        break;", "    }"]
    out += ["    return current;", "}"]
    return "\n".join(out) + "\n"


def _block(prog: Program, n: _Names, actions: tuple[str, ...], steps: tuple[Step, ...]) -> list[str]:
    printer = _Printer(prog.graph, n)
    namer = Namer(C_RESERVED | n.file_scope | {"current", "s", "p"})
    src = source_name(prog.policy)
    out = [f"    case {n.actions[a]}:" for a in actions]
    out[-1] += " {"
    for st in steps:
        match st:
            case Let(node=i):
                ctype = "bool" if prog.graph.kind(i) == "bool" else "double"
                text = printer.expr(i)[0]
                local = namer.fresh(f"t{len(printer.locals) + 1}")
                printer.locals[i] = local
                out.append(f"        const {ctype} {local} = {text};")
            case Guard(cond=cond, target=target, line=line):
                out.append(f"        /* {src}:{line}: to {target} */")
                if cond is None:
                    out.append(f"        return {n.actions[target]};")
                    out.append("    }")
                    return out
                out += [f"        if ({printer.expr(cond)[0]})", f"            return {n.actions[target]};"]
    out += ["        break;", "    }"]
    return out


def _nonfinite(policy: ir.Policy, prog: Program) -> bool:
    """Whether the output spells an infinity or NaN (HUGE_VAL and NAN come from math.h)."""
    values = [q.default for q in policy.params if q.default is not None]
    values += [node.value for i in prog.reachable() if isinstance(node := prog.graph.nodes[i], Num)]
    return not all(math.isfinite(v) for v in values)


def state_layout(policy: ir.Policy, name: str) -> Mapping[str, str]:
    """Input name → its field in NAME_state_t (for code that builds the struct, such as the tests)."""
    return _Names(policy, name).fields


def param_layout(policy: ir.Policy, name: str) -> Mapping[str, str]:
    """Param name → its field in NAME_params_t."""
    return _Names(policy, name).params
