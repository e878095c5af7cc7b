"""How big a policy is as its reader sees it: comparisons and params as written, lines past 100 columns.

Counted on the source, not the IR: a `fn` is inlined at every call in the IR, but a reader reads its body
once, and a repair that names a condition and calls it from three lines has added it once.
"""

from __future__ import annotations

from dataclasses import dataclass

from idipsc import ast
from idipsc.parse import parse_module

COMPARISONS = frozenset({"<", "<=", ">", ">=", "==", "!="})
MAX_COLUMNS = 100  # the widest line a repair or synthesis may print


@dataclass(frozen=True, slots=True)
class Size:
    comparisons: int  # comparison operators in rule predicates and fn bodies, each written once
    params: int
    rules: int
    widest: int  # the longest line, in characters

    def minus(self, base: Size) -> Size:
        """What a change added (negative where it removed)."""
        return Size(self.comparisons - base.comparisons, self.params - base.params, self.rules - base.rules,
                    self.widest)


def comparisons(e: ast.Expr) -> int:
    """Comparison operators in `e`, each counted once as written."""
    match e:
        case ast.BinOp(op=op, left=a, right=b):
            return (op in COMPARISONS) + comparisons(a) + comparisons(b)
        case ast.UnOp(operand=o) | ast.Paren(expr=o) | ast.Field(expr=o):
            return comparisons(o)
        case ast.Call(args=args):
            return sum(comparisons(a) for a in args)
        case ast.VecLit(x=a, y=b) | ast.Index(expr=a, index=b):
            return comparisons(a) + comparisons(b)
        case _:
            return 0


def size_of(text: str, path: str = "<string>") -> Size:
    """The size of a policy's own text (not of the files it `use`s)."""
    module = parse_module(text, path)
    compared = params = rules = 0
    for d in module.decls:
        if isinstance(d, ast.FnDecl):
            compared += comparisons(d.body)
        elif isinstance(d, ast.ParamDecl):
            params += 1
        elif isinstance(d, ast.FromBlock):
            rules += len(d.rules) * len(d.sources)
            compared += sum(comparisons(r.pred) for r in d.rules)
    widest = max((len(line) for line in text.splitlines()), default=0)
    return Size(compared, params, rules, widest)


__all__ = ["MAX_COLUMNS", "Size", "size_of"]
