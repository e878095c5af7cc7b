"""Diagnostics: registered codes, messages with spans and notes, rendered with a caret underline."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from enum import Enum

from idipsc.span import Span


class Severity(Enum):
    ERROR = "error"
    WARNING = "warning"


# Every code the compiler can emit, with a one-line description. Codes live here, and only here, so that
# tests, documentation and messages cannot drift apart (as mypy's errorcodes.py).
CODES: dict[str, str] = {
    # lexical and syntax
    "syntax": "the text does not follow the grammar",
    "unknown-token": "a character or word that no token starts with",
    "bad-unit": "a unit symbol that is not known, or a malformed unit expression",
    "bad-number": "a number literal too large for a 64-bit float, or with more than 1000 significant digits",
    "too-deep": "an expression nested too deeply (after `fn` inlining too): more than 3000 levels",
    "too-large": "a program beyond a size limit: `fn` inlining grows too large, a C struct over 65535 bytes",
    # names
    "unknown-name": "a name that is not declared",
    "duplicate": "a name declared twice",
    "use-cycle": "files that `use` each other in a cycle",
    "use-not-found": "a `use` of a stdlib module or file that does not exist",
    "unknown-action": "an action name in `from`/`to` that is not declared",
    "not-a-value": "an action or function name used where a value is expected",
    # types and dimensions
    "dim-mismatch": "operands whose physical dimensions do not agree",
    "type-mismatch": "an operand of the wrong kind (num, vec, bool)",
    "arity": "a call with the wrong number of arguments",
    "bad-index": "an index that is not a constant in range, or indexing a non-array",
    "bad-exponent": "an exponent of `^` that is not a constant rational number",
    "param-dim": "a param default whose unit does not match the declared unit",
    "uninferable-hole": "a `??` whose dimension cannot be inferred from its context",
    "recursive-fn": "a `fn` helper that calls itself",
    "bad-extern": "an `extern fn` that no backend implements",
    # warnings
    "unreachable": "a `to` line that can never be taken",
    # program files that cannot be read as text (exit 3, as other unreadable input files)
    "bad-encoding": "a program file that is not UTF-8 text, reported at its first bad byte",
    "bad-file": "a program file that is not a regular file, or larger than 512 KiB",
    # inputs other than programs
    "bad-demos": "a demonstration file that cannot be read or does not fit the domain",
    "domain-mismatch": "demonstrations of another domain than the policy's",
    "bad-pips": "a pips policy folder that cannot be read or has no .asp form",
    # tools
    "has-holes": "a program with holes where a complete program is needed",
    # properties (`idipsc verify`, docs/VERIFY.md)
    "vacuous": "a property whose `when` can never hold under the assumptions (a warning of `check`)",
    "violated": "a property the policy breaks: `verify` shows a state where it does, replayed on the interpreter",
    "unproved": "a property `verify` could neither prove nor refute: a solver limit, or an inexact encoding",
    "internal-error": "a self-check of idipsc failed: a bug in idipsc, not in your input; please report it",
}


# The diagnostics that say a program *file* cannot be read, rather than what its text means: a command that
# meets one exits 3 (docs/EXIT_CODES.md), as for any other input file it cannot read.
INPUT_FILE_CODES = frozenset({"bad-encoding", "bad-file"})

# What ends a line: `\n`, `\r\n` or a lone `\r`, the same for the lexer, every line number and the caret
# lines below (str.splitlines would also split at \v, \f, \x1c-\x1e, \x85, \u2028 and \u2029, and shift them).
LINE_BREAK = re.compile(r"\r\n?|\n")


def source_lines(text: str) -> list[str]:
    """The lines of a source text, split where the lexer counts a line break."""
    return LINE_BREAK.split(text)


@dataclass(frozen=True, slots=True)
class Diagnostic:
    code: str
    message: str
    span: Span | None
    notes: tuple[str, ...] = ()
    severity: Severity = Severity.ERROR
    related: tuple[tuple[str, Span], ...] = field(default=())  # (note, span) pairs shown after the main one
    # Where the problem is when it is not in program text, e.g. "demos.mcap: message 17 (episode 2, t=3.1)".
    location: str | None = None

    def __post_init__(self) -> None:
        assert self.code in CODES, f"unregistered diagnostic code {self.code!r}"

    @property
    def is_error(self) -> bool:
        return self.severity is Severity.ERROR


def error(code: str, message: str, span: Span | None, *notes: str) -> Diagnostic:
    return Diagnostic(code, message, span, tuple(notes))


def warning(code: str, message: str, span: Span | None, *notes: str) -> Diagnostic:
    return Diagnostic(code, message, span, tuple(notes), Severity.WARNING)


# A source line longer than this (machine-made, or all on one line) is shown as a window around the place:
# a 1 MB line would otherwise be printed twice, as text and as carets.
_CARET_LINE = 200


def _caret(span: Span, sources: dict[str, str]) -> list[str]:
    text = sources.get(span.file)
    if text is None or span.line < 1:
        return []
    lines = source_lines(text)
    if span.line > len(lines):
        return []
    line = lines[span.line - 1].expandtabs(1)
    end = span.end_col if span.end_line == span.line else len(line) + 1
    width = max(1, end - span.col)
    at = span.col - 1  # where the carets start, in the line as shown
    if len(line) > _CARET_LINE:
        start = max(0, at - _CARET_LINE // 4)
        shown = line[start:start + _CARET_LINE]
        at -= start - (1 if start else 0)
        width = max(1, min(width, len(shown) - (at - (1 if start else 0))))
        line = ("…" if start else "") + shown + ("…" if start + _CARET_LINE < len(line) else "")
    gutter = f"{span.line:>4} | "
    return [gutter + line, " " * (len(gutter) + at) + "^" * width]


def render(diag: Diagnostic, sources: dict[str, str]) -> str:
    """The human form: `file:line:col: error[CODE]: message`, the source line, a caret, then notes."""
    where = f"{diag.span}: " if diag.span is not None else (f"{diag.location}: " if diag.location else "")
    out = [f"{where}{diag.severity.value}[{diag.code}]: {diag.message}"]
    if diag.span is not None:
        out.extend(_caret(diag.span, sources))
    for note in diag.notes:
        out.append(f"  = note: {note}")
    for note, span in diag.related:
        out.append(f"{span}: note: {note}")
        out.extend(_caret(span, sources))
    return "\n".join(out)


def to_json(diag: Diagnostic) -> str:
    """One JSON line per diagnostic, for `--format json`."""
    span = diag.span
    return json.dumps(
        {
            "severity": diag.severity.value,
            "code": diag.code,
            "message": diag.message,
            "file": span.file if span else None,
            "line": span.line if span else None,
            "col": span.col if span else None,
            "end_line": span.end_line if span else None,
            "end_col": span.end_col if span else None,
            "location": diag.location,
            "notes": list(diag.notes),
            "related": [{"note": n, "file": s.file, "line": s.line, "col": s.col} for n, s in diag.related],
        },
        sort_keys=True,
    )


class IdipscError(Exception):
    """An error a user can fix; the CLI turns it into diagnostics and an exit code, never a traceback."""

    exit_code = 1

    def __init__(self, diagnostics: list[Diagnostic] | Diagnostic) -> None:
        self.diagnostics = diagnostics if isinstance(diagnostics, list) else [diagnostics]
        super().__init__("; ".join(d.message for d in self.diagnostics))


class ProgramError(IdipscError):
    """The program has errors (exit 1)."""

    exit_code = 1


class InputFileError(IdipscError):
    """An input file other than a program (demonstrations, mapping files) is unreadable or wrong (exit 3)."""

    exit_code = 3


class NoSolutionError(IdipscError):
    """Synthesis or repair did not reach the required score (exit 4)."""

    exit_code = 4
