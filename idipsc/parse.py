"""Text → surface AST. The only module that sees lark trees; deep nesting never recurses in Python."""

from __future__ import annotations

import bisect
import functools
import threading
from typing import Any, cast

from lark import Lark, Token
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from idipsc import ast
from idipsc.diagnostics import LINE_BREAK, Diagnostic, ProgramError, error
from idipsc.resources import grammar_text
from idipsc.span import Span

# The deepest a syntax tree may nest (its height: each operator of a chain, each parenthesis, each `-` or
# `!` is one level). Every later pass (checking, printing, comparing, the interpreter, the backends) walks
# trees recursively, a few Python frames a level, within idipsc.recursion's limit of 20,000 frames; 3,000
# levels leave room for that, and for dataclass equality, which also recurses in C. Past it: `too-deep`.
MAX_DEPTH = 3000
# The most elements an array input may have. Indices are constants, so a policy reads a handful; the bound
# keeps sizes printable and allocatable (and no C compiler takes a struct member of 10^20 doubles).
MAX_ARRAY_SIZE = 65_535

KEYWORDS = frozenset(
    ("use", "domain", "action", "input", "param", "fn", "extern", "from", "to", "when", "true", "false",
     "num", "vec", "bool")
)

# Readable names for the terminals lark reports in "expected …" lists.
_TERMINAL_NAMES = {
    "SEMICOLON": "';'",
    "COMMA": "','",
    "COLON": "':'",
    "LPAR": "'('",
    "RPAR": "')'",
    "LSQB": "'['",
    "RSQB": "']'",
    "LBRACE": "'{'",
    "RBRACE": "'}'",
    "EQUAL": "'='",
    "DOT": "'.'",
    "NAME": "a name",
    "NUMBER": "a number",
    "INT": "an integer",
    "SIGNED_INT": "an integer",
    "UNIT": "a unit",
    "STRING": "a quoted path",
    "DIMVAR": "a dimension variable",
    "CMP": "a comparison",
    "OR": "'||'",
    "AND": "'&&'",
    "PLUS": "'+'",
    "MINUS": "'-'",
    "STAR": "'*'",
    "SLASH": "'/'",
    "CARET": "'^'",
    "BANG": "'!'",
    "QMARK": "'??'",
    "$END": "end of file",
}


class _CommentSink(threading.local):
    """Where the lexer puts comments of the parse under way (lark calls back on ignored terminals too)."""

    tokens: list[Token]

    def __init__(self) -> None:
        self.tokens = []

    def add(self, tok: Token) -> Token:
        self.tokens.append(tok)
        return tok


_comment_sink = _CommentSink()


class _Callbacks:
    """What lark calls on each reduction: the rule's method on the builder of the parse under way."""

    def __init__(self) -> None:
        self.builder: _Builder | None = None

    def __getattr__(self, rule: str) -> Any:
        if rule.startswith("_") or not callable(getattr(_Builder, rule, None)):
            raise AttributeError(rule)  # lark builds (and inlines) its own helper rules

        method = getattr(_Builder, rule)

        def reduce(children: list[Any]) -> Any:
            assert self.builder is not None
            return self.builder.build(rule, method, children)

        return reduce


_callbacks = _Callbacks()
_parse_lock = threading.Lock()  # one parser, one current builder: parses (e.g. teach's repair thread) take turns


@functools.cache
def _parser() -> Lark:
    return Lark(
        grammar_text(),
        parser="lalr",
        lexer="contextual",
        keep_all_tokens=True,
        maybe_placeholders=True,
        lexer_callbacks={"COMMENT": _comment_sink.add},
        transformer=_callbacks,
    )


class Lines:
    """Line and column (from 1) of each offset of a text, where `\n`, `\r\n` and a lone `\r` each end a
    line. lark counts only `\n`; positions come from here, so all three give the same line numbers."""

    def __init__(self, text: str) -> None:
        self.starts = [0, *(m.end() for m in LINE_BREAK.finditer(text))]

    def at(self, pos: int) -> tuple[int, int]:
        i = bisect.bisect_right(self.starts, pos) - 1
        return i + 1, pos - self.starts[i] + 1

    def start_of_line(self, pos: int) -> int:
        return self.starts[bisect.bisect_right(self.starts, pos) - 1]

    def span(self, file: str, start: int, end: int) -> Span:
        (line, col), (end_line, end_col) = self.at(start), self.at(end)
        return Span(file, line, col, end_line, end_col, start, end)


class _SpanMaker:
    def __init__(self, file: str, text: str) -> None:
        self.file = file
        self.lines = Lines(text)

    def token(self, tok: Token) -> Span:
        start = tok.start_pos or 0
        end = tok.end_pos if tok.end_pos is not None else start + len(tok)
        return self.lines.span(self.file, start, end)


class _TooDeep(Exception):
    """Raised from a reduction that nests past MAX_DEPTH: the parse stops there, with this diagnostic."""

    def __init__(self, diagnostic: Diagnostic) -> None:
        super().__init__(diagnostic.message)
        self.diagnostic = diagnostic


# Tokens that carry a value; the others (keywords, punctuation) only delimit and are dropped, except the
# operator tokens of the rules named in _OPERATOR_RULES.
_VALUE_TOKENS = frozenset({"NAME", "STRING", "INT", "NUMBER", "UNIT", "DIMVAR", "SIGNED_INT"})
_OPERATOR_TOKENS = frozenset({"OR", "AND", "CMP", "PLUS", "MINUS", "STAR", "SLASH", "CARET", "BANG"})
_OPERATOR_RULES = frozenset({"bin_op", "un_op", "neg_literal"})


class _Builder:
    """One method per grammar rule, each building the AST class of the same name.

    The LALR parser calls them as it reduces (no parse tree is built, and nothing recurses, however deep
    the nesting). It keeps every token and tracks no positions (lark's position tracking costs 40% of the
    parse): each node's span runs from its first token to its last, keywords and `;` included.
    """

    def __init__(self, file: str, text: str) -> None:
        self.s = _SpanMaker(file, text)
        self.errors: list[Diagnostic] = []
        self.height: dict[int, int] = {}  # id of each node built → the height of its subtree

    def _not_keyword(self, tok: Token) -> None:
        # The contextual lexer reads a keyword as a name where no keyword fits (`param when: …`); refuse it.
        if str(tok) in KEYWORDS:
            self.errors.append(error("syntax", f"{str(tok)!r} is a keyword and cannot be used as a name",
                                     self.s.token(tok), "rename it, e.g. to " + repr(f"{tok}_")))

    def build(self, rule: str, method: Any, children: list[Any]) -> Any:
        keep = _OPERATOR_TOKENS if rule in _OPERATOR_RULES else _VALUE_TOKENS
        parts = [c for c in children
                 if not isinstance(c, Token) or c.type in _VALUE_TOKENS or c.type in keep]
        node = method(self, self._span(children), parts)
        # Heights are counted bottom-up as lark reduces, so the first node past the limit stops the parse
        # before anything deeper is built (a 100,000-level chain costs 3,000 reductions, not 100,000).
        height = 1 + max((self.height.get(id(c), 0) for c in children if c is not None and not isinstance(c, str)),
                         default=0)
        self.height[id(node)] = height
        if height > MAX_DEPTH:
            raise _TooDeep(error("too-deep", f"this expression nests more than {MAX_DEPTH} levels deep",
                                 self._span(children),
                                 "each operator of a chain, each parenthesis and each unary `-` or `!` is a level",
                                 "split it, e.g. into several `to` lines"))
        return node

    def _span(self, children: list[Any]) -> Span:
        # From the first child's start to the last child's end; placeholders (None) and the exponent text
        # of `unit_pow` carry no position.
        first = last = None
        for c in children:
            if (c is not None and not isinstance(c, str)) or isinstance(c, Token):
                first = c
                break
        for c in reversed(children):
            if (c is not None and not isinstance(c, str)) or isinstance(c, Token):
                last = c
                break
        if first is None or last is None:
            return Span(self.s.file, 0, 0, 0, 0)
        a = self.s.token(first) if isinstance(first, Token) else first.span
        b = a if last is first else (self.s.token(last) if isinstance(last, Token) else last.span)
        return Span(self.s.file, a.line, a.col, b.end_line, b.end_col, a.start_pos, b.end_pos)

    def unit_exponent(self, span: Span, children: list[Token]) -> str:
        return "/".join(str(c) for c in children)  # `2`, `-1`, or `(1/2)` without its parentheses

    def unit_atom(self, span: Span, children: list[Any]) -> ast.UnitExpr:
        inner: ast.UnitExpr = children[0]  # `( unit_expr )`
        return inner

    # --- declarations
    def start(self, span: Span, children: list[Any]) -> tuple[ast.Decl, ...]:
        return tuple(children)

    def ident(self, span: Span, children: list[Token]) -> ast.Ident:
        self._not_keyword(children[0])
        return ast.Ident(str(children[0]), self.s.token(children[0]))

    def use(self, span: Span, children: list[Token]) -> ast.Use:
        tok = children[0]
        if tok.type == "STRING":
            return ast.Use(str(tok)[1:-1], True, span)
        return ast.Use(str(tok), False, span)

    def domain_decl(self, span: Span, children: list[ast.Ident]) -> ast.DomainDecl:
        return ast.DomainDecl(children[0], span)

    def action_decl(self, span: Span, children: list[ast.Ident]) -> ast.ActionDecl:
        return ast.ActionDecl(tuple(children), span)

    def input_decl(self, span: Span, children: list[Any]) -> ast.InputDecl:
        size = next((c for c in children if isinstance(c, Token) and c.type == "INT"), None)
        return ast.InputDecl(children[0], None if size is None else self._array_size(size), children[-1], span)

    def _array_size(self, tok: Token) -> int:
        digits = str(tok).lstrip("0") or "0"
        # Compare digit counts first: int() refuses a string of more than 4,300 digits (a ValueError).
        if len(digits) > len(str(MAX_ARRAY_SIZE)) or int(digits) > MAX_ARRAY_SIZE:
            self.errors.append(error("bad-index", f"an input array has at most {MAX_ARRAY_SIZE} elements",
                                     self.s.token(tok)))
            return MAX_ARRAY_SIZE
        return int(digits)

    def param_decl(self, span: Span, children: list[Any]) -> ast.ParamDecl:
        name, unit, default = children
        return ast.ParamDecl(name, unit, default, span)

    def neg_literal(self, span: Span, children: list[Any]) -> ast.UnOp:
        return ast.UnOp("-", children[1], span)

    def fn_param(self, span: Span, children: list[Any]) -> ast.FnParam:
        return ast.FnParam(children[0], children[1], span)

    def fn_decl(self, span: Span, children: list[Any]) -> ast.FnDecl:
        name, *params, ret, body = children
        return ast.FnDecl(name, tuple(p for p in params if p is not None), ret, body, span)

    def extern_fn(self, span: Span, children: list[Any]) -> ast.ExternFn:
        name, *params, ret = children
        return ast.ExternFn(name, tuple(p for p in params if p is not None), ret, span)

    def from_block(self, span: Span, children: list[Any]) -> ast.FromBlock:
        sources = tuple(c for c in children if isinstance(c, ast.Ident))
        rules = tuple(c for c in children if isinstance(c, ast.Rule))
        return ast.FromBlock(sources, rules, span)

    def rule(self, span: Span, children: list[Any]) -> ast.Rule:
        return ast.Rule(children[0], children[1], span)

    # --- claims for `idipsc verify`
    def assume_decl(self, span: Span, children: list[Any]) -> ast.AssumeDecl:
        return ast.AssumeDecl(children[0], span)

    def property_decl(self, span: Span, children: list[Any]) -> ast.PropertyDecl:
        name, sources, mode, target, pred = children
        return ast.PropertyDecl(name, sources or (), mode, target, pred, span)

    def property_sources(self, span: Span, children: list[ast.Ident]) -> tuple[ast.Ident, ...]:
        return tuple(children)

    def never_mode(self, span: Span, children: list[Any]) -> str:
        return "never"

    def always_mode(self, span: Span, children: list[Any]) -> str:
        return "always"

    # --- types and units
    def num_type(self, span: Span, children: list[Any]) -> ast.NumType:
        return ast.NumType(children[0] if children else None, span)

    def vec_type(self, span: Span, children: list[Any]) -> ast.VecType:
        return ast.VecType(children[0] if children else None, span)

    def bool_type(self, span: Span, children: list[Any]) -> ast.BoolType:
        return ast.BoolType(span)

    def unit_sym(self, span: Span, children: list[Token]) -> ast.UnitSym:
        return ast.UnitSym(str(children[0]), self.s.token(children[0]))

    def dim_var(self, span: Span, children: list[Token]) -> ast.DimVar:
        return ast.DimVar(str(children[0])[1:], self.s.token(children[0]))

    def unit_one(self, span: Span, children: list[Any]) -> ast.UnitOne:
        return ast.UnitOne(span)

    def unit_mul(self, span: Span, children: list[Any]) -> ast.UnitMul:
        return ast.UnitMul(children[0], children[1], span)

    def unit_div(self, span: Span, children: list[Any]) -> ast.UnitDiv:
        return ast.UnitDiv(children[0], children[1], span)

    def unit_pow(self, span: Span, children: list[Any]) -> ast.UnitPow:
        return ast.UnitPow(children[0], children[1], span)

    # --- expressions
    def bin_op(self, span: Span, children: list[Any]) -> ast.BinOp:
        left, op, right = children
        return ast.BinOp(str(op), left, right, span)

    def un_op(self, span: Span, children: list[Any]) -> ast.UnOp:
        return ast.UnOp(str(children[0]), children[1], span)

    def field(self, span: Span, children: list[Any]) -> ast.Field:
        return ast.Field(children[0], str(children[1]), span)

    def index(self, span: Span, children: list[Any]) -> ast.Index:
        return ast.Index(children[0], children[1], span)

    def true(self, span: Span, children: list[Any]) -> ast.Bool:
        return ast.Bool(True, span)

    def false(self, span: Span, children: list[Any]) -> ast.Bool:
        return ast.Bool(False, span)

    def name(self, span: Span, children: list[Token]) -> ast.Name:
        self._not_keyword(children[0])
        return ast.Name(str(children[0]), self.s.token(children[0]))

    def hole(self, span: Span, children: list[Any]) -> ast.Hole:
        return ast.Hole(span)

    def paren(self, span: Span, children: list[Any]) -> ast.Paren:
        return ast.Paren(children[0], span)

    def call(self, span: Span, children: list[Any]) -> ast.Call:
        func, *args = children
        return ast.Call(str(func), tuple(a for a in args if a is not None), span)

    def vec_lit(self, span: Span, children: list[Any]) -> ast.VecLit:
        return ast.VecLit(children[0], children[1], span)

    def literal(self, span: Span, children: list[Token | None]) -> ast.Num:
        number, unit = children
        assert number is not None
        return ast.Num(str(number), None if unit is None else str(unit), span)


def _describe(tok: Token) -> str:
    if tok.type == "$END":
        return "end of file"
    return repr(str(tok))


def _expected(names: set[str] | frozenset[str]) -> str:
    shown = sorted({_TERMINAL_NAMES.get(n, repr(n.lower()) if n.isupper() else n) for n in names})
    if len(shown) > 6:
        shown = [*shown[:6], "…"]
    return ", ".join(shown)


def _position(exc: UnexpectedInput, text: str) -> int:
    """The offset lark reports the error at (the end of the text if it gives none)."""
    pos = exc.token.start_pos if isinstance(exc, UnexpectedToken) else exc.pos_in_stream
    return pos if isinstance(pos, int) and 0 <= pos <= len(text) else len(text)


def _syntax_diagnostic(exc: UnexpectedInput, file: str, text: str) -> Diagnostic:
    lines = Lines(text)
    pos = _position(exc, text)
    line, col = lines.at(pos)
    if isinstance(exc, UnexpectedCharacters):
        char = text[pos] if 0 <= pos < len(text) else "?"
        span = Span(file, line, col, line, col + 1, pos, pos + 1)
        return error("unknown-token", f"unexpected character {char!r}", span,
                     f"expected {_expected(exc.allowed)}" if exc.allowed else "no token starts here")
    if isinstance(exc, UnexpectedToken):
        tok = exc.token
        width = max(1, len(str(tok))) if tok.type != "$END" else 1
        span = Span(file, line, col, line, col + width, pos, pos + width)
        expected = set(exc.expected)
        notes = [f"expected {_expected(expected)}"]
        if "SEMICOLON" in expected:
            end = _end_of_code_before(text, lines, pos)
            if end is not None and end[0] < line:  # the `;` is missing at the end of an earlier line
                return error("syntax", "missing ';'", Span(file, end[0], end[1], end[0], end[1] + 1),
                             f"a declaration or `to` line ends with ';' (the next line starts with {_describe(tok)})")
            notes.append("a declaration or `to` line ends with ';'")
        return error("syntax", f"unexpected {_describe(tok)}", span, *notes)
    if isinstance(exc, UnexpectedEOF):
        span = Span(file, line, col, line, col + 1, pos, pos)
        return error("syntax", "unexpected end of file", span, f"expected {_expected(set(exc.expected))}")
    return error("syntax", (str(exc).splitlines() or ["syntax error"])[0], Span(file, line, col, line, col + 1))


def _end_of_code_before(text: str, lines: Lines, pos: int) -> tuple[int, int] | None:
    """(line, column just after) the last code character before `pos`, skipping blanks and // comments."""
    i = pos
    while i > 0:
        i -= 1
        if text[i].isspace():
            continue
        comment = text.find("//", lines.start_of_line(i), i + 1)
        if comment != -1:  # inside a line comment: continue before it
            i = comment
            continue
        line, col = lines.at(i)
        return line, col + 1
    return None


@functools.lru_cache(maxsize=128)
def parse_module(text: str, file: str = "<string>") -> ast.Module:
    """Parse one file's text. Raises ProgramError with a syntax diagnostic on bad input.

    Cached: the AST is immutable, and repair and synthesis compile the same stdlib modules again and again.
    """
    builder = _Builder(file, text)
    with _parse_lock:
        _comment_sink.tokens = []
        _callbacks.builder = builder
        try:
            decls = cast(tuple[ast.Decl, ...], _parser().parse(text))
        except UnexpectedInput as exc:
            raise ProgramError(_syntax_diagnostic(exc, file, text)) from None
        except _TooDeep as exc:
            raise ProgramError(exc.diagnostic) from None
        finally:
            comments: list[Token] = _comment_sink.tokens
            _comment_sink.tokens = []
            _callbacks.builder = None
    if builder.errors:
        raise ProgramError(builder.errors)
    kept = tuple(ast.Comment(str(c), builder.s.token(c)) for c in comments)
    return ast.Module(decls, kept, file)
