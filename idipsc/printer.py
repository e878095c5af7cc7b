"""Surface AST → canonical `.asp` text (what `idipsc fmt` writes), keeping every comment where it was."""

from __future__ import annotations

import bisect
import dataclasses
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import assert_never

from idipsc import ast
from idipsc.parse import parse_module

WIDTH = 100  # a `to` line longer than this is broken before its top-level `&&` / `||`
INDENT = "    "

# Binding strength of each expression form (higher binds tighter), as the grammar nests its rules.
_BINARY_PREC = {"||": 1, "&&": 2, "<": 3, "<=": 3, ">": 3, ">=": 3, "==": 3, "!=": 3,
                "+": 4, "-": 4, "*": 5, "/": 5, "^": 6}
_UNARY_PREC = 7
_POSTFIX_PREC = 8
_ATOM_PREC = 9
# (least precedence of the left operand, of the right operand): `||` and `&&` chain to the left, a
# comparison takes two sums, `^` takes two unary operands (so `2 ^ 3 ^ 4` needs parentheses).
_OPERAND_PREC = {1: (1, 2), 2: (2, 3), 3: (4, 4), 4: (4, 5), 5: (5, 6), 6: (7, 7)}


def _prec(e: ast.Expr) -> int:
    match e:
        case ast.BinOp(op=op):
            return _BINARY_PREC[op]
        case ast.UnOp():
            return _UNARY_PREC
        case ast.Field() | ast.Index():
            return _POSTFIX_PREC
        case ast.Num() | ast.Bool() | ast.Name() | ast.Hole() | ast.Paren() | ast.Call() | ast.VecLit():
            return _ATOM_PREC
        case _:
            assert_never(e)


@dataclass(frozen=True, slots=True)
class _Break:
    """A top-level `&&`/`||` of a predicate, where a long line may be broken; `at` is where its right operand
    starts in the source (comments before it stay on the line before the break)."""

    op: str
    at: int


_Piece = str | _Break
_Work = str | _Break | tuple[ast.Expr, bool]


def _wrap(e: ast.Expr, least: int) -> list[_Work]:
    """An operand, in parentheses if it binds more loosely than its position needs. ASTs from the parser
    already have Paren nodes there; ASTs built by synthesis or repair may not."""
    if _prec(e) >= least:
        return [(e, False)]
    return ["(", (e, False), ")"]


def _starts_with_minus(e: ast.Expr) -> bool:
    while True:
        match e:
            case ast.UnOp(op="-"):
                return True
            case ast.BinOp(left=left) if _prec(left) >= _OPERAND_PREC[_BINARY_PREC[e.op]][0]:
                e = left
            case ast.Field(expr=inner) | ast.Index(expr=inner) if _prec(inner) >= _POSTFIX_PREC:
                e = inner
            case _:
                return False


def _parts(e: ast.Expr, breakable: bool) -> list[_Work]:
    """One node as text pieces and operand nodes. `breakable` marks the chain of `&&`/`||` at the top of a
    predicate, whose operators become line-break points."""
    match e:
        case ast.Num(text=text, unit=unit):
            return [text if unit is None else f"{text} {unit}"]
        case ast.Bool(value=value):
            return ["true" if value else "false"]
        case ast.Name(name=name):
            return [name]
        case ast.Hole():
            return ["??"]
        case ast.Paren(expr=inner):
            return ["(", (inner, False), ")"]
        case ast.UnOp(op=op, operand=operand):
            # `- -x`, not `--x`, which reads as a decrement
            sep = " " if op == "-" and _prec(operand) >= _UNARY_PREC and _starts_with_minus(operand) else ""
            return [op + sep, *_wrap(operand, _UNARY_PREC)]
        case ast.BinOp(op=op, left=left, right=right):
            least_left, least_right = _OPERAND_PREC[_BINARY_PREC[op]]
            if breakable and op in ("&&", "||"):
                lhs: list[_Work] = [(left, True)] if _prec(left) >= least_left else _wrap(left, least_left)
                rhs: list[_Work] = [(right, True)] if _prec(right) >= least_right else \
                    _wrap(right, least_right)
                return [*lhs, _Break(op, right.span.start_pos), *rhs]
            return [*_wrap(left, least_left), f" {op} ", *_wrap(right, least_right)]
        case ast.Call(func=func, args=args):
            out: list[_Work] = [func, "("]
            for i, arg in enumerate(args):
                if i:
                    out.append(", ")
                out.append((arg, False))
            return [*out, ")"]
        case ast.VecLit(x=x, y=y):
            return ["vec(", (x, False), ", ", (y, False), ")"]
        case ast.Field(expr=inner, name=name):
            return [*_wrap(inner, _POSTFIX_PREC), "." + name]
        case ast.Index(expr=inner, index=index):
            return [*_wrap(inner, _POSTFIX_PREC), "[", (index, False), "]"]
        case _:
            assert_never(e)


def _pieces(e: ast.Expr, breakable: bool) -> list[_Piece]:
    """An expression as a flat list of text and break points; an explicit stack, so 1,000 levels of
    parentheses do not recurse."""
    out: list[_Piece] = []
    stack: list[_Work] = [(e, breakable)]
    while stack:
        item = stack.pop()
        if isinstance(item, str | _Break):
            out.append(item)
        else:
            stack.extend(reversed(_parts(*item)))
    return out


def _segments(pieces: list[_Piece]) -> list[tuple[_Break | None, str]]:
    """Split at break points: [(None, first operand), (break, next operand), …]."""
    segs: list[tuple[_Break | None, list[str]]] = [(None, [])]
    for p in pieces:
        if isinstance(p, _Break):
            segs.append((p, []))
        else:
            segs[-1][1].append(p)
    return [(brk, "".join(texts)) for brk, texts in segs]


def _join(segs: list[tuple[_Break | None, str]]) -> str:
    return "".join(text if brk is None else f" {brk.op} {text}" for brk, text in segs)


def print_expr(e: ast.Expr) -> str:
    """An expression on one line, parenthesized as the AST says (and wherever precedence needs it)."""
    return "".join(p if isinstance(p, str) else f" {p.op} " for p in _pieces(e, False))


# ---------------------------------------------------------------------------------------------- types


def print_unit(u: ast.UnitExpr) -> str:
    """A unit expression as written in a type or a param: `m/s^2`, `kg*m/s^2`, `m^(1/2)`, `'D`."""
    match u:
        case ast.UnitSym(name=name):
            return name
        case ast.UnitOne():
            return "1"
        case ast.DimVar(name=name):
            return "'" + name
        case ast.UnitMul(left=left, right=right) | ast.UnitDiv(left=left, right=right):
            op = "*" if isinstance(u, ast.UnitMul) else "/"
            rhs = print_unit(right)
            if isinstance(right, ast.UnitMul | ast.UnitDiv):  # the grammar chains to the left
                rhs = f"({rhs})"
            return f"{print_unit(left)}{op}{rhs}"
        case ast.UnitPow(base=base, exponent=exponent):
            b = print_unit(base)
            if isinstance(base, ast.UnitMul | ast.UnitDiv | ast.UnitPow):
                b = f"({b})"
            return f"{b}^({exponent})" if "/" in exponent else f"{b}^{exponent}"
        case _:
            assert_never(u)


def print_type(t: ast.TypeExpr) -> str:
    match t:
        case ast.NumType(unit=unit):
            return "num" if unit is None else f"num[{print_unit(unit)}]"
        case ast.VecType(unit=unit):
            return "vec" if unit is None else f"vec[{print_unit(unit)}]"
        case ast.BoolType():
            return "bool"
        case _:
            assert_never(t)


def _signature(name: ast.Ident, params: tuple[ast.FnParam, ...], ret: ast.TypeExpr) -> str:
    args = ", ".join(f"{p.name.name}: {print_type(p.type)}" for p in params)
    return f"{name.name}({args}) -> {print_type(ret)}"


_OneLine = ast.Use | ast.DomainDecl | ast.ActionDecl | ast.InputDecl | ast.ParamDecl | ast.ExternFn


def _one_line(d: _OneLine) -> str:
    """The text of every declaration but `fn` and `from` (which may take several lines)."""
    match d:
        case ast.Use(target=target, is_path=is_path):
            return f'use "{target}";' if is_path else f"use {target};"
        case ast.DomainDecl(name=name):
            return f"domain {name.name};"
        case ast.ActionDecl(names=names):
            return "action " + ", ".join(n.name for n in names) + ";"
        case ast.InputDecl(name=name, size=size, type=typ):
            dims = "" if size is None else f"[{size}]"
            return f"input {name.name}{dims}: {print_type(typ)};"
        case ast.ParamDecl(name=name, unit=unit, default=default):
            return f"param {name.name}: {print_unit(unit)} = {print_expr(default)};"
        case ast.ExternFn(name=name, params=params, ret=ret):
            return f"extern fn {_signature(name, params, ret)};"
        case _:
            assert_never(d)


# ---------------------------------------------------------------------------------------------- layout


@dataclass(frozen=True, slots=True)
class _Item:
    """A declaration, a rule, or a block's brace line: the unit that comments and blank lines attach to."""

    number: int
    start: int  # source offsets (0 for a node synthesized without a position)
    end: int
    first_line: int  # source lines (0: no source position)
    last_line: int
    kind: str  # the declaration's class name, "rule", "open" or "close" (for blank-line defaults)


@dataclass
class _Row:
    """One output line of code, and the comments placed before it and after it."""

    text: str
    anchor: int  # source offset where this line's code starts (comments attach by offset)
    item: _Item
    comment_indent: str  # indentation of comments placed before this row
    leading: list[ast.Comment] = field(default_factory=list)
    trailing: list[ast.Comment] = field(default_factory=list)


class _Layout:
    def __init__(self) -> None:
        self.rows: list[_Row] = []
        self._count = 0

    def item(self, start: int, end: int, first: int, last: int, kind: str) -> _Item:
        self._count += 1
        return _Item(self._count, start, end, first, last, kind)

    def item_of(self, node: ast.Decl | ast.Rule, kind: str) -> _Item:
        s = node.span
        return self.item(s.start_pos, s.end_pos, s.line, s.end_line, kind)

    def add(self, text: str, anchor: int, item: _Item, comment_indent: str) -> None:
        self.rows.append(_Row(text, anchor, item, comment_indent))

    def broken(self, head: str, pred: ast.Expr, tail: str, item: _Item, anchor: int, *,
               cont: str | None, force: bool) -> None:
        """`head + pred + tail` on one line if it fits, else one line per operand of the top-level
        `&&`/`||` chain. With `cont` None each operator goes under the line above so that the operands line
        up (the `to` lines of examples/door.asp); else continuation lines start with `cont`."""
        segs = _segments(_pieces(pred, True))
        one = head + _join(segs) + tail
        if len(segs) == 1 or (len(one) <= WIDTH and not force):
            self.add(one, anchor, item, head[:len(head) - len(head.lstrip())])
            return
        pad = " " * max(0, len(head) - 3) if cont is None else cont
        for i, (brk, text) in enumerate(segs):
            end = tail if i == len(segs) - 1 else ""
            if brk is None:
                self.add(head + text + end, anchor, item, head[:len(head) - len(head.lstrip())])
            else:
                self.add(f"{pad}{brk.op} {text}{end}", max(brk.at, anchor), item, pad)


def _rule_forced(rule: ast.Rule, comment_starts: list[int]) -> bool:
    """A comment between the operands of a `to` line keeps the line broken, so it stays between them."""
    breaks = [p.at for p in _pieces(rule.pred, True) if isinstance(p, _Break)]
    if not breaks:
        return False
    i = bisect.bisect_right(comment_starts, rule.span.start_pos)
    return i < len(comment_starts) and comment_starts[i] < breaks[-1]


def _layout(module: ast.Module) -> list[_Row]:
    out = _Layout()
    comment_starts = sorted(c.span.start_pos for c in module.comments)
    for decl in module.decls:
        kind = type(decl).__name__
        match decl:
            case ast.Use() | ast.DomainDecl() | ast.ActionDecl() | ast.InputDecl() | ast.ParamDecl() | ast.ExternFn():
                out.add(_one_line(decl), decl.span.start_pos, out.item_of(decl, kind), "")
            case ast.FnDecl(name=name, params=params, ret=ret, body=body):
                item = out.item_of(decl, kind)
                head = f"fn {_signature(name, params, ret)} ="
                one = f"{head} {print_expr(body)};"
                if len(one) <= WIDTH:
                    out.add(one, decl.span.start_pos, item, "")
                else:  # a long body goes on its own line, broken at its `&&`/`||` if still too long
                    out.add(head, decl.span.start_pos, item, "")
                    out.broken(INDENT, body, ";", item, body.span.start_pos, cont=INDENT, force=False)
            case ast.FromBlock(sources=sources, rules=rules):
                s = decl.span
                last = sources[-1].span if sources else s
                out.add("from " + ", ".join(src.name for src in sources) + " {", s.start_pos,
                        out.item(s.start_pos, last.end_pos, s.line, last.end_line, "open"), "")
                width = max((len(r.target.name) for r in rules), default=0)
                for rule in rules:
                    head = f"{INDENT}to {rule.target.name.ljust(width)} when "
                    out.broken(head, rule.pred, ";", out.item_of(rule, "rule"), rule.span.start_pos,
                               cont=None, force=_rule_forced(rule, comment_starts))
                close_at = max(s.end_pos - 1, s.start_pos)
                out.add("}", close_at, out.item(close_at, s.end_pos, s.end_line, s.end_line, "close"), INDENT)
            case _:
                assert_never(decl)
    return out.rows


# ---------------------------------------------------------------------------------------------- comments


def _code_before(module: ast.Module, source: str | None) -> list[bool]:
    """For each comment, whether code precedes it on its line (a trailing comment) or not (its own line)."""
    if source is not None:
        masked = list(source)
        for c in module.comments:
            for i in range(c.span.start_pos, min(c.span.end_pos, len(masked))):
                if masked[i] != "\n":
                    masked[i] = " "
        text = "".join(masked)
        flags = []
        for c in module.comments:
            p = c.span.start_pos
            flags.append(text[text.rfind("\n", 0, p) + 1:p].strip() != "")
        return flags
    # Without the text, node positions tell: a node that starts or ends on the comment's line before it.
    first_start: dict[int, int] = {}  # line → leftmost column where a node starts
    first_end: dict[int, int] = {}  # line → leftmost column where a node ends
    for node in _walk(module):
        s = node.span
        first_start[s.line] = min(first_start.get(s.line, s.col), s.col)
        first_end[s.end_line] = min(first_end.get(s.end_line, s.end_col), s.end_col)
    big = 1 << 60
    return [first_start.get(c.span.line, big) < c.span.col or first_end.get(c.span.line, big) <= c.span.col
            for c in module.comments]


def _walk(module: ast.Module) -> Iterator[ast.Expr | ast.Decl | ast.Ident | ast.Rule]:
    stack: list[object] = list(module.decls)
    while stack:
        node = stack.pop()
        if isinstance(node, tuple):
            stack.extend(node)
        elif dataclasses.is_dataclass(node) and hasattr(node, "span"):
            yield node  # type: ignore[misc]
            stack.extend(getattr(node, f.name) for f in dataclasses.fields(node) if f.name != "span")


def _place_comments(module: ast.Module, rows: list[_Row], source: str | None) -> list[ast.Comment]:
    """Attach each comment to a row: trailing comments to the row of the code before them, own-line
    comments before the row of the code after them. Returns the comments left for the end of the file."""
    anchors: list[int] = []
    high = -1
    for row in rows:  # synthesized rows (offset 0) take the previous row's offset: comments skip them
        high = max(high, row.anchor)
        anchors.append(high)
    at_end: list[ast.Comment] = []
    for c, trailing in zip(module.comments, _code_before(module, source), strict=True):
        pos = c.span.start_pos
        i = bisect.bisect_right(anchors, pos) - 1
        if trailing and i >= 0:
            while i > 0 and anchors[i - 1] == anchors[i]:
                i -= 1
            rows[i].trailing.append(c)
        elif i >= 0 and rows[i].item.end > pos:
            # inside a declaration or rule: before its next line if it has one, else before this line
            nxt = i + 1 < len(rows) and rows[i + 1].item is rows[i].item
            rows[i + 1 if nxt else i].leading.append(c)
        elif i + 1 < len(rows):
            rows[i + 1].leading.append(c)
        else:
            at_end.append(c)
    for row in rows:
        _settle_trailing(row)
    return at_end


def _ends_line(c: ast.Comment) -> bool:
    """A `//` comment runs to the end of its line; a block comment over several lines ends on a line with
    no code. Either way nothing may follow it as another trailing comment."""
    return c.text.startswith("//") or "\n" in c.text


def _settle_trailing(row: _Row) -> None:
    """Keep comments in source order around one line: a trailing comment that came before one placed above
    the line moves above too; of several trailing comments, all up to the last line-ending one move above."""
    if row.leading and row.trailing:
        last_above = max(c.span.start_pos for c in row.leading)
        row.leading.extend(c for c in row.trailing if c.span.start_pos < last_above)
        row.leading.sort(key=lambda c: c.span.start_pos)
        row.trailing = [c for c in row.trailing if c.span.start_pos >= last_above]
    cut = max((i for i, c in enumerate(row.trailing[:-1]) if _ends_line(c)), default=-1)
    if cut >= 0:
        row.leading.extend(row.trailing[:cut + 1])
        row.trailing = row.trailing[cut + 1:]


def _comment_text(c: ast.Comment) -> str:
    text = c.text.replace("\r\n", "\n")
    return text.rstrip() if text.startswith("//") else text


def _with_trailing(text: str, comments: list[ast.Comment]) -> str:
    """Trailing comments keep their column when the code leaves room for it, else follow two spaces after."""
    out = text
    for i, c in enumerate(comments):
        if i == 0:
            col = c.span.col - 1
            out = out.ljust(col) if len(out) < col else out + "  "
        else:
            out += " "
        out += _comment_text(c)
    return out


# ---------------------------------------------------------------------------------------------- the module


def _blank_between(prev_kind: str, prev_last: int, kind: str, first: int) -> bool:
    """Whether one blank line separates two things: as in the source if both came from it (several blank
    lines become one), else between declarations of different kinds. Never just inside `{` or before `}`."""
    if prev_kind == "open" or kind == "close":
        return False
    if prev_last > 0 and first > 0:
        return first - prev_last > 1
    if "rule" in (prev_kind, kind) or "comment" in (prev_kind, kind):
        return False
    return prev_kind != kind or kind == "FromBlock"


def print_module(module: ast.Module, source: str | None = None) -> str:
    """A whole file in the canonical layout, with every comment of `module.comments`.

    `source` is the text the module was parsed from, if any: with it, a comment counts as trailing exactly
    when code precedes it on its line; without it, node positions decide.
    """
    rows = _layout(module)
    at_end = _place_comments(module, rows, source)
    lines: list[str] = []
    prev_kind, prev_last = "", 0

    def put(text: str, kind: str, first: int, last: int, may_blank: bool) -> None:
        nonlocal prev_kind, prev_last
        if may_blank and lines and _blank_between(prev_kind, prev_last, kind, first):
            lines.append("")
        lines.append(text)
        prev_kind, prev_last = kind, max(last, prev_last) if not may_blank else last

    prev_item: _Item | None = None
    for row in rows:
        inside = row.item is prev_item  # the next line of a broken `to` line: never a blank line within
        for c in row.leading:
            put(row.comment_indent + _comment_text(c), "comment", c.span.line, c.span.end_line, not inside)
        last = max([row.item.last_line, *(c.span.end_line for c in row.trailing)])
        put(_with_trailing(row.text, row.trailing), row.item.kind, row.item.first_line, last, not inside)
        prev_item = row.item
    for c in at_end:
        put(_comment_text(c), "comment", c.span.line, c.span.end_line, True)
    return "\n".join(lines) + "\n" if lines else ""


def format_text(text: str, file: str = "<string>") -> str:
    """Parse `text` and print it canonically; raises ProgramError (a syntax diagnostic) if it cannot parse."""
    text = text.replace("\r\n", "\n")
    module = parse_module(text, file)
    return print_module(module, text)


__all__ = ["INDENT", "WIDTH", "format_text", "print_expr", "print_module", "print_type", "print_unit"]
