"""`idipsc check POLICY DEMOS...`: score a policy on demonstrations, per transition predicate and overall.

The exit status of a successful scoring is 0, whatever the scores: a report is not a failure. Give
`--fail-under S` to turn it into a gate: exit 4 (EXIT_NO_SOLUTION, "did not meet the score") when the
satisfaction is below S. Faulty predicates are marked in the report, never an exit status of their own.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

import click

from idipsc import ir
from idipsc.analysis.lenient import REPAIR_LENIENCY
from idipsc.analysis.localize import MIN_SCORE, SWITCH_REPLAY, Localization, SwitchScores, TransitionScore, localize
from idipsc.analysis.parts import PartScore, part_scores
from idipsc.cli.base import EXIT_NO_SOLUTION, EXIT_OK, Reporter
from idipsc.cli.demo_options import demo_options, load_kwargs
from idipsc.demos.examples import Examples
from idipsc.demos.load import load_many
from idipsc.diagnostics import Diagnostic, ProgramError, error
from idipsc.ir_print import format_expr
from idipsc.pipeline import Compilation

F = TypeVar("F", bound=Callable[..., Any])

_SOURCE_WIDTH = 48  # characters of the `to` line shown in the table


def _score_options(f: F) -> F:
    f = click.option("--fail-under", type=click.FloatRange(0.0, 1.0), default=None, metavar="SCORE",
                     help="exit 4 when the satisfaction on the demonstrations is below SCORE")(f)
    f = click.option("--switch-window", "--tolerance", "tolerance", type=click.IntRange(0), default=3,
                     show_default=True, metavar="K",
                     help="a switch counts as caught when the policy makes it within ±K steps")(f)
    f = click.option("--min-score", type=click.FloatRange(0.0, 1.0), default=MIN_SCORE, show_default=True,
                     help="a transition predicate scoring below this is reported faulty")(f)
    f = click.option("--leniency", type=click.IntRange(0), default=REPAIR_LENIENCY, show_default=True,
                     metavar="K", help="stays within K steps before a demonstrated switch are not false "
                     "positives of its line (as repair judges lines)")(f)
    return f


def demo_score_options(f: F) -> F:
    """Add the options of demonstration scoring, and the shared demo-reader options, to a click command."""
    return demo_options(_score_options(f))


def _load(paths: Sequence[Path], policy: ir.Policy, options: dict[str, Any],
          notes: list[Diagnostic]) -> Examples:
    # expected_by: a file of another domain than the policy's is an error, not silently relabelled
    return load_many(list(paths), policy.domain, notes=notes, expected_by=policy.path, **load_kwargs(options))


def _source_text(rule: ir.Rule, sources: dict[str, str]) -> str:
    text = sources.get(rule.span.file)
    if text is None:
        return f"to {rule.target} when …"
    lines = text.splitlines()
    first = lines[rule.line - 1].strip() if 0 < rule.line <= len(lines) else f"to {rule.target} when …"
    if rule.span.end_line > rule.span.line:
        first += " …"
    return first if len(first) <= _SOURCE_WIDTH else first[: _SOURCE_WIDTH - 1] + "…"


def _share(k: int, n: int) -> str:
    return f"{k}/{n}"


def _part_text(e: ir.Expr, sources: dict[str, str]) -> str:
    """A part of a predicate as written, or in the canonical form when it comes from elsewhere."""
    text = sources.get(e.span.file)
    if text is not None and e.span.end_pos > e.span.start_pos:
        return " ".join(text[e.span.start_pos : e.span.end_pos].split())
    return format_expr(e)


def format_parts(parts: Sequence[PartScore], policy: ir.Policy, sources: dict[str, str]) -> list[str]:
    """One line per `||` part that alone fires wrongly more often than rightly (a candidate to delete)."""
    out = []
    for p in parts:
        if p.harmful:
            rule = policy.rules[p.rule_index]
            out.append(f"  line {rule.line} ({rule.source} → {rule.target}), part {p.part + 1} of {p.parts}: "
                       f"`{_part_text(p.expr, sources)}` alone fires wrongly {p.alone_wrong}×, rightly "
                       f"{p.alone_right}×")
    if out:
        out.insert(0, "parts of `||` lines that do more harm than good (delete or retune them; repair only adds):")
    return out


def switch_lines(sw: SwitchScores, indent: str = "  ", before: SwitchScores | None = None) -> list[str]:
    """The switch scores, overall and per kind a → b (check, synth and repair print them); with `before`
    (repair), the overall figures as `before → after`."""
    def was(now: int, then: int) -> str:
        return str(now) if before is None else f"{then} → {now}"

    b = before
    lines = [f"{indent}switches within ±{sw.window} steps (replayed {SWITCH_REPLAY}): "
             f"{was(sw.caught, b.caught if b else 0)}/{sw.demonstrated} demonstrated switches caught, "
             f"{was(sw.right, b.right if b else 0)}/{was(sw.predicted, b.predicted if b else 0)} "
             "predicted switches right"]
    for t in sw.transitions:
        lines.append(f"{indent}  {t.source} → {t.target}{'' if b is None else ' (after)'}: caught {t.caught}/"
                     f"{t.demonstrated}, "
                     f"right {t.right}/{t.predicted}")
    return lines


def format_report(loc: Localization, policy: ir.Policy, sources: dict[str, str],
                  demos: Sequence[Path], parts: Sequence[PartScore] = ()) -> str:
    """The human table: one row per `to` line, then the overall scores."""
    names = ", ".join(str(p) for p in demos)
    out = [f"{policy.path} on {names}: {loc.examples} examples"]
    width = max([len(a) for a in policy.domain.actions] + [4])
    head = (f"  {'from':<{width}}  {'to':<{width}}  {'line':>5}  {'source':<{_SOURCE_WIDTH}}  "
            f"{'pos':>7} {'neg':>7} {'FP':>6} {'FN':>6}  score")
    out.append(head)

    def row(t: TransitionScore) -> str:
        rule = policy.rules[t.rule_index]
        mark, flag = ("*", "  faulty") if t.faulty else (" ", "")
        return (f"{mark} {t.source:<{width}}  {t.target:<{width}}  {t.line:>5}  "
                f"{_source_text(rule, sources):<{_SOURCE_WIDTH}}  {t.positives:>7} {t.negatives:>7} "
                f"{t.false_positives:>6} {t.false_negatives:>6}  {t.score:.3f}{flag}")

    out.extend(row(t) for t in loc.transitions)
    if not loc.transitions:
        out.append("  (the policy has no `to` lines)")
    out.extend(format_parts(parts, policy, sources))
    faulty = len(loc.faulty)
    out.append(f"faulty: {faulty} of {len(loc.transitions)} predicates score below {loc.min_score:g} "
               "or fire wrongly (or miss switches) more often than rightly" + (" (marked *)" if faulty else ""))
    lenient = (f", {loc.lenient_satisfaction:.4f} forgiving switches up to {loc.leniency} steps early"
               if loc.leniency else "")
    out.append(f"satisfaction {loc.satisfaction:.4f} (always stay {loc.baseline_stay:.4f}){lenient}")
    out.append(f"transitions within ±{loc.tolerance} steps, open loop (each example from its demonstrated "
               f"action): recall {loc.transition_recall:.3f} "
               f"({_share(loc.caught_switches, loc.demonstrated_switches)} demonstrated switches made), "
               f"precision {loc.transition_precision:.3f} "
               f"({_share(loc.matched_policy_switches, loc.policy_switches)} of the policy's switches)")
    out.append(f"closed loop {loc.closed_loop:.4f}")
    out.extend(switch_lines(loc.switches, indent=""))
    if loc.missing:
        listed = ", ".join(f"{m.source} → {m.target} ×{m.count}" for m in loc.missing)
        out.append(f"unexplained: {loc.unexplained} examples (switches no line can make: {listed})")
    else:
        out.append("unexplained: 0 examples")
    return "\n".join(out)


def report_json(loc: Localization, parts: Sequence[PartScore], policy: ir.Policy,
                demos: Sequence[Path]) -> dict[str, Any]:
    """The report as the `demos` entry of a policy in `check`'s JSON document (docs/JSON.md)."""
    return {"files": [str(p) for p in demos], **loc.to_json(),
            "parts": [{"line": policy.rules[p.rule_index].line, **p.to_json()} for p in parts]}


def score(policy: ir.Policy, compilation: Compilation, demo_paths: Sequence[Path],
          options: dict[str, Any], into: dict[str, Any] | None = None) -> int:
    """Load the demonstrations against the policy's domain, localize faults, print the report, or with
    `into` (the policy's entry of the JSON document) store it there as `demos`.

    Returns the exit code (see the module docstring). Unreadable demonstrations, or demonstrations of
    another domain, raise InputFileError, which the calling command turns into a diagnostic and exit 3.
    """
    lowered = compilation.lowered
    if lowered is not None and (lowered.pred_holes or lowered.param_holes):
        raise ProgramError(error("has-holes", f"{compilation.path} has holes (`??`): it cannot be scored on "
                                 "demonstrations; fill them with `idipsc synth` first", None))
    fmt = str(options.get("format") or "text")
    notes: list[Diagnostic] = []
    examples = _load(demo_paths, policy, options, notes)
    Reporter(fmt).emit(notes)
    loc = localize(policy, examples, min_score=float(options.get("min_score", MIN_SCORE)),
                   tolerance=int(options.get("tolerance", 3)),
                   leniency=int(options.get("leniency", REPAIR_LENIENCY)))
    parts = part_scores(policy, examples, loc)
    if into is not None:
        into["demos"] = report_json(loc, parts, policy, demo_paths)
    else:
        click.echo(format_report(loc, policy, compilation.sources, demo_paths, parts))
    fail_under = options.get("fail_under")
    if fail_under is not None and loc.satisfaction < float(fail_under):
        return EXIT_NO_SOLUTION
    return EXIT_OK


__all__ = ["demo_score_options", "format_report", "report_json", "score", "switch_lines"]
