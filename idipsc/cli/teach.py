"""`idipsc teach POLICY.asp --scenario hallway|door`: demonstrate in a browser, repair, watch again, save."""

from __future__ import annotations

import socket
from pathlib import Path
from typing import cast

import click

from idipsc.analysis.localize import CORRECTIONS_MIN_SCORE
from idipsc.cli.base import guarded, main
from idipsc.diagnostics import InputFileError, error
from idipsc.domain import SOCNAV
from idipsc.sim.scenarios import KINDS, Kind
from idipsc.synth.enumerate import FeatureSpecError, load_feature_spec
from idipsc.teach.journal import DemoStore, journal_path, recover
from idipsc.teach.session import Config, TeachError, compile_policy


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


@main.command("teach")
@click.argument("policy", type=click.Path(dir_okay=False))
@click.option("--scenario", "kind", type=click.Choice(KINDS), default="hallway", show_default=True)
@click.option("--seed", type=int, default=0, show_default=True, help="the scenario series")
@click.option("--trial", type=click.IntRange(min=0), default=0, show_default=True, help="the first trial shown")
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
@click.option("--host", default="127.0.0.1", show_default=True, help="address to listen on (0.0.0.0: everyone)")
@click.option("--port", type=click.IntRange(0, 65535), default=8765, show_default=True, help="0: any free port")
@guarded
def teach_cmd(policy: str, kind: str, seed: int, trial: int, humans: int | None, demos: str | None,
              output: str | None, min_score: float, features: str | None, repair_timeout: float, host: str,
              port: int) -> None:
    """Teach the robot in a browser: pause, rewind, show the right action, repair, watch again."""
    import uvicorn  # the web stack only for this command

    from idipsc.teach.server import Teacher, create_app

    stem = Path(policy).stem
    demos_path = Path(demos if demos is not None else f"{stem}.taught.mcap")
    if demos_path.suffix != ".mcap":
        raise click.UsageError(f"--demos must be an .mcap file, not {demos_path}")
    out = Path(output if output is not None else f"{stem}.taught.asp")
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
    store = DemoStore(demos_path, base.policy.domain)
    if store.recovered:
        click.echo(f"recovered {store.recovered} demonstrations left by a stopped server into {demos_path}")
    try:
        spec = load_feature_spec(features) if features else None
    except FeatureSpecError as exc:
        raise click.UsageError(str(exc)) from None
    config = Config(policy, cast(Kind, kind), seed, trial, humans, out, min_score, repair_timeout, spec)
    app = create_app(Teacher(config, store, base))
    sock = _bind(host, port)
    shown = f"[{host}]" if ":" in host else host
    click.echo(f"idipsc teach: open http://{shown}:{sock.getsockname()[1]}/ (Ctrl-C to stop)")
    click.echo(f"  demonstrations: {demos_path} (journal {journal_path(demos_path)}); Save writes the policy to {out}")
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", lifespan="off"))
    try:
        server.run(sockets=[sock])
    finally:
        store.close()
        # Nothing shown is lost: on the way out, the journal becomes part of the finished demos file.
        kept = recover(demos_path, base.policy.domain)
        if kept:
            click.echo(f"wrote {kept} new demonstrations to {demos_path}")
        sock.close()
