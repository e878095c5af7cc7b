"""Dropping what no longer pays: the operands a repair added to a line that the objective would not add now.

Repairs grow a line one extension at a time, and each round of corrections may extend it again:
`(P && a) || b`, then `(((P && a) || b) && c) || d`. Every operand paid its price when it was added, against
the line as it stood then; a later operand can leave earlier ones nothing to do (the round whose corrections
show the demonstrator's own rule, `(robot_vel - human_vel[0]).x < 0.2 m/s`, leaves the accidents an earlier
round fitted explaining a handful of examples). So an added operand of a line the repair changed goes when
its removal loses fewer examples than its atoms are priced at: the objective that admits an atom, applied
to the atoms a line already has. What the user wrote (P, the atoms of the policy the repairs started from)
is kept, as every extension keeps it: demonstrations of a door say nothing about the hallway rules they
do not exercise.

This module is the syntax: every way of dropping one operand, the atoms each removes, and the params a drop
leaves unused.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from idipsc import ast
from idipsc.analysis.size import COMPARISONS, comparisons
from idipsc.printer import print_expr

_LOGIC = frozenset({"&&", "||"})


@dataclass(frozen=True, slots=True)
class Drop:
    """A predicate with one operand of its `&&`/`||` logic removed."""

    pred: ast.Expr  # what is left, without the parentheses of the logic (the printer puts back those needed)
    dropped: ast.Expr  # the operand removed
    atoms: int  # comparisons removed (at least 1: a boolean input or a call is an atom too)


def drops(pred: ast.Expr, protected: frozenset[str] = frozenset()) -> list[Drop]:
    """Every way of removing one operand of one `&&`/`||` of `pred` (the whole predicate cannot go: a line
    with no condition is not a simplification but another policy), in operand order, left to right; none
    that removes an atom written as one of `protected` (atom texts, `atoms`)."""
    return [Drop(rest, gone, max(1, comparisons(gone))) for rest, gone in _without_one(_bare(pred))
            if not atoms(gone) & protected]


def atoms(e: ast.Expr) -> set[str]:
    """The texts of the atoms of `e`'s logic (comparisons, boolean inputs, calls), as the printer writes them."""
    match _bare(e):
        case ast.BinOp(op=op, left=a, right=b) if op in _LOGIC:
            return atoms(a) | atoms(b)
        case ast.UnOp(op="!", operand=o) if _is_logic(o):
            return atoms(o)
        case leaf:
            return {print_expr(leaf)}


def module_atoms(module: ast.Module) -> frozenset[str]:
    """The atoms of every line and `fn` of a module: what a repair of it keeps (the user's own conditions)."""
    return frozenset(a for e in _conditions(module, claims=False) for a in atoms(e))


def _conditions(module: ast.Module, *, claims: bool) -> Iterator[ast.Expr]:
    """The module's line predicates and `fn` bodies, and with `claims` its `assume`/`property` conditions."""
    for d in module.decls:
        match d:
            case ast.FromBlock(rules=rules):
                yield from (r.pred for r in rules)
            case ast.FnDecl(body=body):
                yield body
            case ast.AssumeDecl(pred=pred) | ast.PropertyDecl(pred=pred) if claims:
                yield pred
            case _:
                pass


def _bare(e: ast.Expr) -> ast.Expr:
    """`e` with the parentheses of its logic removed (those inside atoms, `(a + b).x`, stay)."""
    match e:
        case ast.Paren(expr=inner) if _is_logic(inner):
            return _bare(inner)
        case ast.BinOp(op=op, left=a, right=b) if op in _LOGIC:
            return ast.BinOp(op, _bare(a), _bare(b))
        case ast.UnOp(op="!", operand=o) if _is_logic(o):
            return ast.UnOp("!", _bare(o))
        case _:
            return e


def _is_logic(e: ast.Expr) -> bool:
    match e:
        case ast.Paren(expr=inner):
            return _is_logic(inner)
        case ast.BinOp(op=op):
            return op in _LOGIC or op in COMPARISONS
        case ast.UnOp(op="!"):
            return True
        case _:
            return False


def _without_one(e: ast.Expr) -> Iterator[tuple[ast.Expr, ast.Expr]]:
    match e:
        case ast.BinOp(op=op, left=a, right=b) if op in _LOGIC:
            yield b, a
            yield a, b
            for rest, gone in _without_one(a):
                yield ast.BinOp(op, rest, b), gone
            for rest, gone in _without_one(b):
                yield ast.BinOp(op, a, rest), gone
        case ast.UnOp(op="!", operand=o):
            for rest, gone in _without_one(o):
                yield ast.UnOp("!", rest), gone
        case _:
            return


def names(e: ast.Expr) -> set[str]:
    """Every name `e` reads (inputs, params, fn arguments)."""
    return {x.name for x in walk(e) if isinstance(x, ast.Name)}


def walk(e: ast.Expr) -> Iterator[ast.Expr]:
    yield e
    match e:
        case ast.BinOp(left=a, right=b) | ast.VecLit(x=a, y=b) | ast.Index(expr=a, index=b):
            yield from walk(a)
            yield from walk(b)
        case ast.UnOp(operand=o) | ast.Paren(expr=o) | ast.Field(expr=o):
            yield from walk(o)
        case ast.Call(args=args):
            for arg in args:
                yield from walk(arg)
        case _:
            return


def module_names(module: ast.Module, without: ast.Expr | None = None) -> set[str]:
    """Every name the module's lines, fns and claims read (but the condition `without`, as parsed): a param
    outside this set is unused."""
    return {n for e in _conditions(module, claims=True) if e is not without for n in names(e)}


def orphaned(module: ast.Module, pred: ast.Expr, drop: Drop) -> set[str]:
    """The names only `drop`'s operand read: in no other condition of the module, nor in what is left of
    `pred` (one of the module's own predicates) once it goes."""
    return names(drop.dropped) - names(drop.pred) - module_names(module, without=pred)


__all__ = ["Drop", "atoms", "drops", "module_atoms", "module_names", "names", "orphaned", "walk"]
