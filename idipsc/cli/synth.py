"""`idipsc synth DEMOS... --domain NAME -o OUT.asp` (from scratch) and `idipsc synth SKETCH.asp DEMOS...`."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import click
import numpy as np

from idipsc.analysis.lenient import SYNTH_LENIENCY
from idipsc.analysis.localize import Localization, localize
from idipsc.cli.base import EXIT_INTERNAL, EXIT_NO_SOLUTION, Reporter, guarded, main, write_atomic
from idipsc.cli.check_demos import switch_lines
from idipsc.demos.examples import Examples, IntArray, concat
from idipsc.diagnostics import Diagnostic, ProgramError, error
from idipsc.domain import Domain
from idipsc.fileio import check_output
from idipsc.ir import Policy
from idipsc.pipeline import compile_file
from idipsc.synth import ldips
from idipsc.synth.enumerate import (
    FeatureSet,
    FeatureSpec,
    FeatureSpecError,
    build_features,
    load_feature_spec,
    robot_frame,
    slot_guards,
)
from idipsc.synth.objective import SWITCH_WINDOW, LineEvents
from idipsc.synth.sketch_properties import MAX_ROUNDS, KeptFill, fill_keeping_properties


def _domain_named(name: str) -> Domain:
    comp = compile_file(f"<domain {name}>", text=f"use {name};\n")
    if not comp.ok or comp.policy is None:
        raise click.BadParameter(f"no stdlib domain named {name!r}", param_hint="--domain")
    return comp.policy.domain


def _load(paths: list[str], domain: Domain | None, window: int | None, salvage: bool,
          expected_by: str | None) -> tuple[Examples, IntArray]:
    """The demonstrations and the file each example came from; with a domain (the sketch's or --domain's),
    a file of another one is exit 3."""
    from idipsc.demos import load  # the readers pull in mcap and friends: only when needed
    from idipsc.demos.window import window_mask

    notes: list[Diagnostic] = []
    parts: list[Examples] = []
    want = domain
    for p in paths:  # one by one (as load_many does) to know where each file's examples are
        parts.append(load.load_many([p], want, notes=notes, expected_by=expected_by if domain is not None
                                    else None, salvage=salvage))
        want = want or parts[-1].domain
    Reporter().emit(notes)  # what --salvage kept, defaults filled in: warnings, on stderr
    examples = concat(parts) if len(parts) > 1 else parts[0]
    groups = np.concatenate([np.full(len(x), k, dtype=np.int64) for k, x in enumerate(parts)])
    if window is not None:
        keep = window_mask(examples, window)
        examples, groups = examples.subset(keep), groups[keep]
    return examples, groups


def _events(e: LineEvents | None) -> str:
    return "—" if e is None else f"{e.caught}/{e.demonstrated} caught, {e.spurious} spurious"


def _rule_lines(r: ldips.RuleReport) -> list[str]:
    if r.kept:
        state = ""
    elif r.held_out is not None:
        state = "  (left out: on data it was not fitted to it switches wrongly as often as rightly, or more)"
    elif r.fitted is not None:
        state = "  (left out: it gains too few switches for its atoms)"
    else:
        state = "  (left out: no predicate beats staying)"
    flag = "  [timed out]" if r.timed_out else ""
    lines = [f"  {r.source} -> {r.target}: {r.text}",
             f"      score {r.score:.4f} on {r.positives} pos / {r.negatives} neg{state}{flag}"]
    if r.fitted is not None:
        lines.append(f"      switches: fitted {_events(r.fitted)}; held out {_events(r.held_out)}")
    if r.margins:
        lines.append("      margins: " + ", ".join(f"{name} {m:.3g}" for name, m in r.margins))
    return lines


def _report(out: ldips.SynthOutput, loc: Localization | None, seconds: float, n_features: int,
            enumerated: int, validation: str | None = None) -> list[str]:
    lines = [f"idipsc synth: {n_features} features ({enumerated} enumerated), {seconds:.2f} s"]
    if validation is not None:
        lines.append(f"  choices checked: {validation}")
    for r in out.rules:
        lines.extend(_rule_lines(r))
    if loc is not None:
        lines.append(f"  satisfaction {loc.satisfaction:.4f} (always stay {loc.baseline_stay:.4f}), "
                     f"transition recall {loc.transition_recall:.3f}, "
                     f"precision {loc.transition_precision:.3f}, "
                     f"closed loop {loc.closed_loop:.4f}, on {loc.examples} examples")
        lines.extend(switch_lines(loc.switches))
    if out.timed_out:
        lines.append("  out of time: this is the best found so far")
    return lines


def _property_lines(kept: KeptFill | None) -> tuple[list[str], bool]:
    """What keeping the sketch's properties took, and whether the fill is refused (one is still violated)."""
    if kept is None:
        return [], False
    lines = [f"  {note}" for note in kept.notes]
    if kept.unknown:
        lines.append(f"  not proved within the solver's budget: {', '.join(kept.unknown)} (idipsc verify)")
    if kept.violated:
        lines.append(f"  refused: the fill violates {', '.join(kept.violated)}, and no fill found in "
                     f"{MAX_ROUNDS} rounds of counterexamples keeps it (idipsc verify shows one)")
    return lines, bool(kept.violated)


def _constant_lines(policy: Policy) -> list[str]:
    """A refusal per line whose condition can never hold, or always holds, under the assumptions, with its
    thresholds as filled (lines are cut between demonstrations: only assumptions they break make one)."""
    from idipsc.verify.conditions import constant_lines  # z3's model of the program only here

    return [f"  refused: line {rule.line} ({rule.source} -> {rule.target}) "
            f"{'always holds' if truth else 'can never hold'} under the assumptions"
            for rule, truth in constant_lines(policy)]


@main.command("synth")
@click.argument("inputs", nargs=-1, required=True, type=click.Path(exists=True, dir_okay=False))
@click.option("--domain", "domain_name", default=None,
              help="stdlib domain of the demonstrations (e.g. socnav)")
@click.option("-o", "--output", type=click.Path(dir_okay=False), default=None, help="write the policy here")
@click.option("--feature-depth", type=click.IntRange(0, 4), default=2, show_default=True,
              help="operators per enumerated feature (vector components are free)")
@click.option("--max-atoms", type=click.IntRange(1, 3), default=3, show_default=True)
@click.option("--features", "features_file", type=click.Path(exists=True, dir_okay=False), default=None,
              help="TOML file restricting the inputs and operators of features")
@click.option("--timeout", type=click.FloatRange(min=0.0, min_open=True), default=None,
              help="seconds for the whole run and for each predicate search")
@click.option("--min-score", type=click.FloatRange(0.0, 1.0), default=0.0, show_default=True,
              help="exit 4 when the policy's satisfaction on the demonstrations is below this")
@click.option("--write-partial", is_flag=True,
              help="write the output even when out of time or below --min-score")
@click.option("--jobs", type=click.IntRange(1), default=1, show_default=True,
              help="processes scoring candidates (the output does not depend on it)")
@click.option("--window", type=click.IntRange(0), default=None,
              help="keep only examples within K steps of a switch (a speed option, off by default)")
@click.option("--leniency", type=click.IntRange(0), default=SYNTH_LENIENCY, show_default=True,
              help="steps before a demonstrated switch whose 'stay' labels do not count against its line "
                   "(the demonstrator's reaction delay)")
@click.option("--salvage", is_flag=True, help="read damaged demonstration files up to the first bad record")
@click.option("--objective", type=click.Choice(["switches", "examples"]), default="switches", show_default=True,
              help="score lines in switches made right and wrong, checked on files (or episodes) they were not "
                   "fitted to; or in examples, as the library's experiments do")
@click.option("--switch-window", type=click.IntRange(0), default=SWITCH_WINDOW, show_default=True, metavar="K",
              help="a predicted switch matches a demonstrated one within ±K steps (learning and the report)")
@guarded
def synth_command(inputs: tuple[str, ...], domain_name: str | None, output: str | None, feature_depth: int,
                  max_atoms: int, features_file: str | None, timeout: float | None, min_score: float,
                  write_partial: bool, jobs: int, window: int | None, leniency: int, salvage: bool,
                  objective: str, switch_window: int) -> None:
    """Synthesize a policy from demonstrations, or fill the holes of SKETCH.asp (first argument)."""
    start = time.monotonic()
    if output is not None:
        check_output(output)  # a FIFO, a device, a file as parent: exit 2 now, not after the search
    sketch = inputs[0] if inputs[0].endswith(".asp") else None
    demos = list(inputs[1:] if sketch else inputs)
    if not demos:
        raise click.UsageError("no demonstration files given")
    if any(d.endswith(".asp") for d in demos):
        raise click.UsageError("only the first argument may be a policy sketch (.asp)")
    spec: FeatureSpec | None = None
    if features_file is not None:
        try:
            spec = load_feature_spec(features_file)
        except FeatureSpecError as exc:
            raise click.BadParameter(str(exc), param_hint="--features") from exc
    comp = None
    sketch_text = ""
    if sketch is not None:
        sketch_text = Path(sketch).read_text(encoding="utf-8")
        comp = compile_file(sketch, text=sketch_text)
        if not comp.ok or comp.policy is None:
            raise ProgramError([d for d in comp.diagnostics if d.is_error])
        domain: Domain | None = comp.policy.domain
        if domain_name is not None and domain_name != comp.policy.domain.name:
            raise click.UsageError(f"--domain {domain_name} but the sketch is of domain "
                                   f"{comp.policy.domain.name}")
    else:
        domain = _domain_named(domain_name) if domain_name is not None else None
        if domain is None and not all(d.endswith(".json") for d in demos):
            raise click.UsageError("give --domain NAME (only pips .json files carry their own domain)")
    examples, groups = _load(demos, domain, window, salvage, sketch or domain_name)
    sequential = objective == "switches"
    frame = robot_frame(examples) if sequential else None
    try:
        features = build_features(examples, depth=feature_depth, restrict=spec, frame=frame,
                                  guards=slot_guards(examples, frame) if sequential else ())
    except FeatureSpecError as exc:
        raise click.BadParameter(str(exc), param_hint="--features") from exc
    opts = ldips.Options(max_atoms=max_atoms, deadline=None if timeout is None else start + timeout,
                         call_timeout=timeout, jobs=jobs, leniency=leniency,
                         objective="switches" if sequential else "examples", switch_window=switch_window)
    validation = ldips.validation_folds(examples, groups)[1] if sequential and comp is None else None
    out_path = output or (sketch or "synthesized.asp")
    kept: KeptFill | None = None
    if comp is not None:

        def features_of(ex: Examples) -> FeatureSet:  # the demonstrations and any counterexamples learned
            if ex is examples:
                return features
            return build_features(ex, depth=feature_depth, restrict=spec, frame=frame,
                                  guards=slot_guards(ex, frame) if sequential else ())

        try:
            kept = fill_keeping_properties(comp, sketch_text, examples, features_of, opts)
        except ldips.SketchError as exc:
            raise ProgramError(error("has-holes", f"cannot fill this sketch: {exc}", None)) from exc
        out = kept.output
    else:
        rules, reports, timed_out = ldips.synthesize_policy(examples, features, opts, groups)
        names = ", ".join(Path(d).name for d in demos)
        header = f"// synthesized by idipsc synth from {len(examples)} examples ({names})\n"
        text = ldips.policy_text(examples.domain, rules, header)
        out = ldips.SynthOutput(text, tuple(reports), timed_out)
    # A sketch's output is checked where the sketch stands, so that its relative `use "…"` still resolve.
    checked = compile_file(sketch if sketch is not None else out_path, text=out.text)
    if not checked.ok or checked.policy is None or (checked.lowered is not None and (
            checked.lowered.pred_holes or checked.lowered.param_holes)):
        click.echo("idipsc: internal error: the synthesized policy does not type-check "
                   "(a bug in idipsc, please report it):", err=True)
        for d in checked.diagnostics:
            click.echo(f"  {d.message}", err=True)
        sys.exit(EXIT_INTERNAL)
    same_actions = checked.policy.domain.actions == examples.domain.actions
    loc = localize(checked.policy, examples, tolerance=switch_window) if same_actions else None
    for line in _report(out, loc, time.monotonic() - start, len(features), features.enumerated, validation):
        click.echo(line, err=True)
    refused = _property_lines(kept)
    constant = _constant_lines(checked.policy)
    for line in [*refused[0], *constant]:
        click.echo(line, err=True)
    below = (loc is not None and loc.satisfaction < min_score) or refused[1] or bool(constant)
    if (out.timed_out or below) and not write_partial:
        click.echo("  no output written (give --write-partial to write it anyway)", err=True)
    elif output:
        write_atomic(output, out.text)
    else:
        click.echo(out.text, nl=False)
    if below:
        sys.exit(EXIT_NO_SOLUTION)


__all__ = ["synth_command"]
