"""Surface AST → canonical `.asp` text (what `idipsc fmt` writes), keeping every comment where it was."""

from __future__ import annotations

import bisect
import dataclasses
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import assert_never

from idipsc import ast
from idipsc.parse import parse_module

WIDTH = 100  # a line longer than this is broken: at `&&` / `||`, inside parentheses, before a comparison
INDENT = "    "
# Parenthesized `&&`/`||` groups nested deeper than this stay on one line: the layout recurses once per
# group, and a machine-made file may nest a thousand.
NEST_LIMIT = 32

# Binding strength of each expression form (higher binds tighter), as the grammar nests its rules.
_BINARY_PREC = {"||": 1, "&&": 2, "<": 3, "<=": 3, ">": 3, ">=": 3, "==": 3, "!=": 3,
                "+": 4, "-": 4, "*": 5, "/": 5, "^": 6}
_UNARY_PREC = 7
_POSTFIX_PREC = 8
_ATOM_PREC = 9
# (least precedence of the left operand, of the right operand): `||` and `&&` chain to the left, a
# comparison takes two sums, `^` takes two unary operands (so `2 ^ 3 ^ 4` needs parentheses).
_OPERAND_PREC = {1: (1, 2), 2: (2, 3), 3: (4, 4), 4: (4, 5), 5: (5, 6), 6: (7, 7)}
_CMP_LEVEL = _BINARY_PREC["<"]  # break level of a comparison; `||` (1) and `&&` (2) break before it
_CMP_INDENT = 4  # a comparison broken before its operator continues this much deeper than its operand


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
    """Where a long line may be broken: before an `&&`/`||` of a chain (level 1 or 2, its precedence), or
    before the operator of a comparison that is an operand of one (level 3). `at` is where the right operand
    starts in the source (comments before it stay on the line before the break)."""

    op: str
    at: int
    level: int


@dataclass(frozen=True, slots=True)
class _Mark:
    """Just inside the parentheses of an `&&`/`||` chain: a group that may be broken on its own."""

    opens: bool


_OPEN, _CLOSE = _Mark(True), _Mark(False)
_Piece = str | _Break | _Mark
_Work = _Piece | tuple[ast.Expr, bool]


def _is_chain(e: ast.Expr) -> bool:
    return isinstance(e, ast.BinOp) and e.op in ("&&", "||")


def _group(e: ast.Expr) -> list[_Work]:
    """A parenthesized operand; an `&&`/`||` chain inside is a group of its own break points."""
    if _is_chain(e):
        return ["(", _OPEN, (e, True), _CLOSE, ")"]
    return ["(", (e, False), ")"]


def _wrap(e: ast.Expr, least: int) -> list[_Work]:
    """An operand, in parentheses if it binds more loosely than its position needs. ASTs from the parser
    already have Paren nodes there; ASTs built by synthesis or repair may not."""
    if _prec(e) >= least:
        return [(e, False)]
    return _group(e)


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
    predicate or of a parenthesized group, whose operators (and the comparisons among its operands) become
    line-break points."""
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
            return _group(inner)
        case ast.UnOp(op=op, operand=operand):
            # `- -x`, not `--x`, which reads as a decrement
            sep = " " if op == "-" and _prec(operand) >= _UNARY_PREC and _starts_with_minus(operand) else ""
            return [op + sep, *_wrap(operand, _UNARY_PREC)]
        case ast.BinOp(op=op, left=left, right=right):
            level = _BINARY_PREC[op]
            least_left, least_right = _OPERAND_PREC[level]
            if breakable and op in ("&&", "||"):
                lhs: list[_Work] = [(left, True)] if _prec(left) >= least_left else _wrap(left, least_left)
                rhs: list[_Work] = [(right, True)] if _prec(right) >= least_right else \
                    _wrap(right, least_right)
                return [*lhs, _Break(op, right.span.start_pos, level), *rhs]
            mid: _Work = _Break(op, right.span.start_pos, level) if breakable and level == _CMP_LEVEL else \
                f" {op} "
            return [*_wrap(left, least_left), mid, *_wrap(right, least_right)]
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
    """An expression as a flat list of text, break points and group marks; an explicit stack, so 1,000
    levels of parentheses do not recurse."""
    out: list[_Piece] = []
    stack: list[_Work] = [(e, breakable)]
    while stack:
        item = stack.pop()
        if isinstance(item, str | _Break | _Mark):
            out.append(item)
        else:
            stack.extend(reversed(_parts(*item)))
    return out


def print_expr(e: ast.Expr) -> str:
    """An expression on one line, parenthesized as the AST says (and wherever precedence needs it)."""
    return "".join(p if isinstance(p, str) else f" {p.op} " if isinstance(p, _Break) else ""
                   for p in _pieces(e, False))


# ---------------------------------------------------------------------------------------------- breaking


@dataclass(slots=True)
class _Group:
    """A predicate, or one parenthesized `&&`/`||` chain in it: text, its own break points, inner groups."""

    items: list[_Elem] = field(default_factory=list)
    width: int = 0  # columns on one line


_Elem = str | _Break | _Group


def _tree(pieces: list[_Piece]) -> _Group:
    """Nest the flat pieces by their group marks; groups deeper than NEST_LIMIT become plain text."""
    stack = [_Group()]
    flat = 0  # open marks inside a group too deep to break

    def put(x: _Elem) -> None:
        items = stack[-1].items
        if isinstance(x, str) and items and isinstance(items[-1], str):
            items[-1] += x
        else:
            items.append(x)

    for p in pieces:
        if isinstance(p, _Mark):
            if p.opens and (flat or len(stack) > NEST_LIMIT):
                flat += 1
            elif p.opens:
                g = _Group()
                put(g)
                stack.append(g)
            elif flat:
                flat -= 1
            else:
                _measure(stack.pop())
        elif isinstance(p, _Break) and flat:
            put(f" {p.op} ")
        else:
            put(p)
    _measure(stack[0])
    return stack[0]


def _item_width(x: _Elem) -> int:
    if isinstance(x, str):
        return len(x)
    return len(x.op) + 2 if isinstance(x, _Break) else x.width


def _measure(g: _Group) -> None:
    g.width = sum(_item_width(x) for x in g.items)


def _flat(items: list[_Elem]) -> str:
    return "".join(x if isinstance(x, str) else f" {x.op} " if isinstance(x, _Break) else _flat(x.items)
                   for x in items)


def _split(items: list[_Elem], level: int) -> list[tuple[_Break | None, list[_Elem]]]:
    """[(None, first operand), (break, next operand), …] at the breaks of this level."""
    out: list[tuple[_Break | None, list[_Elem]]] = [(None, [])]
    for x in items:
        if isinstance(x, _Break) and x.level == level:
            out.append((x, []))
        else:
            out[-1][1].append(x)
    return out


# A laid-out line: its text, and the source offset where its code starts (-1: the line the caller is on).
_Line = tuple[str, int]


class _Fit:
    """Lays out predicates within `width` columns, outermost operators first.

    A chain too long for its line breaks before its loosest operators (`||`), then, in operands still too
    long, before the next (`&&`); every operand starts in the same column, each operator hanging before it.
    An operand still too long breaks inside its parenthesized groups (the same way, lined up after the
    `(`), or, if that alone makes it fit, before its comparison operator, continued _CMP_INDENT deeper.
    A line stays longer than `width` only where an operand has nothing left to break at.
    """

    def __init__(self, width: int) -> None:
        self.width = width

    def group(self, g: _Group, col: int, tail: int, *, cont: str | None = None, force: bool = False
              ) -> list[_Line]:
        """Group `g` starting at column `col`, `tail` more columns after its end. `cont` is the start of
        continuation lines (default: the operators hang left of `col`); `force` breaks at every operator."""
        if not force and col + g.width + tail <= self.width:
            return [(_flat(g.items), -1)]
        levels = sorted({x.level for x in g.items if isinstance(x, _Break) and x.level < _CMP_LEVEL})
        if not levels:
            return self.operand(g.items, col, tail)
        pad = " " * max(0, col - 3) if cont is None else cont
        return self.chain(g.items, levels, col, tail, pad, force)

    def chain(self, items: list[_Elem], levels: list[int], col: int, tail: int, pad: str, force: bool
              ) -> list[_Line]:
        parts = _split(items, levels[0])
        out: list[_Line] = []
        for k, (brk, part) in enumerate(parts):
            end = tail if k == len(parts) - 1 else 0
            head = "" if brk is None else f"{pad}{brk.op} "
            start = col if brk is None else len(head)
            long = start + sum(_item_width(x) for x in part) + end > self.width
            if len(levels) > 1 and (force or long):
                lines = self.chain(part, levels[1:], start, end, pad, force)
            else:
                lines = self.operand(part, start, end) if long else [(_flat(part), -1)]
            out.append((head + lines[0][0], -1 if brk is None else brk.at))
            out.extend(lines[1:])
        return out

    def operand(self, items: list[_Elem], col: int, tail: int) -> list[_Line]:
        """One operand of a chain (no `&&`/`||` left outside its groups)."""
        if col + sum(_item_width(x) for x in items) + tail <= self.width:
            return [(_flat(items), -1)]
        parts = _split(items, _CMP_LEVEL)
        if len(parts) == 2:
            (_, left), (brk, right) = parts
            assert brk is not None
            lhs, rhs = _flat(left), f"{' ' * (col + _CMP_INDENT)}{brk.op} {_flat(right)}"
            if col + len(lhs) <= self.width and len(rhs) + tail <= self.width:
                return [(lhs, -1), (rhs, brk.at)]
        return self.inline(items, col, tail)

    def inline(self, items: list[_Elem], col: int, tail: int) -> list[_Line]:
        """Text and groups on one line, each group broken if it does not fit where it stands."""
        lines: list[_Line] = []
        text, anchor, at = "", -1, col
        for i, x in enumerate(items):
            if not isinstance(x, _Group):
                text += x if isinstance(x, str) else f" {x.op} "
                at += _item_width(x)
                continue
            after = 0  # what must follow the group on its last line: text up to the next group
            for y in items[i + 1:]:
                if isinstance(y, _Group):
                    break
                after += _item_width(y)
            else:
                after += tail
            sub = self.group(x, at, after)
            text += sub[0][0]
            at += len(sub[0][0])
            if len(sub) > 1:
                lines.append((text, anchor))
                lines.extend(sub[1:-1])
                text, anchor = sub[-1]
                at = len(text)
        lines.append((text, anchor))
        return lines


def _top_breaks(e: ast.Expr) -> list[int]:
    """Source offsets of the `&&`/`||` of a predicate's top chain (outside every group)."""
    depth, out = 0, []
    for p in _pieces(e, True):
        if isinstance(p, _Mark):
            depth += 1 if p.opens else -1
        elif isinstance(p, _Break) and depth == 0 and p.level < _CMP_LEVEL:
            out.append(p.at)
    return out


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
               cont: str | None, force: bool, width: int = WIDTH) -> None:
        """`head + pred + tail` on one line if it fits, else broken as _Fit says. With `cont` None the
        operators of the top chain hang before its operands, which line up (the `to` lines of
        examples/door.asp); else its continuation lines start with `cont`."""
        lines = _Fit(width).group(_tree(_pieces(pred, True)), len(head), len(tail), cont=cont, force=force)
        last = len(lines) - 1
        for i, (text, at) in enumerate(lines):
            end = tail if i == last else ""
            if i == 0:
                self.add(head + text + end, anchor, item, _indent_of(head))
            else:
                self.add(text + end, max(at, anchor), item, _indent_of(text))


def _indent_of(text: str) -> str:
    return text[:len(text) - len(text.lstrip())]


def _rule_forced(rule: ast.Rule, comment_starts: list[int]) -> bool:
    """A comment between the operands of a `to` line keeps the line broken, so it stays between them."""
    breaks = _top_breaks(rule.pred)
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
            case ast.AssumeDecl() | ast.PropertyDecl():
                _claim(out, decl, kind, comment_starts)
            case _:
                assert_never(decl)
    return out.rows


def _claim(out: _Layout, decl: ast.AssumeDecl | ast.PropertyDecl, kind: str, comment_starts: list[int]) -> None:
    """`assume P;` and `property …: … when P;` on one line, or broken at P's `&&`/`||` as a `to` line is."""
    if isinstance(decl, ast.AssumeDecl):
        head = "assume "
    else:
        sources = f"from {', '.join(s.name for s in decl.sources)} " if decl.sources else ""
        head = f"property {decl.name.name}: {sources}{decl.mode} to {decl.target.name} when "
    as_rule = ast.Rule(ast.Ident(""), decl.pred, decl.span)  # the layout of a `to` line's predicate
    out.broken(head, decl.pred, ";", out.item_of(decl, kind), decl.span.start_pos, cont=None,
               force=_rule_forced(as_rule, comment_starts))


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
    """Trailing comments keep their column when the code leaves room for it, else follow two spaces after.
    A column past WIDTH is not kept: it was the end of a line too long, which is broken now."""
    out = text
    for i, c in enumerate(comments):
        if i == 0:
            col = c.span.col - 1
            out = out.ljust(col) if len(out) < col < WIDTH else out + "  "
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


_HEAD = "to B when"  # the `to` line around a condition that wrap_condition parses


def wrap_condition(cond: str | ast.Expr, indent: int, width: int = WIDTH, tail: int = 1) -> str:
    """A condition laid out as `idipsc fmt` lays out the predicate of a `to` line, for splicing into a file.

    Contract (what repair relies on when it replaces a predicate at its source span):

    - `cond` is the condition's source text (as it stands in a file, comments and line breaks allowed) or a
      surface AST; `indent` is the 0-based column where its first character will land, i.e. the number of
      characters before it on its line (after `to Halt when `, usually 13 + indentation);
    - the result replaces the condition alone: no leading or trailing whitespace, no `;`. Its first line
      continues the caller's line; every later line is whole, with its own indentation: operators of the
      top `&&`/`||` chain hang left of `indent` so the operands line up under the first (`&& ` ends at
      column `indent`, as in examples/door.asp), inner groups line up after their `(`;
    - every line fits in `width` columns, the last one with `tail` more (the `;` that follows the
      condition) — unless a single operand with nothing left to break at is longer than its room;
    - a condition that fits stays on one line; either way the text is the printer's (canonical spacing,
      the parentheses as written), so it parses to the same expression as `cond`, and `idipsc fmt` of a
      file with the result spliced in leaves that `to` line as it is when the line starts at `indent`;
    - every comment in `cond` is kept: a trailing comment stays after its line, an own-line one before it;
      one that would end the last line (`//`) moves to its own line before it, so the `;` stays code.

    Raises ProgramError (a syntax diagnostic) if `cond` is text that does not parse as a condition, and
    ValueError if it is more than one (`a; to B when b`).
    """
    if not isinstance(cond, str):
        out = _Layout()
        out.broken(" " * indent, cond, " " * tail, out.item(0, 0, 0, 0, "rule"), 0, cont=None, force=False,
                   width=width)
        return "\n".join(_drop_tail(out.rows, tail))[indent:]
    text = cond.replace("\r\n", "\n")
    # the condition at column `indent` of the wrapper too, so trailing comments keep their columns
    source = f"from A {{\n{_HEAD}{' ' * max(1, indent - len(_HEAD))}{text}\n;\n}}\n"
    module = parse_module(source)
    block = module.decls[0] if len(module.decls) == 1 else None
    if not isinstance(block, ast.FromBlock) or len(block.rules) != 1:
        raise ValueError(f"not one condition: {cond!r}")
    rule = block.rules[0]
    out = _Layout()
    item = out.item_of(rule, "rule")
    out.broken(" " * indent, rule.pred, " " * tail, item, rule.span.start_pos, cont=None,
               force=_rule_forced(rule, sorted(c.span.start_pos for c in module.comments)), width=width)
    rows = out.rows
    _drop_tail(rows, tail)
    rows[-1].leading.extend(_place_comments(module, rows, source))
    last = rows[-1]
    last.leading.extend(c for c in last.trailing if _ends_line(c))
    last.trailing = [c for c in last.trailing if not _ends_line(c)]
    lines: list[str] = []
    for i, row in enumerate(rows):
        for c in row.leading:
            lines.append((row.comment_indent if lines else "") + _comment_text(c))
        code = _with_trailing(row.text, row.trailing)
        lines.append(code[indent:] if i == 0 and not lines else code)
    return "\n".join(lines)


def _drop_tail(rows: list[_Row], tail: int) -> list[str]:
    """Take the `tail` columns reserved for what follows the condition off its last row."""
    if tail:
        rows[-1].text = rows[-1].text[:-tail]
    return [row.text for row in rows]


__all__ = ["INDENT", "NEST_LIMIT", "WIDTH", "format_text", "print_expr", "print_module", "print_type", "print_unit",
           "wrap_condition"]
