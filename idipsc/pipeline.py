"""The compiler pipeline in one place: the ordered, named stages from text to the typed IR."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from idipsc import ir
from idipsc.diagnostics import Diagnostic, ProgramError, error
from idipsc.dims import Lowered, lower
from idipsc.recursion import deep_recursion
from idipsc.resolve import Resolved, resolve_file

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


def compile_file(path: str | Path, text: str | None = None) -> Compilation:
    """Parse, resolve and check a file (or `text` standing for it); never raises on a bad program."""
    with deep_recursion():
        try:
            resolved = resolve_file(path, text)
        except RecursionError:
            span = None
            resolved = Resolved(root=None)
            resolved.diagnostics.append(error("syntax", "the program nests too deeply to compile", span))
            return Compilation(str(path), resolved, None, list(resolved.diagnostics))
        diags = list(resolved.diagnostics)
        lowered = None
        if resolved.root is not None:
            try:
                lowered = lower(resolved)
            except RecursionError:
                diags.append(error("syntax", "the program nests too deeply to compile", None))
            else:
                diags.extend(lowered.diagnostics)
    diags.sort(key=lambda d: (d.span.file, d.span.line, d.span.col) if d.span else ("", 0, 0))
    return Compilation(str(path), resolved, lowered, diags)


def load_policy(path: str | Path, *, allow_holes: bool = False) -> tuple[ir.Policy, Compilation]:
    """The checked policy of a file, or ProgramError carrying its diagnostics."""
    comp = compile_file(path)
    if not comp.ok or comp.policy is None:
        raise ProgramError([d for d in comp.diagnostics if d.is_error] or
                           [error("syntax", f"{path}: no program", None)])
    if not allow_holes and comp.lowered is not None and (comp.lowered.pred_holes or comp.lowered.param_holes):
        raise ProgramError(error("has-holes", f"{path} has holes (`??`); fill them with `idipsc synth` first",
                                 None))
    return comp.policy, comp
