"""`idipsc teach POLICY.asp --scenario hallway|door`: demonstrate in a browser, repair, watch again, save."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, cast

import click

from idipsc.analysis.localize import CORRECTIONS_MIN_SCORE
from idipsc.cli.base import guarded, main
from idipsc.diagnostics import InputFileError, error
from idipsc.domain import SOCNAV
from idipsc.sim.scenarios import KINDS, Kind
from idipsc.synth.enumerate import FeatureSpecError, load_feature_spec
from idipsc.teach.check import MAX_SHOWN_TRIAL
from idipsc.teach.journal import DemoStore, journal_path, recover
from idipsc.teach.session import CHECK_TRIALS, Config, PolicyVersion, TeachError, compile_policy

if TYPE_CHECKING:
    import uvicorn
    from starlette.types import ASGIApp

    from idipsc.teach.server import Access, Teacher

# A fixed token instead of a new one per start (as JUPYTER_TOKEN): a restarted server on the same port then
# lets the open page reconnect by itself. An environment variable, not an option: options show in `ps`.
TOKEN_ENV = "IDIPSC_TEACH_TOKEN"
MIN_TOKEN = 16


def _bind(host: str, port: int) -> socket.socket:
    """The listening socket, bound here so that the printed URL names the real port (also for --port 0)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        raise click.UsageError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
    sock.listen(64)
    return sock


def _token() -> str | None:
    token = os.environ.get(TOKEN_ENV)
    if token is not None and len(token) < MIN_TOKEN:
        raise click.UsageError(f"{TOKEN_ENV} must be at least {MIN_TOKEN} characters long (or unset: a random one)")
    return token or None


def _server(app: ASGIApp, timeout: int) -> uvicorn.Server:
    """A uvicorn server that stops on SIGTERM and Ctrl-C and then returns, so the journal is flushed.

    uvicorn re-raises the signal once it has shut down; for SIGTERM that ends the process before the
    caller's clean-up runs. Here both signals only ask the server to stop (a second Ctrl-C forces it).
    """
    import uvicorn

    class _Server(uvicorn.Server):
        @contextlib.contextmanager
        def capture_signals(self) -> Iterator[None]:
            if threading.current_thread() is not threading.main_thread():
                yield
                return
            old = {sig: signal.signal(sig, self.handle_exit) for sig in (signal.SIGINT, signal.SIGTERM)}
            try:
                yield
            finally:
                for sig, handler in old.items():
                    signal.signal(sig, handler)

    # No proxy headers: nothing stands between the browser and this server, and X-Forwarded-* from a local
    # process must not change what the guard sees.
    return _Server(uvicorn.Config(app, log_level="warning", lifespan="off", proxy_headers=False,
                                  server_header=False, timeout_graceful_shutdown=timeout))


def _announce(access: Access, host: str, port: int) -> None:
    if host in ("0.0.0.0", "::"):
        click.echo(f"warning: --host {host} lets every machine that can reach this one connect; the token "
                   "is still required, but it travels unencrypted (plain http)", err=True)
        shown = "127.0.0.1"
    else:
        shown = f"[{host}]" if ":" in host else host
    click.echo(f"idipsc teach: open http://{shown}:{port}/?token={access.token} (Ctrl-C to stop)")


def _warn(problems: list[str]) -> None:
    for p in problems:
        click.echo(f"warning: {p}", err=True)


def _serve(teacher: Teacher, access: Access, sock: socket.socket) -> None:
    from idipsc.teach.server import create_app

    server = _server(create_app(teacher, access), 3)
    server.run(sockets=[sock])
    if teacher.session.job.state == "running":
        click.echo("stopped during a repair: it is dropped; press Repair again after restarting", err=True)


def _start(policy: str) -> PolicyVersion:
    """The policy, compiled (exit 1 with the program's diagnostics if it does not check)."""
    try:
        text = Path(policy).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(error("bad-demos", f"{policy}: cannot read the policy ({exc})", None)) from exc
    try:
        base = compile_policy(policy, text, Path(policy).name)
    except TeachError as exc:
        from idipsc.pipeline import load_policy

        load_policy(policy)  # raises the program's own diagnostics (exit 1)
        raise click.UsageError(exc.message) from None
    if base.policy.domain.actions != SOCNAV.actions:
        raise click.UsageError(f"{policy} is not a socnav policy: teach drives the hallway simulator")
    return base


@main.command("teach")
@click.argument("policy", type=click.Path(dir_okay=False))
@click.option("--scenario", "kind", type=click.Choice(KINDS), default="hallway", show_default=True)
@click.option("--seed", type=int, default=0, show_default=True, help="the scenario series")
@click.option("--trial", type=click.IntRange(0, MAX_SHOWN_TRIAL), default=0, show_default=True,
              help="the first trial shown")
@click.option("--humans", type=click.IntRange(0, 15), default=None,
              help="a fixed number of humans (default: the trial's configuration)")
@click.option("--demos", "demos", type=click.Path(dir_okay=False), default=None,
              help="demonstrations file (.mcap; default POLICY-STEM.taught.mcap here); its examples are kept")
@click.option("-o", "--output", "output", type=click.Path(dir_okay=False), default=None,
              help="where Save writes the policy (default POLICY-STEM.taught.asp here)")
# Not repair's MIN_SCORE: the steps the policy drove agree with it by construction (see localize.py).
@click.option("--min-score", type=click.FloatRange(0.0, 1.0), default=CORRECTIONS_MIN_SCORE, show_default=True,
              help="repair: a line scoring below this on the demonstrations is faulty")
@click.option("--features", "features", type=click.Path(dir_okay=False), default=None,
              help="repair: a feature spec (TOML) naming the inputs and operators new conditions may use")
@click.option("--repair-timeout", type=click.FloatRange(min=1.0), default=60.0, show_default=True,
              help="seconds one repair may take (then the best policy found so far)")
@click.option("--check-trials", type=click.IntRange(0, 100), default=CHECK_TRIALS, show_default=True,
              help="after each repair, run this many trials never shown here, before and after (0: none)")
@click.option("--host", default="127.0.0.1", show_default=True,
              help="address to listen on (0.0.0.0: every network, with a warning; the token is still needed)")
@click.option("--port", type=click.IntRange(0, 65535), default=8765, show_default=True, help="0: any free port")
@guarded
def teach_cmd(policy: str, kind: str, seed: int, trial: int, humans: int | None, demos: str | None,
              output: str | None, min_score: float, features: str | None, repair_timeout: float,
              check_trials: int, host: str, port: int) -> None:
    """Teach the robot in a browser: pause, rewind, show the right action, repair, watch again."""
    from idipsc.teach.server import Access, Teacher

    stem = Path(policy).stem
    demos_path = Path(demos if demos is not None else f"{stem}.taught.mcap")
    if demos_path.suffix != ".mcap":
        raise click.UsageError(f"--demos must be an .mcap file, not {demos_path}")
    out = Path(output if output is not None else f"{stem}.taught.asp")
    base = _start(policy)
    access = Access.for_host(host, _token())
    store = DemoStore(demos_path, base.policy.domain)
    _warn(store.problems)
    if store.recovered:
        click.echo(f"recovered {store.recovered} demonstrations left by a stopped server into {demos_path}")
    try:
        spec = load_feature_spec(features) if features else None
    except FeatureSpecError as exc:
        raise click.UsageError(str(exc)) from None
    config = Config(policy, cast(Kind, kind), seed, trial, humans, out, min_score, repair_timeout, spec, check_trials)
    teacher = Teacher(config, store, base)
    _warn(teacher.session.problems)
    if len(teacher.session.versions) > 1:
        click.echo(f"resuming with the policy of {teacher.session.policy.origin} from {journal_path(demos_path)}")
    sock = _bind(host, port)
    _announce(access, host, sock.getsockname()[1])
    click.echo(f"  demonstrations: {demos_path} (journal {journal_path(demos_path)}); Save writes the policy to {out}")
    try:
        _serve(teacher, access, sock)
    finally:
        store.close()
        # Nothing shown is lost: on the way out, the journal's demonstrations join the finished demos file.
        rec = recover(demos_path, base.policy.domain)
        _warn(rec.problems)
        if rec.examples:
            click.echo(f"wrote {rec.examples} new demonstrations to {demos_path}")
        sock.close()
    click.echo("idipsc teach: stopped")
