"""`idipsc fmt FILE...`: rewrite .asp files in the canonical layout, keeping every comment."""

from __future__ import annotations

from pathlib import Path

import click

from idipsc.cli.base import EXIT_BAD_INPUT, EXIT_DIAGNOSTICS, EXIT_OK, Reporter, guarded, main
from idipsc.cli.check import caret_text, read_program
from idipsc.diagnostics import LINE_BREAK, ProgramError
from idipsc.fileio import write_atomic
from idipsc.parse import parse_module
from idipsc.printer import format_text
from idipsc.recursion import deep_recursion


class FormatterBug(RuntimeError):
    """The formatted text does not mean what the file meant: never written (guarded reports exit 70)."""


def _formatted(path: Path, text: str) -> str:
    """The canonical text, checked to parse back to the same program with the same comments.

    Line ends become `\n` first, a lone `\r` as much as `\r\n`: the lexer and `check` read all three as a
    line break, so the file keeps its lines and their numbers.
    """
    text = LINE_BREAK.sub("\n", text)
    out = format_text(text, str(path))
    before, after = parse_module(text, str(path)), parse_module(out, str(path))
    same_comments = [c.text.strip() for c in before.comments] == [c.text.strip() for c in after.comments]
    with deep_recursion():  # dataclass equality recurses once per level of nesting
        same_program = before == after
    if not same_program or not same_comments:
        raise FormatterBug(f"formatting {path} would change its program or comments; left it untouched")
    return out


@main.command("fmt")
@click.argument("files", nargs=-1, required=True,
                type=click.Path(exists=True, dir_okay=False, readable=True, path_type=Path))
@click.option("--check", "check_only", is_flag=True,
              help="change nothing; list the files that are not formatted and exit 1 if there are any")
@click.pass_context
@guarded
def fmt(ctx: click.Context, files: tuple[Path, ...], check_only: bool) -> None:
    """Rewrite .asp files in place in the canonical layout (atomically; comments kept).

    A file that does not parse is reported and left untouched. Exit status: 0 when all is well, 1 when a
    file does not parse or (with --check) is not formatted, 3 when a file is not readable UTF-8 text.
    """
    reporter = Reporter()
    status = EXIT_OK
    for path in files:
        text, bad = read_program(path)
        if bad is not None or text is None:
            reporter.add_source(str(path), caret_text(path))
            reporter.emit([bad] if bad is not None else [])
            status = EXIT_BAD_INPUT  # the highest status of the run: an unreadable file outweighs the rest
            continue
        try:
            out = _formatted(path, text)
        except ProgramError as exc:
            reporter.add_source(str(path), text)
            reporter.emit(exc.diagnostics)
            click.echo(f"{path}: not formatted (it does not parse)", err=True)
            status = max(status, EXIT_DIAGNOSTICS)
            continue
        if out == text:
            continue
        if check_only:
            click.echo(f"{path}: not formatted")
            status = max(status, EXIT_DIAGNOSTICS)
        else:
            mode = path.stat().st_mode
            write_atomic(path, out)
            path.chmod(mode)  # the temporary file behind the atomic rename has mode 0600
            click.echo(f"{path}: formatted")
    ctx.exit(status)


__all__ = ["FormatterBug", "fmt"]
