"""The `idipsc` group, exit codes, and the wrapper that turns every failure into a diagnostic."""

from __future__ import annotations

import contextlib
import functools
import importlib
import os
import sys
import tempfile
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any, ParamSpec, TypeVar

import click

from idipsc.diagnostics import Diagnostic, IdipscError, render, to_json
from idipsc.fileio import write_atomic

EXIT_OK = 0
EXIT_DIAGNOSTICS = 1
EXIT_USAGE = 2
EXIT_BAD_INPUT = 3
EXIT_NO_SOLUTION = 4
EXIT_INTERNAL = 70

P = ParamSpec("P")
R = TypeVar("R")


class LazyGroup(click.Group):
    """A group whose commands are imported when used, so `idipsc check` never loads z3, pymunk or a server."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.lazy: dict[str, str] = {}  # command name → the module that registers it

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted({*super().list_commands(ctx), *self.lazy})

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in self.commands and cmd_name in self.lazy:
            importlib.import_module(self.lazy[cmd_name])  # the module's @main.command() registers it
        return super().get_command(ctx, cmd_name)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="idipsc")
def main() -> None:
    """idipsc: compile, check, synthesize and repair robot action selection policies (.asp)."""


class Reporter:
    """Where diagnostics go: stderr, as text with carets or as JSON lines."""

    def __init__(self, fmt: str = "text") -> None:
        self.fmt = fmt
        self.sources: dict[str, str] = {}

    def add_source(self, path: str, text: str) -> None:
        self.sources[path] = text

    def emit(self, diags: list[Diagnostic]) -> None:
        for d in diags:
            if self.fmt == "json":
                click.echo(to_json(d), err=True)
            else:
                click.echo(render(d, self.sources), err=True)


def guarded(fn: Callable[P, R]) -> Callable[P, R]:
    """Run a command body: user errors become diagnostics and their exit code; a bug becomes exit 70."""

    @functools.wraps(fn)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            return fn(*args, **kwargs)
        except IdipscError as exc:
            reporter = Reporter()
            for d in exc.diagnostics:
                if d.span is not None and d.span.file not in reporter.sources:
                    with contextlib.suppress(OSError, UnicodeDecodeError):  # no caret line, still the message
                        reporter.add_source(d.span.file, Path(d.span.file).read_text(encoding="utf-8"))
            reporter.emit(exc.diagnostics)
            sys.exit(exc.exit_code)
        except (click.exceptions.Exit, click.ClickException, click.Abort, SystemExit):
            raise
        except BrokenPipeError:  # `idipsc … | head`: the reader left; that is not an error
            with contextlib.suppress(OSError):
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            sys.exit(EXIT_OK)
        except KeyboardInterrupt:
            click.echo("idipsc: interrupted", err=True)
            sys.exit(130)
        except Exception:  # a bug in idipsc: say so, keep the details for the report, never a bare traceback
            with tempfile.NamedTemporaryFile("w", prefix="idipsc-crash-", suffix=".txt", delete=False) as f:
                traceback.print_exc(file=f)
            click.echo(
                f"idipsc: internal error (this is a bug in idipsc, not in your input).\n"
                f"Please report it with the details saved in {f.name}",
                err=True,
            )
            sys.exit(EXIT_INTERNAL)

    return wrapper

__all__ = ["Reporter", "guarded", "main", "write_atomic"]
