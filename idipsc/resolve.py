"""Load a file and everything it `use`s, and build one symbol table; report use cycles and duplicates."""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from idipsc import ast
from idipsc.diagnostics import Diagnostic, ProgramError, error
from idipsc.fileio import SourceError, read_source
from idipsc.parse import Lines, parse_module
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


def suggest(name: str, candidates: list[str]) -> str | None:
    """The candidate closest to a misspelt `name`, if one is close. difflib compares with every candidate,
    so a file of thousands of names (or a name of thousands of letters) gets no suggestion rather than a
    quadratic wait."""
    if len(candidates) > 500 or len(name) > 100:
        return None
    close = difflib.get_close_matches(name, candidates, n=1)
    return close[0] if close else None


def source_diagnostic(exc: SourceError, path: str, use_span: Span | None) -> Diagnostic:
    """A file that cannot be read as text: at its first bad byte (not UTF-8), else at the `use` naming it
    (or, for a file named on the command line, with the file as the location)."""
    related = () if use_span is None else (("used here", use_span),)
    if exc.code == "bad-encoding" and exc.offset is not None:
        line, col = Lines(exc.before).at(len(exc.before))
        span = Span(path, line, col, line, col + 1, len(exc.before), len(exc.before) + 1)
        return Diagnostic("bad-encoding", exc.message, span, (".asp files are UTF-8 text",), related=related)
    if use_span is None:
        return Diagnostic(exc.code, exc.message, None, location=path)
    if not exc.regular:  # `use "dir";`, `use "/dev/zero";`: the `use` names no program file
        return error("use-not-found", exc.message, use_span)
    return error(exc.code, exc.message, use_span)


def _target(base: Path, written: str) -> tuple[Path | None, str | None]:
    """The resolved path a `use "…"` names, or why it names none (a symlink loop, a NUL byte, …)."""
    try:
        return (base.parent / written).resolve(), None
    except RuntimeError:  # Python 3.11 reports a symlink loop so (3.13: OSError)
        return None, f"cannot follow {written!r}: its symlinks form a loop"
    except (OSError, ValueError) as exc:
        return None, f"cannot follow {written!r}: {exc}"


class _Loader:
    def __init__(self) -> None:
        self.out = Resolved(root=None)
        self.loaded: set[str] = set()
        self.stack: list[str] = []
        self.domains: list[tuple[str, str]] = []  # (module key, domain name)

    def load(self, key: str, path: Path, text: str | None, use_span: Span | None, written: str = ""
             ) -> ast.Module | None:
        if key in self.stack:
            self.out.diagnostics.append(self._cycle(key, use_span, written))
            return None
        if key in self.loaded:
            return None
        if text is None:
            text = self._read(path, use_span)
            if text is None:
                self.loaded.add(key)  # said once, however often it is used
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
                    self._use_path(path, decl)
                else:
                    self._use_stdlib(decl.target, decl.span)
        self.stack.pop()
        for decl in module.decls:
            if isinstance(decl, ast.DomainDecl):
                self.domains.append((key, decl.name.name))
        self.out.modules.append(module)
        return module

    def _read(self, path: Path, use_span: Span | None) -> str | None:
        try:
            return read_source(path)
        except FileNotFoundError:
            self.out.diagnostics.append(error("use-not-found", f"no file {str(path)!r}", use_span))
        except SourceError as exc:
            self.out.diagnostics.append(source_diagnostic(exc, str(path), use_span))
            if exc.code == "bad-encoding":
                self.out.sources[str(path)] = exc.before  # the text up to the bad byte, for its caret line
        except OSError as exc:
            self.out.diagnostics.append(error("use-not-found", f"cannot read {str(path)!r}: {exc.strerror or exc}",
                                              use_span))
        return None

    def _use_path(self, user: Path, decl: ast.Use) -> None:
        target, problem = _target(user, decl.target)
        if target is None:
            self.out.diagnostics.append(error("use-not-found", problem or f"cannot follow {decl.target!r}",
                                              decl.span))
            return
        self.load(str(target), target, None, decl.span, decl.target)

    def _cycle(self, key: str, use_span: Span | None, written: str) -> Diagnostic:
        chain = " -> ".join(Path(k).name for k in [*self.stack[self.stack.index(key):], key])
        notes = ["remove one of the `use` declarations in the cycle"]
        if written and Path(written).name != Path(key).name:
            notes.append(f"{written!r} is {Path(key).name} (through a symbolic link or another path)")
        return error("use-cycle", f"`use` cycle: {chain}", use_span, *notes)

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
    actions = out.actions  # once: a file may name thousands of unknown actions
    for module in out.modules:
        for decl in module.decls:
            if not isinstance(decl, ast.FromBlock):
                continue
            for ident in [*decl.sources, *(r.target for r in decl.rules)]:
                sym = out.symbols.get(ident.name)
                if sym is None:
                    known = ", ".join(actions[:20]) + (", …" if len(actions) > 20 else "") or "none declared"
                    close = suggest(ident.name, actions)
                    out.diagnostics.append(error("unknown-action", f"unknown action {ident.name!r}", ident.span,
                                                 *([f"did you mean {close!r}?"] if close else []),
                                                 f"actions: {known}"))
                elif sym.kind != "action":
                    out.diagnostics.append(error("unknown-action", f"{ident.name!r} is {sym.kind}, not an action",
                                                 ident.span))


def _root_key(p: Path, text: str | None) -> str:
    """The key of the file checked: its resolved path (so a `use` of it back is a cycle), else as given."""
    try:
        return str(p.resolve()) if text is None or p.exists() else str(p)
    except (RuntimeError, OSError, ValueError):  # a symlink loop, a NUL byte: it is read as given, and fails
        return str(p)


def resolve_file(path: str | Path, text: str | None = None) -> Resolved:
    """Load `path` (or the given text standing for it) with everything it uses, and resolve names."""
    p = Path(path)
    loader = _Loader()
    key = _root_key(p, text)
    root = loader.load(key, p, text, None)
    out = loader.out
    out.root = root
    own = [name for k, name in loader.domains if k == key]
    used = [name for k, name in loader.domains if k != key and name != PRELUDE]
    out.domain_name = own[0] if own else (used[0] if len(used) == 1 else p.stem)
    _collect(out)
    _check_actions(out)
    _check_properties(out)
    return out


def _check_properties(out: Resolved) -> None:
    """The actions a `property` names must be declared, and two properties cannot share a name (properties
    have their own name space: they are not values, so `property near: …` beside `param near` is fine)."""
    actions = out.actions
    first: dict[str, Span] = {}
    for module in out.modules:
        for decl in module.decls:
            if not isinstance(decl, ast.PropertyDecl):
                continue
            if decl.name.name in first:
                out.diagnostics.append(Diagnostic("duplicate", f"property {decl.name.name!r} is declared twice",
                                                  decl.name.span,
                                                  related=(("first declared here", first[decl.name.name]),)))
            first.setdefault(decl.name.name, decl.name.span)
            for ident in [*decl.sources, decl.target]:
                sym = out.symbols.get(ident.name)
                if sym is not None and sym.kind == "action":
                    continue
                close = suggest(ident.name, actions)
                what = (f"unknown action {ident.name!r}" if sym is None
                        else f"{ident.name!r} is {sym.kind}, not an action")
                out.diagnostics.append(error("unknown-action", what, ident.span,
                                             *([f"did you mean {close!r}?"] if close else []),
                                             "actions: " + (", ".join(actions[:20]) or "none declared")))
