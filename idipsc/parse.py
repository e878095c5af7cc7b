"""Text → surface AST. The only module that sees lark trees; deep nesting never recurses in Python."""

from __future__ import annotations

import functools
import threading
from typing import Any, cast

from lark import Lark, Token
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from idipsc import ast
from idipsc.diagnostics import Diagnostic, ProgramError, error
from idipsc.resources import grammar_text
from idipsc.span import Span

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


class _SpanMaker:
    def __init__(self, file: str) -> None:
        self.file = file

    def token(self, tok: Token) -> Span:
        line = tok.line or 0
        col = tok.column or 0
        return Span(
            self.file,
            line,
            col,
            tok.end_line or line,
            tok.end_column or col + len(tok),
            tok.start_pos or 0,
            tok.end_pos or 0,
        )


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

    def __init__(self, file: str) -> None:
        self.s = _SpanMaker(file)
        self.errors: list[Diagnostic] = []

    def _not_keyword(self, tok: Token) -> None:
        # The contextual lexer reads a keyword as a name where no keyword fits (`param when: …`); refuse it.
        if str(tok) in KEYWORDS:
            self.errors.append(error("syntax", f"{str(tok)!r} is a keyword and cannot be used as a name",
                                     self.s.token(tok), "rename it, e.g. to " + repr(f"{tok}_")))

    def build(self, rule: str, method: Any, children: list[Any]) -> Any:
        keep = _OPERATOR_TOKENS if rule in _OPERATOR_RULES else _VALUE_TOKENS
        parts = [c for c in children
                 if not isinstance(c, Token) or c.type in _VALUE_TOKENS or c.type in keep]
        return method(self, self._span(children), parts)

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
        return ast.InputDecl(children[0], None if size is None else int(size), children[-1], span)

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


def _syntax_diagnostic(exc: UnexpectedInput, file: str, text: str) -> Diagnostic:
    line = exc.line if isinstance(exc.line, int) and exc.line > 0 else text.count("\n") + 1
    col = exc.column if isinstance(exc.column, int) and exc.column > 0 else 1
    if isinstance(exc, UnexpectedCharacters):
        pos = exc.pos_in_stream if isinstance(exc.pos_in_stream, int) else 0
        char = text[pos] if 0 <= pos < len(text) else "?"
        span = Span(file, line, col, line, col + 1, pos, pos + 1)
        return error("unknown-token", f"unexpected character {char!r}", span,
                     f"expected {_expected(exc.allowed)}" if exc.allowed else "no token starts here")
    if isinstance(exc, UnexpectedToken):
        tok = exc.token
        width = max(1, len(str(tok))) if tok.type != "$END" else 1
        span = Span(file, line, col, line, col + width)
        expected = set(exc.expected)
        notes = [f"expected {_expected(expected)}"]
        if "SEMICOLON" in expected:
            end = _end_of_code_before(text, tok.start_pos if isinstance(tok.start_pos, int) else len(text))
            if end is not None and end[0] < line:  # the `;` is missing at the end of an earlier line
                return error("syntax", "missing ';'", Span(file, end[0], end[1], end[0], end[1] + 1),
                             f"a declaration or `to` line ends with ';' (the next line starts with {_describe(tok)})")
            notes.append("a declaration or `to` line ends with ';'")
        return error("syntax", f"unexpected {_describe(tok)}", span, *notes)
    if isinstance(exc, UnexpectedEOF):
        span = Span(file, line, col, line, col + 1)
        return error("syntax", "unexpected end of file", span, f"expected {_expected(set(exc.expected))}")
    return error("syntax", str(exc).splitlines()[0], Span(file, line, col, line, col + 1))


def _end_of_code_before(text: str, pos: int) -> tuple[int, int] | None:
    """(line, column just after) the last code character before `pos`, skipping blanks and // comments."""
    i = pos
    while i > 0:
        i -= 1
        if text[i].isspace():
            continue
        line_start = text.rfind("\n", 0, i) + 1
        comment = text.find("//", line_start, i + 1)
        if comment != -1:  # inside a line comment: continue before it
            i = comment
            continue
        return text.count("\n", 0, i) + 1, i - line_start + 2
    return None


@functools.lru_cache(maxsize=128)
def parse_module(text: str, file: str = "<string>") -> ast.Module:
    """Parse one file's text. Raises ProgramError with a syntax diagnostic on bad input.

    Cached: the AST is immutable, and repair and synthesis compile the same stdlib modules again and again.
    """
    builder = _Builder(file)
    with _parse_lock:
        _comment_sink.tokens = []
        _callbacks.builder = builder
        try:
            decls = cast(tuple[ast.Decl, ...], _parser().parse(text))
        except UnexpectedInput as exc:
            raise ProgramError(_syntax_diagnostic(exc, file, text)) from None
        finally:
            comments: list[Token] = _comment_sink.tokens
            _comment_sink.tokens = []
            _callbacks.builder = None
    if builder.errors:
        raise ProgramError(builder.errors)
    kept = tuple(ast.Comment(str(c), builder.s.token(c)) for c in comments)
    return ast.Module(decls, kept, file)
