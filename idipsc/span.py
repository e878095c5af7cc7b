"""Source positions: every AST node and diagnostic points back into a file."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Span:
    """A region of a source file; lines and columns count from 1, `end_col` is exclusive."""

    file: str
    line: int
    col: int
    end_line: int
    end_col: int
    start_pos: int = 0
    end_pos: int = 0

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"

    def merge(self, other: Span) -> Span:
        """The smallest span covering both (same file assumed)."""
        first, last = (self, other) if self.start_pos <= other.start_pos else (other, self)
        end = last if (last.end_line, last.end_col) >= (first.end_line, first.end_col) else first
        return Span(self.file, first.line, first.col, end.end_line, end.end_col, first.start_pos, end.end_pos)


NOWHERE = Span("<builtin>", 0, 0, 0, 0)
