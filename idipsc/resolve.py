"""Load a file and everything it `use`s, and build one symbol table; report use cycles and duplicates."""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from idipsc import ast
from idipsc.diagnostics import Diagnostic, ProgramError, error
from idipsc.parse import parse_module
from idipsc.resources import stdlib_path
from idipsc.span import Span

SymbolKind = Literal["action", "input", "param", "fn", "extern"]
PRELUDE = "prelude"


@dataclass(frozen=True, slots=True)
class Symbol:
    kind: SymbolKind
    name: str
    decl: ast.ActionDecl | ast.InputDecl | ast.ParamDecl | ast.FnDecl | ast.ExternFn
    span: Span  # the name's own position


@dataclass
class Resolved:
    """A program with all its modules loaded: symbols in declaration order, and what went wrong."""

    root: ast.Module | None
    modules: list[ast.Module] = field(default_factory=list)  # dependencies before their users
    symbols: dict[str, Symbol] = field(default_factory=dict)
    domain_name: str = "anonymous"
    sources: dict[str, str] = field(default_factory=dict)
    diagnostics: list[Diagnostic] = field(default_factory=list)

    def of_kind(self, kind: SymbolKind) -> list[Symbol]:
        return [s for s in self.symbols.values() if s.kind == kind]

    @property
    def actions(self) -> list[str]:
        return [s.name for s in self.of_kind("action")]


class _Loader:
    def __init__(self) -> None:
        self.out = Resolved(root=None)
        self.loaded: set[str] = set()
        self.stack: list[str] = []
        self.domains: list[tuple[str, str]] = []  # (module key, domain name)

    def load(self, key: str, path: Path, text: str | None, use_span: Span | None) -> ast.Module | None:
        if key in self.stack:
            chain = " -> ".join(Path(k).name for k in [*self.stack[self.stack.index(key):], key])
            self.out.diagnostics.append(error("use-cycle", f"`use` cycle: {chain}", use_span,
                                              "remove one of the `use` declarations in the cycle"))
            return None
        if key in self.loaded:
            return None
        if text is None:
            try:
                text = path.read_text(encoding="utf-8")
            except FileNotFoundError:
                self.out.diagnostics.append(error("use-not-found", f"no file {str(path)!r}", use_span))
                return None
            except (OSError, UnicodeDecodeError) as exc:
                self.out.diagnostics.append(error("use-not-found", f"cannot read {str(path)!r}: {exc}", use_span))
                return None
        is_stdlib = use_span is not None and key == _stdlib_key(path.stem)
        display = f"<stdlib>/{path.name}" if is_stdlib else str(path)
        self.out.sources[display] = text
        try:
            module = parse_module(text, display)
        except ProgramError as exc:
            self.out.diagnostics.extend(exc.diagnostics)
            self.loaded.add(key)
            return None
        self.loaded.add(key)
        self.stack.append(key)
        if key != _stdlib_key(PRELUDE):
            self._use_stdlib(PRELUDE, None)
        for decl in module.decls:
            if isinstance(decl, ast.Use):
                if decl.is_path:
                    target = (path.parent / decl.target).resolve()
                    self.load(str(target), target, None, decl.span)
                else:
                    self._use_stdlib(decl.target, decl.span)
        self.stack.pop()
        for decl in module.decls:
            if isinstance(decl, ast.DomainDecl):
                self.domains.append((key, decl.name.name))
        self.out.modules.append(module)
        return module

    def _use_stdlib(self, name: str, span: Span | None) -> None:
        path = stdlib_path(name)
        if not path.is_file():
            self.out.diagnostics.append(error("use-not-found", f"no stdlib module {name!r}", span,
                                              "stdlib modules: " + ", ".join(_stdlib_names())))
            return
        self.load(_stdlib_key(name), path, None, span if span is not None else _BUILTIN_USE)


_BUILTIN_USE = Span("<builtin>", 0, 0, 0, 0)


def _stdlib_key(name: str) -> str:
    """Modules are keyed by resolved path, so a stdlib file checked by its own path is not loaded twice."""
    return str(stdlib_path(name).resolve())


def _stdlib_names() -> list[str]:
    folder = stdlib_path(PRELUDE).parent
    return sorted(p.stem for p in folder.glob("*.asp"))


def _declare(out: Resolved, sym: Symbol) -> None:
    first = out.symbols.get(sym.name)
    if first is not None:
        out.diagnostics.append(
            Diagnostic("duplicate", f"{sym.name!r} is declared twice", sym.span,
                       (f"first declared as {'an' if first.kind in ('action', 'input', 'extern') else 'a'} "
                        f"{first.kind}",),
                       related=(("first declared here", first.span),))
        )
        return
    out.symbols[sym.name] = sym


def _collect(out: Resolved) -> None:
    for module in out.modules:
        for decl in module.decls:
            match decl:
                case ast.ActionDecl(names=names):
                    for ident in names:
                        _declare(out, Symbol("action", ident.name, decl, ident.span))
                case ast.InputDecl(name=ident):
                    _declare(out, Symbol("input", ident.name, decl, ident.span))
                case ast.ParamDecl(name=ident):
                    _declare(out, Symbol("param", ident.name, decl, ident.span))
                case ast.FnDecl(name=ident):
                    _declare(out, Symbol("fn", ident.name, decl, ident.span))
                case ast.ExternFn(name=ident):
                    _declare(out, Symbol("extern", ident.name, decl, ident.span))
                case ast.Use() | ast.DomainDecl() | ast.FromBlock():
                    pass


def _check_actions(out: Resolved) -> None:
    for module in out.modules:
        for decl in module.decls:
            if not isinstance(decl, ast.FromBlock):
                continue
            for ident in [*decl.sources, *(r.target for r in decl.rules)]:
                sym = out.symbols.get(ident.name)
                if sym is None:
                    known = ", ".join(out.actions) or "none declared"
                    close = difflib.get_close_matches(ident.name, out.actions, n=1)
                    out.diagnostics.append(error("unknown-action", f"unknown action {ident.name!r}", ident.span,
                                                 *([f"did you mean {close[0]!r}?"] if close else []),
                                                 f"actions: {known}"))
                elif sym.kind != "action":
                    out.diagnostics.append(error("unknown-action", f"{ident.name!r} is {sym.kind}, not an action",
                                                 ident.span))


def resolve_file(path: str | Path, text: str | None = None) -> Resolved:
    """Load `path` (or the given text standing for it) with everything it uses, and resolve names."""
    p = Path(path)
    loader = _Loader()
    key = str(p.resolve()) if text is None or p.exists() else str(p)
    root = loader.load(key, p, text, None)
    out = loader.out
    out.root = root
    own = [name for k, name in loader.domains if k == key]
    used = [name for k, name in loader.domains if k != key and name != PRELUDE]
    out.domain_name = own[0] if own else (used[0] if len(used) == 1 else p.stem)
    _collect(out)
    _check_actions(out)
    return out
