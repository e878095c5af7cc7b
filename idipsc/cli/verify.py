"""`idipsc verify POLICY.asp`: prove each `property` of a policy, or refute it with a replayed counterexample."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from idipsc.cli.base import (
    EXIT_BAD_INPUT,
    EXIT_DIAGNOSTICS,
    EXIT_NO_SOLUTION,
    EXIT_OK,
    Reporter,
    guarded,
    main,
    open_document,
)
from idipsc.cli.check import caret_text, read_program
from idipsc.diagnostics import error
from idipsc.pipeline import compile_file


@main.command("verify")
@click.argument("policy", type=click.Path(exists=True, dir_okay=False, readable=True, path_type=Path))
@click.option("--format", "format", type=click.Choice(["text", "json"]), default="text", show_default=True,
              help="text: a line per property on stdout, counterexamples as diagnostics on stderr; json: one "
                   "document on stdout (docs/JSON.md)")
@click.option("--counterexamples", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="write each counterexample as a demonstration (JSON lines, docs/DEMOS.md) labelled with the "
                   "action the property demands, for `idipsc repair`")
@click.option("--timeout", type=click.FloatRange(min=0.01), default=None,
              help="z3's work budget per solver call, in seconds of work (a deterministic count, z3's rlimit); "
                   "a property that needs more is unknown  [default: 10]")
@click.pass_context
@guarded
def verify(ctx: click.Context, /, policy: Path, format: str, counterexamples: Path | None,
           timeout: float | None) -> None:
    """Prove the properties of POLICY (docs/VERIFY.md).

    Each `property` is proved (no state, under the `assume` lines, breaks it), violated (a counterexample,
    replayed on the interpreter) or unknown (the solver's limit was reached, or its model of floating point
    is too coarse to decide). Exit status: 0 when every property is proved, 1 when one is violated (or the
    program has errors, as `check`), 3 when POLICY cannot be read, 4 when some are unknown and none is
    violated.
    """
    from idipsc.verify import DEFAULT_TIMEOUT, check_policy  # z3: only when verifying
    from idipsc.verify.report import diagnostics, outcome_json, summary_line, totals_line
    from idipsc.verify.vacuity import vacuity_warnings

    doc = open_document(file=str(policy), properties=[]) if format == "json" else None
    reporter = Reporter(format)
    text, bad = read_program(policy)
    if bad is not None:
        if bad.span is not None:
            reporter.add_source(str(policy), caret_text(policy))
        reporter.emit([bad])
        ctx.exit(EXIT_BAD_INPUT)
    comp = compile_file(policy, text)
    reporter.sources.update(comp.sources)
    lowered = comp.lowered
    if comp.ok and lowered is not None and (lowered.pred_holes or lowered.param_holes):
        comp.diagnostics.append(error("has-holes", f"{policy} has holes (`??`); fill them with `idipsc synth` "
                                      "first", None))
    if comp.ok and comp.policy is not None:
        comp.diagnostics.extend(vacuity_warnings(comp.policy))
    reporter.emit(comp.diagnostics)
    if comp.unreadable:
        ctx.exit(EXIT_BAD_INPUT)
    if not comp.ok or comp.policy is None:
        ctx.exit(EXIT_DIAGNOSTICS)
    checked = comp.policy
    outcomes = check_policy(checked, budget_s=DEFAULT_TIMEOUT if timeout is None else timeout)
    for o in outcomes:
        reporter.emit(diagnostics(checked, o))
        if doc is not None:
            doc["properties"].append(outcome_json(o))
        else:
            click.echo(summary_line(str(policy), o))
    if doc is None:
        click.echo(totals_line(str(policy), outcomes) if outcomes else f"{policy}: no properties")
    if counterexamples is not None:
        _write_counterexamples(counterexamples, checked, outcomes)
    statuses = {o.status for o in outcomes}
    ctx.exit(EXIT_DIAGNOSTICS if "violated" in statuses else EXIT_NO_SOLUTION if "unknown" in statuses
             else EXIT_OK)


def _write_counterexamples(path: Path, policy: Any, outcomes: list[Any]) -> None:
    from idipsc.demos.jsonl import write_jsonl
    from idipsc.verify.demos import counterexample_demos

    examples, notes = counterexample_demos(policy, outcomes)
    for note in notes:
        click.echo(f"note: {note}", err=True)
    write_jsonl(path, examples)
    click.echo(f"wrote {len(examples)} counterexample{'' if len(examples) == 1 else 's'} to {path}", err=True)


__all__ = ["verify"]
