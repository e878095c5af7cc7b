"""`idipsc sim` (run a policy in the hallway world) and `idipsc record` (demonstrations from an oracle)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import click

from idipsc.cli.base import guarded, main, open_document
from idipsc.cli.cluster_options import cluster_option, opened
from idipsc.cli.progress import progress_bars
from idipsc.fileio import check_output
from idipsc.sim.oracles import ORACLES
from idipsc.sim.scenarios import KINDS, TIME_LIMIT, Kind

if TYPE_CHECKING:  # the simulator itself (pymunk) is imported only when a command runs
    from idipsc.demos.examples import Examples
    from idipsc.sim.runner import Step


def _output_kind(path: str, allowed: tuple[str, ...], what: str) -> str:
    suffix = Path(path).suffix.lower()
    if suffix not in allowed:
        raise click.BadParameter(f"{path}: {what} must end in {' or '.join(allowed)}")
    check_output(path)  # before the simulation, not after it: a FIFO or a file as parent is exit 2 at once
    return suffix


@main.command()
@click.argument("policy")
@click.option("--scenario", type=click.Choice(KINDS), default="hallway", show_default=True)
@click.option("--humans", type=click.IntRange(0, 30), default=None,
              help="humans in every trial (default: the 40 configurations' counts in turn)")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--trials", type=click.IntRange(1), default=1, show_default=True)
@click.option("--jobs", type=click.IntRange(1), default=1, show_default=True,
              help="processes to spread the trials over (results do not depend on it)")
@click.option("--speed", type=click.FloatRange(0.0, 3.0), default=None,
              help="every human's preferred speed in m/s (default: drawn from 1.0, 1.5, 2.0)")
@click.option("--time-limit", type=click.FloatRange(0.1, 3600.0), default=TIME_LIMIT, show_default=True,
              help="seconds before a trial counts as failed")
@click.option("--record", "record_path", type=click.Path(dir_okay=False), default=None,
              help="write every step as demonstrations (.mcap with a Foxglove scene channel, or .jsonl)")
@click.option("--render", "render_path", type=click.Path(dir_okay=False), default=None,
              help="draw the first trial: .gif animates it, .png shows the whole path")
@click.option("--format", "fmt", type=click.Choice(["text", "json"]), default="text", show_default=True,
              help="json: one document on stdout, every trial and the summary (docs/JSON.md)")
@guarded
def sim(
    policy: str,
    scenario: Kind,
    humans: int | None,
    seed: int,
    trials: int,
    jobs: int,
    speed: float | None,
    time_limit: float,
    record_path: str | None,
    render_path: str | None,
    fmt: str,
) -> None:
    """Run POLICY in the simulated hallway: a .asp file (through the emitted Python), a built-in
    (goalone, nice, greedy, door, greedy-door) or module:function (a Python callable)."""
    from idipsc.sim.metrics import summarize
    from idipsc.sim.runner import PolicyError, load_policy, run_trials

    doc = (open_document(policy=policy, scenario=scenario, seed=seed, trials=[], summary=None)
           if fmt == "json" else None)
    if record_path:
        _output_kind(record_path, (".mcap", ".jsonl"), "--record")
    if render_path:
        _output_kind(render_path, (".gif", ".png"), "--render")
    try:
        load_policy(policy)  # a policy that cannot be loaded is a usage error, before any trial runs
    except PolicyError as exc:
        raise click.BadParameter(str(exc), param_hint="POLICY") from exc
    try:
        done = run_trials(
            policy,
            kind=scenario,
            seed=seed,
            trials=trials,
            humans=humans,
            speed=speed,
            time_limit=time_limit,
            jobs=jobs,
            record=bool(record_path or render_path),
        )
    except PolicyError as exc:  # it loaded, but answered something that is not an action
        raise click.ClickException(f"{policy}: {exc}") from exc
    results = [t.result for t in done]
    summary = summarize(results)
    if doc is not None:
        doc.update(trials=[r.to_dict() for r in results], summary=summary.to_dict())
    else:
        for r in results:
            click.echo(r.line())
        click.echo(summary.line())
    if record_path:
        from idipsc.sim.record import examples_from_episodes

        episodes = [t.steps for t in done]
        examples, offsets = examples_from_episodes(episodes, source=f"policy:{Path(policy).name}")
        _write_demos(record_path, examples, episodes, offsets)
        click.echo(f"wrote {len(examples)} examples of {len(episodes)} trials to {record_path}", err=True)
    if render_path:
        from idipsc.sim.render import render

        render([s.frame for s in done[0].steps], render_path)
        click.echo(f"drew trial {done[0].result.trial} to {render_path}", err=True)


@main.command("record")
@click.option("--oracle", type=click.Choice(ORACLES), required=True,
              help="the demonstrator: nice, greedy, door (Door over Nice) or greedy-door")
@click.option("--episodes", type=click.IntRange(1), default=10, show_default=True)
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("-o", "--output", type=click.Path(dir_okay=False), required=True,
              help="demonstrations to write: .mcap (with a Foxglove scene channel) or .jsonl")
@click.option("--scenario", type=click.Choice(KINDS), default=None,
              help="default: door for the door demonstrators, hallway for the others")
@click.option("--humans", type=click.IntRange(0, 30), default=None,
              help="humans in every episode (default: the 40 configurations' counts in turn)")
@click.option("--time-limit", type=click.FloatRange(0.1, 3600.0), default=TIME_LIMIT, show_default=True)
@click.option("--exact", is_flag=True, help="a flawless demonstrator: no delay, jitter or slips")
@click.option("--correct", "correct", type=click.Path(dir_okay=False), default=None, metavar="POLICY",
              help="let POLICY (.asp or a built-in) drive and record the demonstrator's corrections of it "
                   "(the paper's iterate step) instead of running a fixed action between interrupts")
@click.option("--jobs", type=click.IntRange(min=1), default=1, show_default=True,
              help="processes recording episodes side by side (the recording is the same for any value)")
@cluster_option
@guarded
def record(
    oracle: str,
    episodes: int,
    seed: int,
    output: str,
    scenario: Kind | None,
    humans: int | None,
    time_limit: float,
    exact: bool,
    correct: str | None,
    jobs: int,
    cluster: str | None,
) -> None:
    """Record demonstrations the way the paper does: the robot runs its current action (or, with
    --correct, the policy's choice), the demonstrator interrupts, optionally rewinds, and picks the
    transition."""
    from idipsc.sim.record import record as record_demos

    _output_kind(output, (".mcap", ".jsonl"), "-o")
    from idipsc.sim.runner import PolicyError, load_policy

    try:
        policy = None if correct is None else load_policy(correct)
    except PolicyError as exc:
        raise click.BadParameter(str(exc), param_hint="--correct") from exc
    try:
        with opened(jobs, cluster) as workers, progress_bars(workers) as bars:
            rec = record_demos(
                oracle, episodes, seed, kind=scenario, humans=humans, time_limit=time_limit, noisy=not exact,
                policy=policy, workers=workers, progress=bars("episodes"),
            )
    except PolicyError as exc:  # it loaded, but answered something that is not an action
        raise click.ClickException(f"{correct}: {exc}") from exc
    ex = rec.examples
    switches = int((ex.prev != ex.next).sum())
    _write_demos(output, ex, [e.steps for e in rec.episodes], rec.offsets)
    click.echo(
        f"recorded {len(ex)} examples ({switches} transitions, "
        f"{sum(e.rewinds for e in rec.episodes)} rewinds) in {episodes} episodes of {oracle} to {output}"
    )


def _write_demos(
    path: str, examples: Examples, episodes: Sequence[Sequence[Step]], offsets: Sequence[float]
) -> None:
    from idipsc.sim.record import write_recording

    if Path(path).suffix.lower() == ".jsonl":
        from idipsc.demos.jsonl import write_jsonl

        write_jsonl(path, examples)
    else:
        write_recording(path, examples, episodes, offsets)
