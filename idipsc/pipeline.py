"""The compiler pipeline in one place: the ordered, named stages from text to the typed IR."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from idipsc import ir
from idipsc.diagnostics import INPUT_FILE_CODES, Diagnostic, InputFileError, ProgramError, error
from idipsc.dims import Lowered, ir_children, lower
from idipsc.recursion import deep_recursion
from idipsc.resolve import Resolved, resolve_file
from idipsc.span import Span

# The stages `--dump-after` can name, in order.
STAGES = ("parse", "resolve", "lower")

@dataclass
class Compilation:
    """Everything `check` knows about one file: its modules, its IR (if it checks), and its diagnostics."""

    path: str
    resolved: Resolved
    lowered: Lowered | None
    diagnostics: list[Diagnostic] = field(default_factory=list)

    @property
    def policy(self) -> ir.Policy | None:
        return None if self.lowered is None else self.lowered.policy

    @property
    def ok(self) -> bool:
        return not any(d.is_error for d in self.diagnostics)

    @property
    def sources(self) -> dict[str, str]:
        return self.resolved.sources

    @property
    def unreadable(self) -> bool:
        """Whether a program file (this one or one it uses) could not be read as text: exit 3, not 1."""
        return any(d.code in INPUT_FILE_CODES for d in self.diagnostics)


def _too_deep(path: str | Path) -> Diagnostic:
    # The parser's and the checker's depth limits keep every pass within the recursion limit; this is the
    # net under them, so that even a pass that recursed more than its share ends in a diagnostic.
    return error("too-deep", "the program nests too deeply to compile", Span(str(path), 1, 1, 1, 2))


def compile_file(path: str | Path, text: str | None = None) -> Compilation:
    """Parse, resolve and check a file (or `text` standing for it); never raises on a bad program."""
    with deep_recursion():
        try:
            resolved = resolve_file(path, text)
        except RecursionError:
            resolved = Resolved(root=None)
            resolved.diagnostics.append(_too_deep(path))
            return Compilation(str(path), resolved, None, list(resolved.diagnostics))
        diags = list(resolved.diagnostics)
        lowered = None
        if resolved.root is not None:
            try:
                lowered = lower(resolved)
            except RecursionError:
                diags.append(_too_deep(path))
            else:
                diags.extend(lowered.diagnostics)
    diags.sort(key=lambda d: (d.span.file, d.span.line, d.span.col) if d.span else ("", 0, 0))
    return Compilation(str(path), resolved, lowered, diags)


def load_policy(path: str | Path, *, allow_holes: bool = False) -> tuple[ir.Policy, Compilation]:
    """The checked policy of a file, or ProgramError carrying its diagnostics."""
    comp = compile_file(path)
    if not comp.ok or comp.policy is None:
        errors = [d for d in comp.diagnostics if d.is_error] or [error("syntax", f"{path}: no program", None)]
        raise (InputFileError if comp.unreadable else ProgramError)(errors)
    if not allow_holes and comp.lowered is not None and (comp.lowered.pred_holes or comp.lowered.param_holes):
        raise ProgramError(error("has-holes", f"{path} has holes (`??`); fill them with `idipsc synth` first",
                                 _first_hole(comp.policy)))
    return comp.policy, comp


def _first_hole(policy: ir.Policy) -> Span | None:
    """Where the first hole stands in the source (a param hole's `??` or declaration, else a predicate's)."""
    spans = [p.span for p in policy.params if p.default is None]
    for rule in policy.rules:
        stack: list[ir.Expr] = [rule.pred]
        while stack:
            e = stack.pop()
            if isinstance(e, ir.PredHole):
                spans.append(e.span)
            stack.extend(ir_children(e))
    placed = [s for s in spans if s.line >= 1]
    return min(placed, key=lambda s: (s.file, s.line, s.col)) if placed else None
