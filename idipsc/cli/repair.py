"""`idipsc repair POLICY DEMOS... -o OUT.asp`: the IDIPS loop on the command line."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from idipsc.analysis.lenient import REPAIR_LENIENCY
from idipsc.analysis.localize import MIN_SCORE
from idipsc.analysis.parts import part_scores
from idipsc.cli.base import EXIT_NO_SOLUTION, Reporter, guarded, main
from idipsc.cli.check_demos import format_parts, switch_lines
from idipsc.cli.demo_options import DemoOptions, demo_options, read_demos
from idipsc.demos.examples import Examples
from idipsc.diagnostics import ProgramError, error
from idipsc.fileio import check_output, write_atomic
from idipsc.pipeline import Compilation, compile_file
from idipsc.synth.enumerate import load_feature_spec
from idipsc.synth.idips import Options, RepairResult, repair

# How many examples --explain lists per change before it only counts the rest.
_EXPLAIN_LIMIT = 20


def _read_policy(path: str, hint: str = "POLICY") -> str:
    try:
        return Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ProgramError(error("syntax", f"{path} is not UTF-8 text ({exc.reason})", None)) from exc
    except OSError as exc:
        raise click.BadParameter(f"{path}: {exc.strerror}", param_hint=hint) from exc


def _fmt(x: float | None) -> str:
    return "new" if x is None else f"{x:.3f}"


def _harmful_parts(res: RepairResult, check: Compilation, demos: Examples) -> list[str]:
    """The repaired policy's `||` parts that alone misfire more often than they switch rightly (as `idipsc
    check` lists them): repair never deletes what the user wrote (--origin), so that is left to the user.
    Nothing for a sketch."""
    lowered = check.lowered
    if check.policy is None or lowered is None or lowered.pred_holes or lowered.param_holes:
        return []
    return format_parts(part_scores(check.policy, demos, res.after), check.policy, check.sources)


def _list_examples(label: str, indices: tuple[int, ...], demos: Examples) -> None:
    for i in indices[:_EXPLAIN_LIMIT]:
        prev, nxt = demos.domain.actions[demos.prev[i]], demos.domain.actions[demos.next[i]]
        src = f" {demos.source[i]}" if demos.source else ""
        click.echo(f"      {label}: #{i} episode {demos.episode[i]} t={demos.t[i]:g} {prev} → {nxt}{src}")
    rest = len(indices) - _EXPLAIN_LIMIT
    if rest > 0:
        click.echo(f"      … and {rest} more {label}")


def _report(res: RepairResult, demos: Examples, explain: bool, parts: list[str]) -> None:
    a, b = res.before, res.after
    click.echo("predicates (score on the demonstrations, before → after):")
    for s in res.scores:
        mark = "" if s.after >= a.min_score else "   below --min-score"
        click.echo(f"  line {s.line:>4}  {s.source} → {s.target}: {_fmt(s.before)} → {_fmt(s.after)}{mark}")
    for m in b.missing:
        click.echo(f"  missing    {m.source} → {m.target}: {m.count} demonstrated switches, no line")
    click.echo(
        f"satisfaction: {a.satisfaction:.3f} → {b.satisfaction:.3f} (always stay {b.baseline_stay:.3f}, "
        f"transition recall {a.transition_recall:.3f} → {b.transition_recall:.3f}, precision "
        f"{a.transition_precision:.3f} → {b.transition_precision:.3f}, closed loop {a.closed_loop:.3f} → "
        f"{b.closed_loop:.3f})"
    )
    for line in switch_lines(b.switches, indent="", before=a.switches):
        click.echo(line)
    if res.keep_before is not None and res.keep_after is not None:
        click.echo(f"kept demonstrations: {res.keep_before:.3f} → {res.keep_after:.3f}")
    click.echo(f"changes: {len(res.changes)}")
    for c in res.changes:
        click.echo(f"  {c.kind:<8} {c.source} → {c.target}: {c.before:.3f} → {c.after:.3f}  {c.detail} [{c.status}]")
        if explain:
            click.echo(f"      fixes {len(c.newly_satisfied)} examples, breaks {len(c.newly_broken)}")
            _list_examples("now right", c.newly_satisfied, demos)
            _list_examples("now wrong", c.newly_broken, demos)
    for line in parts:
        click.echo(line)
    for note in res.notes:
        click.echo(f"note: {note}")
    if res.diff:
        click.echo(res.diff, nl=False)


@main.command("repair")
@click.argument("policy", type=click.Path(exists=True, dir_okay=False))
@click.argument("demos", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option(
    "-o",
    "--output",
    "output",
    required=True,
    type=click.Path(dir_okay=False),
    help="where to write the repaired policy (may be POLICY itself: written only on success)",
)
@click.option("--params-only", is_flag=True, help="stop after parameter optimization (SRTR)")
@click.option(
    "--min-score",
    type=click.FloatRange(0.0, 1.0),
    default=MIN_SCORE,
    show_default=True,
    help="a line scoring below this on the demonstrations is faulty; where corrections (`record --correct`) "
    "are among them, the door experiment's rounds use 0.95",
)
@click.option(
    "--keep",
    "keep",
    multiple=True,
    type=click.Path(dir_okay=False),
    help="previously working demonstrations whose satisfaction must not drop (repeatable)",
)
@click.option(
    "--origin",
    type=click.Path(exists=True, dir_okay=False),
    default=None,
    help="the policy earlier repairs started from: its conditions are kept, and conditions repairs added since "
    "are dropped where they no longer pay (default: POLICY, whose every condition is kept)",
)
@click.option("--keep-holes", is_flag=True, help="write the sketch (`P && ??`) instead of filling the holes")
@click.option("--explain", is_flag=True, help="list, for each change, the examples it now gets right")
@click.option(
    "--timeout",
    type=click.FloatRange(min=0.0, min_open=True),
    default=None,
    help="seconds for the whole run; out of time gives the best policy so far",
)
@click.option(
    "--call-timeout",
    type=click.FloatRange(min=0.0, min_open=True),
    default=3.0,
    show_default=True,
    help="budget per z3 parameter-optimization call, in seconds of z3 work (counted in z3 resource units, "
    "so the result does not depend on the machine's load)",
)
@click.option("--write-partial", is_flag=True, help="write the output even if --min-score is not reached")
@click.option(
    "--jobs",
    type=click.IntRange(min=1),
    default=1,
    show_default=True,
    help="processes for candidate scoring (the output is the same for any value)",
)
@click.option("--feature-depth", type=click.IntRange(1, 4), default=2, show_default=True)
@click.option("--max-atoms", type=click.IntRange(1, 6), default=3, show_default=True)
@click.option(
    "--features",
    "features",
    type=click.Path(dir_okay=False),
    default=None,
    help="a feature spec file restricting the roots and operators of synthesized holes",
)
@click.option(
    "--tolerance",
    type=click.IntRange(min=0),
    default=3,
    show_default=True,
    help="steps of slack when matching switches (transition recall/precision)",
)
@click.option(
    "--leniency",
    type=click.IntRange(min=0),
    default=REPAIR_LENIENCY,
    show_default=True,
    help="steps before a demonstrated switch whose 'stay' labels do not count against its line "
    "(the demonstrator's reaction delay)",
)
@demo_options
@guarded
def repair_cmd(
    policy: str,
    demos: tuple[str, ...],
    output: str,
    params_only: bool,
    min_score: float,
    keep: tuple[str, ...],
    origin: str | None,
    keep_holes: bool,
    explain: bool,
    timeout: float | None,
    call_timeout: float,
    write_partial: bool,
    jobs: int,
    feature_depth: int,
    max_atoms: int,
    features: str | None,
    tolerance: int,
    leniency: int,
    demo_opts: DemoOptions,
) -> None:
    """Repair POLICY so that it agrees with DEMOS: parameters first, then predicate extensions."""
    check_output(output)  # a FIFO, a device, a file as parent: exit 2 now, not after the repair
    text = _read_policy(policy)
    comp = compile_file(policy, text=text)
    if not comp.ok or comp.policy is None:
        raise ProgramError([d for d in comp.diagnostics if d.is_error] or [error("syntax", "no program", None)])
    domain = comp.policy.domain
    reporter = Reporter()
    examples = read_demos(list(demos), domain, demo_opts, reporter, expected_by=policy)
    kept = read_demos(list(keep), domain, demo_opts, reporter, expected_by=policy) if keep else None
    spec = load_feature_spec(features) if features else None
    opts = Options(
        min_score=min_score,
        params_only=params_only,
        keep_holes=keep_holes,
        timeout=timeout,
        call_timeout=call_timeout,
        jobs=jobs,
        feature_depth=feature_depth,
        max_atoms=max_atoms,
        tolerance=tolerance,
        leniency=leniency,
        features=spec,
        origin=None if origin is None else _read_policy(origin, "--origin"),
    )
    res = repair(policy, text, examples, kept, opts)
    # The output must check before it is written: a repair that breaks the program is a bug, never a file.
    check = compile_file(policy, text=res.text)
    if not check.ok:
        raise AssertionError(
            "the repaired policy does not type-check: " + "; ".join(d.message for d in check.diagnostics if d.is_error)
        )
    _report(res, examples, explain, _harmful_parts(res, check, examples))
    same = Path(output).resolve() == Path(policy).resolve()
    if res.reached:
        write_atomic(output, res.text)
        return
    why = "out of time" if res.timed_out else "no repair found"
    if write_partial and not same:
        write_atomic(output, res.text)
        click.echo(
            f"idipsc: {why}: --min-score {min_score} not reached; wrote the partial repair to {output}",
            err=True,
        )
    elif write_partial:
        click.echo(
            f"idipsc: {why}: --min-score {min_score} not reached; {output} is the input, left unchanged",
            err=True,
        )
    else:
        click.echo(
            f"idipsc: {why}: --min-score {min_score} not reached; nothing written "
            "(--write-partial writes the best found)",
            err=True,
        )
    sys.exit(EXIT_NO_SOLUTION)
