"""`idipsc eval`, `idipsc experiment` and `idipsc demo`: policies in the simulator, the paper's tables."""

from __future__ import annotations

from pathlib import Path

import click

from idipsc.cli.base import guarded, main
from idipsc.cli.cluster_options import cluster_option, opened
from idipsc.cli.progress import progress_bars


def _note(text: str) -> None:
    click.echo(text, err=True)


def format_table(rows: list[list[str]]) -> str:
    """Rows as aligned plain-text columns (the first row is the header)."""
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


@main.command("eval")
@click.argument("policies", nargs=-1, required=True)
@click.option("--scenario", type=click.Choice(["hallway", "door"]), default="hallway", show_default=True)
@click.option(
    "--trials",
    type=click.IntRange(min=1),
    default=40,
    show_default=True,
    help="trial k is configuration k mod 40 (5 human counts × 8 start/goal lane pairs)",
)
@click.option("--seed", type=int, default=0, show_default=True)
@click.option(
    "--humans",
    type=click.IntRange(0, 15),
    default=None,
    help="a fixed human count for every trial (default: the 40 configurations in turn)",
)
@click.option(
    "--jobs",
    type=click.IntRange(min=1),
    default=1,
    show_default=True,
    help="processes (the results are the same for any value)",
)
@cluster_option
@click.option("-o", "--output", type=click.Path(dir_okay=False), default=None, help="write all results as JSON")
@click.option(
    "--plot",
    "plot_dir",
    type=click.Path(file_okay=False),
    default=None,
    help="draw metric-vs-humans figures (PNG) into this directory",
)
@guarded
def eval_cmd(
    policies: tuple[str, ...],
    scenario: str,
    trials: int,
    seed: int,
    humans: int | None,
    jobs: int,
    cluster: str | None,
    output: str | None,
    plot_dir: str | None,
) -> None:
    """Run every POLICY (file.asp, NAME=file.asp, goalone, social, an oracle, module:function) on the same
    seeded trials; print mean and 90% confidence interval of force, blame, time to goal, success and
    collision rates."""
    from idipsc.eval import trials as tr
    from idipsc.eval.report import dump_json
    from idipsc.sim.runner import PolicyError

    entries = [tr.parse_entry(p) for p in policies]
    plan = tr.Plan(kind="door" if scenario == "door" else "hallway", seed=seed, trials=trials, humans=humans)
    try:
        with opened(jobs, cluster) as workers, progress_bars(workers) as bars:
            ev = tr.evaluate(entries, plan, workers=workers, progress=bars("trials"))
    except (PolicyError, ValueError) as exc:
        raise click.UsageError(str(exc)) from exc
    click.echo(f"{scenario}: {trials} trials, seed {seed}; rates with Wilson 90% intervals, means ± the 90% t-interval")
    click.echo(format_table(tr.table(ev)))
    if output:
        dump_json(Path(output), ev.to_json())
    if plot_dir:
        from idipsc.eval import plots

        pngs = plots.metric_figures(ev, Path(plot_dir), scenario)
        pngs.append(plots.rate_figure(ev, Path(plot_dir), f"{scenario}_success"))
        click.echo("figures: " + ", ".join(str(p) for p in pngs))


@main.command("experiment")
@click.argument("name", type=click.Choice(["demo-table", "metrics", "adapt", "door", "all"]))
@click.option("--out", "out", required=True, type=click.Path(file_okay=False), help="the report directory")
@click.option("--quick", is_flag=True, help="a reduced version (few demonstrations and trials), for tests")
@click.option("--jobs", type=click.IntRange(min=1), default=1, show_default=True)
@cluster_option
@click.option("--seed", type=int, default=0, show_default=True)
@click.option(
    "--trials",
    "hallway_trials",
    type=click.IntRange(min=1),
    default=None,
    help="hallway trials per policy instead of the paper's 1,000 (quick: 12)",
)
@click.option(
    "--door-trials",
    type=click.IntRange(min=1),
    default=None,
    help="door trials per policy instead of the paper's 200 (quick: 8)",
)
@guarded
def experiment_cmd(name: str, out: str, quick: bool, jobs: int, cluster: str | None, seed: int,
                   hallway_trials: int | None, door_trials: int | None) -> None:
    """Reproduce one of the paper's experiments (or all): DIR/NAME.md with tables, figures, policies, JSON."""
    from idipsc.eval import experiments
    from idipsc.eval.report import Check

    with opened(jobs, cluster) as workers, progress_bars(workers) as bars:
        ctx = experiments.Context(
            Path(out),
            quick=quick,
            jobs=jobs,
            seed=seed,
            workers=workers,
            progress=bars,
            note=_note,
            hallway_trials=hallway_trials,
            door_trials=door_trials,
        )
        data = experiments.run(name, ctx)
    parts = [data[n] for n in experiments.EXPERIMENTS] if name == "all" else [data]
    checks = [Check.from_dict(c) for d in parts for c in d["checks"]]
    for c in checks:
        click.echo(f"{'met    ' if c.ok else 'NOT MET'}  {c.claim}: {c.measured}")
    click.echo(f"report: {Path(out) / (name + '.md')}")


@main.command("demo")
@click.option("--out", "out", required=True, type=click.Path(file_okay=False), help="where the report goes")
@click.option("--jobs", type=click.IntRange(min=1), default=2, show_default=True)
@click.option("--seed", type=int, default=0, show_default=True)
@guarded
def demo_cmd(out: str, jobs: int, seed: int) -> None:
    """The whole loop in a few minutes: record door demonstrations, repair examples/nice.asp, evaluate it
    before and after on door trials, emit C and compile it, and say where the report is."""
    from idipsc.eval import demo

    with progress_bars() as bars:
        res = demo.run(Path(out), jobs=jobs, seed=seed, progress=bars, note=_note)
    for line in res.summary_lines():
        click.echo(line)
