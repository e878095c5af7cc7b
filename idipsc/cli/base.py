"""The `idipsc` group, exit codes, and the wrapper that turns every failure into a diagnostic."""

from __future__ import annotations

import contextlib
import functools
import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import json
import math
import os
import signal
import sys
import tempfile
import threading
import traceback
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from types import ModuleType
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
EXIT_INTERRUPTED = 130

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


# The key of a run's JSON document in the click context's `meta` (shared by the whole context chain).
_DOCUMENT = "idipsc.document"


def command_name(ctx: click.Context) -> str:
    """The command as typed after `idipsc`: `check`, `demos info`."""
    names: list[str] = []
    while ctx.parent is not None:
        names.append(ctx.info_name or "")
        ctx = ctx.parent
    return " ".join(reversed(names))


def open_document(**fields: Any) -> dict[str, Any]:
    """Start the one JSON document a `--format json` run prints on stdout (docs/JSON.md).

    `fields` are the command's own keys at their empty values, so that a run that fails half-way still has
    every key; the command fills them in. `guarded` prints the document when the command ends, whatever
    the exit status but a usage error (2, which prints no document), with the envelope keys set.
    """
    ctx = click.get_current_context()
    doc: dict[str, Any] = {"command": command_name(ctx), "ok": True, "exit_code": EXIT_OK, "diagnostics": [],
                           "error": None, **fields}
    ctx.meta[_DOCUMENT] = doc
    return doc


def current_document() -> dict[str, Any] | None:
    """The document of the running command, if it is in JSON mode."""
    ctx = click.get_current_context(silent=True)
    doc = None if ctx is None else ctx.meta.get(_DOCUMENT)
    return doc if isinstance(doc, dict) else None


def diagnostic_json(d: Diagnostic) -> dict[str, Any]:
    """A diagnostic as the object its JSON line on stderr holds."""
    out: dict[str, Any] = json.loads(to_json(d))
    return out


def _finite(value: Any) -> Any:
    """`value` with every NaN or infinity as null: JSON has neither, and strict parsers refuse them."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def _plain(value: object) -> object:
    """A value `json` does not know (numpy scalars and arrays, paths) in a form it does."""
    for attr in ("tolist", "item"):
        convert = getattr(value, attr, None)
        if callable(convert):
            return _finite(convert())
    return str(value)


def _print_document(code: int, error: str | None = None) -> None:
    """Print the open document, once, as the run ends with `code`."""
    ctx = click.get_current_context(silent=True)
    doc = current_document()
    if ctx is None or doc is None:
        return
    del ctx.meta[_DOCUMENT]
    doc["exit_code"], doc["ok"] = code, code == EXIT_OK
    if error is not None and doc["error"] is None:
        doc["error"] = error
    with contextlib.suppress(BrokenPipeError):  # the reader left: nothing to tell it
        click.echo(json.dumps(_finite(doc), sort_keys=True, allow_nan=False, default=_plain))


class Reporter:
    """Where diagnostics go: stderr, as text with carets or as JSON lines; and into the run's document."""

    def __init__(self, fmt: str = "text") -> None:
        self.fmt = fmt
        self.sources: dict[str, str] = {}

    def add_source(self, path: str, text: str) -> None:
        self.sources[path] = text

    def emit(self, diags: list[Diagnostic]) -> None:
        doc = current_document()
        for d in diags:
            if self.fmt == "json" or doc is not None:
                click.echo(to_json(d), err=True)
            else:
                click.echo(render(d, self.sources), err=True)
            if doc is not None:
                doc["diagnostics"].append(diagnostic_json(d))


def _exit_code(exc: SystemExit) -> int:
    code = exc.code
    return EXIT_OK if code is None else code if isinstance(code, int) else EXIT_DIAGNOSTICS


def _run_body(fn: Callable[P, R], *args: P.args, **kwargs: P.kwargs) -> R:
    """The command body: user errors become diagnostics and their exit code; a bug becomes exit 70."""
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
        _print_document(EXIT_INTERRUPTED, "interrupted")
        sys.exit(EXIT_INTERRUPTED)
    except Exception:  # a bug in idipsc: say so, keep the details for the report, never a bare traceback
        with tempfile.NamedTemporaryFile("w", prefix="idipsc-crash-", suffix=".txt", delete=False) as f:
            traceback.print_exc(file=f)
        message = (f"idipsc: internal error (this is a bug in idipsc, not in your input).\n"
                   f"Please report it with the details saved in {f.name}")
        click.echo(message, err=True)
        _print_document(EXIT_INTERNAL, message)
        sys.exit(EXIT_INTERNAL)


# Ctrl-C during a z3 call. z3 installs its own SIGINT handler while it solves: the signal cancels the
# solver, which returns "unknown" as after a timeout, and Python never hears of it, so a command went on to
# write a partial result and exit 0. Instead z3's handler is switched off (its `ctrl_c` parameter), so that
# the signal reaches Python's. Python runs its handlers only between bytecodes, never inside the solver's C
# call, so a thread woken through the signal wakeup fd interrupts z3 (`Context.interrupt()` is meant to be
# called from another thread); the solver returns, and the KeyboardInterrupt Python then raises ends the
# command with exit 130 before anything is written. z3 does not stop every search at once when asked (a
# long MaxSMT call went on for minutes, with z3's own handler too): if Python has not run its handler
# INTERRUPT_GRACE seconds after the signal, the main thread is still stuck in C code, and the thread ends
# the process itself: exit 130, nothing written. A command that handles SIGINT itself (teach) is left alone.
INTERRUPT_GRACE = 1.0


def _interrupt_z3() -> None:
    z3 = sys.modules.get("z3")
    if z3 is not None:
        with contextlib.suppress(Exception):  # no context yet, or z3 already shutting down
            z3.main_ctx().interrupt()


class _Interrupts:
    """Python's SIGINT handler, which also notes that the main thread got to run it."""

    def __init__(self) -> None:
        self.handled = threading.Event()

    def handler(self, signum: int, frame: object) -> None:
        self.handled.set()
        raise KeyboardInterrupt

    def relay(self, read_fd: int) -> None:
        """Wait for signals on the wakeup pipe; on SIGINT, stop any running z3 call, and the process if the
        main thread has not handled the signal INTERRUPT_GRACE seconds later. Ends at EOF."""
        try:
            while data := os.read(read_fd, 64):
                if signal.SIGINT in data and signal.getsignal(signal.SIGINT) == self.handler:
                    _interrupt_z3()
                    if not self.handled.wait(INTERRUPT_GRACE):
                        with contextlib.suppress(OSError):
                            os.write(sys.stderr.fileno(), b"idipsc: interrupted\n")
                        os._exit(EXIT_INTERRUPTED)  # the main thread is stuck in C code: no Python cleanup
        except OSError:
            pass
        finally:
            os.close(read_fd)


def _z3_ctrl_c(on: bool) -> None:
    z3 = sys.modules.get("z3")
    if z3 is not None:
        z3.set_param("ctrl_c", on)


class _Z3CtrlCOff(importlib.abc.MetaPathFinder):
    """Switches z3's handler off the moment z3 is first imported inside the block: most commands load the
    solver only when they reach the work that needs it (eval, experiment, demo, teach), after the block has
    begun, and a z3 loaded then would catch Ctrl-C again."""

    def find_spec(self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None
                  ) -> importlib.machinery.ModuleSpec | None:
        if fullname != "z3":
            return None
        sys.meta_path.remove(self)  # the real finders find it; this one only wraps what they find
        spec = importlib.util.find_spec(fullname)
        if spec is None or spec.loader is None:
            return spec
        exec_module = spec.loader.exec_module

        def exec_then_switch_off(module: ModuleType) -> None:
            exec_module(module)
            module.set_param("ctrl_c", False)

        # on this spec's own loader only, which keeps everything else of it (z3 reads its library through it)
        spec.loader.exec_module = exec_then_switch_off  # type: ignore[method-assign]
        return spec


@contextlib.contextmanager
def interrupts_reach_solvers() -> Iterator[None]:
    """Within the block, Ctrl-C interrupts z3 calls with a KeyboardInterrupt (see above).

    z3 is switched over if the command has loaded it (synth and repair load it with their modules), from
    the main thread only; even where SIGINT is ignored (a background job), z3 must not catch it. The relay
    runs only where SIGINT has Python's default handler, and no one else (an asyncio loop) uses the wakeup
    fd.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    had_z3 = "z3" in sys.modules
    _z3_ctrl_c(False)
    finder = None if had_z3 else _Z3CtrlCOff()
    if finder is not None:
        sys.meta_path.insert(0, finder)
    state = _Interrupts()
    write_fd = _start_relay(state) if signal.getsignal(signal.SIGINT) is signal.default_int_handler else None
    try:
        yield
    finally:
        if write_fd is not None:
            signal.set_wakeup_fd(-1)
            os.close(write_fd)  # the relay reads EOF and ends
            if signal.getsignal(signal.SIGINT) == state.handler:
                signal.signal(signal.SIGINT, signal.default_int_handler)
        if finder in sys.meta_path:
            sys.meta_path.remove(finder)
        _z3_ctrl_c(True)  # z3's own handler back, whether it was loaded before the block or inside it


def _start_relay(state: _Interrupts) -> int | None:
    """The write end of the wakeup pipe a relay thread listens on; None if the wakeup fd is taken."""
    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)  # the signal handler must never block on a full pipe
    previous = signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)
    if previous != -1:  # someone else's: leave it alone
        signal.set_wakeup_fd(previous)
        os.close(read_fd)
        os.close(write_fd)
        return None
    signal.signal(signal.SIGINT, state.handler)
    threading.Thread(target=state.relay, args=(read_fd,), name="idipsc-sigint", daemon=True).start()
    return write_fd


def guarded(fn: Callable[P, R]) -> Callable[P, R]:
    """Run a command body (see `_run_body`), then print its JSON document if it opened one."""

    @functools.wraps(fn)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            with interrupts_reach_solvers():
                out = _run_body(fn, *args, **kwargs)
        except click.UsageError:
            raise  # the command line is wrong: the usage message on stderr, no document
        except click.ClickException as exc:
            _print_document(exc.exit_code, exc.format_message())
            raise
        except click.exceptions.Exit as exc:
            _print_document(exc.exit_code)
            raise
        except SystemExit as exc:
            _print_document(_exit_code(exc))
            raise
        _print_document(EXIT_OK)
        return out

    return wrapper

__all__ = ["Reporter", "command_name", "current_document", "diagnostic_json", "guarded", "interrupts_reach_solvers",
           "main", "open_document", "write_atomic"]
