"""`idipsc check FILE...`: parse, resolve and check policies, report diagnostics and a summary, score demos.

Demonstration files given after the policies (`.mcap`, `.jsonl`, `.json`) are scored by
`idipsc.cli.check_demos.score(policy, compilation, demo_paths, options, into=None) -> int | None`, where
`options` is the dict of this command's parameters (click's `ctx.params`, including the options that module
exports as `demo_score_options`), `into` the policy's entry of the JSON document (in JSON mode, where the
report goes instead of stdout) and the result is the exit code (None meaning 0).
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

import click

from idipsc import ast
from idipsc.cli.base import (
    EXIT_BAD_INPUT,
    EXIT_DIAGNOSTICS,
    EXIT_OK,
    Reporter,
    diagnostic_json,
    guarded,
    main,
    open_document,
)
from idipsc.diagnostics import LINE_BREAK, Diagnostic, Severity
from idipsc.fileio import SourceError, read_source
from idipsc.ir_print import format_policy
from idipsc.pipeline import STAGES, Compilation, compile_file
from idipsc.printer import format_text, print_expr, print_module, print_type, print_unit
from idipsc.resolve import Resolved, source_diagnostic

POLICY_SUFFIX = ".asp"
DEMO_SUFFIXES = (".mcap", ".jsonl", ".json")
_DEMOS_MODULE = "idipsc.cli.check_demos"

F = TypeVar("F", bound=Callable[..., Any])


def merge_options(f: F, extra: object) -> F:
    """Apply click option decorators (one, or a list) to a command function after its own options; an
    option whose name or flag the command already has (e.g. `--format`) is shared, not duplicated."""
    own = list(getattr(f, "__click_params__", []))
    decorators = list(extra) if isinstance(extra, list | tuple) else [extra] if callable(extra) else []
    for deco in reversed(decorators):
        f = deco(f)
    seen_names: set[str | None] = set()
    seen_flags: set[str] = set()
    kept: list[click.Parameter] = []
    for param in [*own, *(p for p in getattr(f, "__click_params__", []) if p not in own)]:
        if param.name in seen_names or seen_flags.intersection(param.opts):
            continue
        seen_names.add(param.name)
        seen_flags.update(param.opts)
        kept.append(param)
    f.__click_params__ = kept  # type: ignore[attr-defined]
    return f


def _scorer_available() -> bool:
    return importlib.util.find_spec(_DEMOS_MODULE) is not None


def _with_demo_options(f: F) -> F:
    """The demonstration scorer's options (`demo_score_options`), when that module is installed."""
    if not _scorer_available():
        return f
    return merge_options(f, getattr(importlib.import_module(_DEMOS_MODULE), "demo_score_options", ()))


def read_program(path: Path) -> tuple[str | None, Diagnostic | None]:
    """The file's text, or why it cannot be read as a program (bad-encoding at its first byte that is not
    UTF-8, bad-file if it is not a regular file or too large): either is exit 3."""
    try:
        return read_source(path), None
    except SourceError as exc:
        return None, source_diagnostic(exc, str(path), None)


def caret_text(path: Path) -> str:
    """The file as text for the caret lines of a diagnostic about it, whatever its bytes."""
    try:
        with path.open("rb") as f:
            return f.read(1 << 20).decode("utf-8", errors="replace")  # the bad bytes become U+FFFD
    except OSError:
        return ""


def format_symbols(resolved: Resolved) -> str:
    """The symbol table after `resolve`: every module loaded, and each symbol with where it is declared."""
    lines = ["modules " + ", ".join(m.path for m in resolved.modules), f"domain {resolved.domain_name}"]
    for sym in resolved.symbols.values():
        decl = sym.decl
        match decl:
            case ast.ActionDecl():
                text = f"action {sym.name}"
            case ast.InputDecl(size=size, type=typ):
                text = f"input {sym.name}{'' if size is None else f'[{size}]'}: {print_type(typ)}"
            case ast.ParamDecl(unit=unit, default=default):
                text = f"param {sym.name}: {print_unit(unit)} = {print_expr(default)}"
            case ast.FnDecl(params=params, ret=ret) | ast.ExternFn(params=params, ret=ret):
                args = ", ".join(f"{p.name.name}: {print_type(p.type)}" for p in params)
                kw = "fn" if isinstance(decl, ast.FnDecl) else "extern fn"
                text = f"{kw} {sym.name}({args}) -> {print_type(ret)}"
            case _:
                raise AssertionError(decl)
        lines.append(f"{text:<60} {sym.span}")
    return "\n".join(lines) + "\n"


def _dump(comp: Compilation, stage: str) -> str | None:
    root = comp.resolved.root
    if stage == "parse":
        source = comp.sources.get(root.path) if root is not None else None
        if root is None or source is None:
            return None if root is None else print_module(root)
        return format_text(LINE_BREAK.sub("\n", source), root.path)  # as fmt prints it, line ends and all
    if stage == "resolve":
        return None if root is None else format_symbols(comp.resolved)
    return None if comp.policy is None else format_policy(comp.policy)


def summarize(comp: Compilation) -> dict[str, Any]:
    """What `check` reports of one file: counts of errors, warnings, declarations and holes."""
    r = comp.resolved
    errors = sum(d.severity is Severity.ERROR for d in comp.diagnostics)
    out: dict[str, Any] = {
        "file": comp.path,
        "ok": comp.ok,
        "errors": errors,
        "warnings": len(comp.diagnostics) - errors,
        "domain": r.domain_name if r.root is not None else None,
        "actions": len(r.of_kind("action")),
        "inputs": len(r.of_kind("input")),
        "params": len(r.of_kind("param")),
        "rules": None,
        "holes": None,
    }
    if comp.policy is not None and comp.lowered is not None:
        out["rules"] = len(comp.policy.rules)
        out["holes"] = {"predicate": comp.lowered.pred_holes, "parameter": comp.lowered.param_holes}
    return out


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def summary_line(s: dict[str, Any]) -> str:
    warn = f", {_plural(s['warnings'], 'warning')}" if s["warnings"] else ""
    if not s["ok"] or s["holes"] is None:
        return f"{s['file']}: {_plural(s['errors'], 'error')}{warn}"
    holes = s["holes"]
    return (f"{s['file']}: ok{warn} (domain {s['domain']}): {_plural(s['actions'], 'action')}, "
            f"{_plural(s['inputs'], 'input')}, {_plural(s['params'], 'param')}, {_plural(s['rules'], 'rule')}; "
            f"holes: {holes['predicate']} predicate, {holes['parameter']} parameter")


def _split_files(files: Sequence[Path]) -> tuple[list[Path], list[Path]]:
    policies, demos = [], []
    for f in files:
        suffix = f.suffix.lower()
        if suffix == POLICY_SUFFIX:
            policies.append(f)
        elif suffix in DEMO_SUFFIXES:
            demos.append(f)
        else:
            raise click.UsageError(f"{f}: not a policy (.asp) nor demonstrations ({', '.join(DEMO_SUFFIXES)})")
    if not policies:
        raise click.UsageError("no policy (.asp file) given")
    return policies, demos


def _unreadable_summary(path: Path) -> dict[str, Any]:
    return {"file": str(path), "ok": False, "errors": 1, "warnings": 0, "domain": None, "actions": 0,
            "inputs": 0, "params": 0, "rules": None, "holes": None}


def _warn_vacuous(comp: Compilation) -> None:
    """Add a `vacuous` warning for each property whose `when` can never hold (docs/VERIFY.md). z3 is loaded
    only for a program that has properties, so `check` of any other stays as quick as it was."""
    if comp.ok and comp.policy is not None and comp.policy.properties:
        from idipsc.verify.vacuity import vacuity_warnings

        comp.diagnostics.extend(vacuity_warnings(comp.policy))


def _check_one(path: Path, reporter: Reporter, dump_after: str | None
               ) -> tuple[dict[str, Any], Compilation | None, str | None]:
    """Check one policy file: its summary (with its diagnostics), its compilation, and the dump asked for."""
    text, bad = read_program(path)
    if bad is not None:
        if bad.span is not None:
            reporter.add_source(str(path), caret_text(path))
        reporter.emit([bad])
        return {**_unreadable_summary(path), "diagnostics": [diagnostic_json(bad)]}, None, None
    comp = compile_file(path, text)
    _warn_vacuous(comp)
    reporter.sources.update(comp.sources)
    reporter.emit(comp.diagnostics)
    summary = {**summarize(comp), "diagnostics": [diagnostic_json(d) for d in comp.diagnostics]}
    return summary, comp, _dump(comp, dump_after) if dump_after else None


def _score_all(ctx: click.Context, compiled: Sequence[tuple[dict[str, Any], Compilation]],
               demos: list[Path], json_mode: bool) -> None:
    """Score every policy on the demonstrations; the first failing score ends the run with its code."""
    score = importlib.import_module(_DEMOS_MODULE).score  # the demo readers are heavy: only when scoring
    for summary, comp in compiled:
        assert comp.policy is not None
        code = score(comp.policy, comp, demos, dict(ctx.params), into=summary if json_mode else None)
        if code:
            ctx.exit(int(code))


@main.command("check")
@_with_demo_options
@click.argument("files", nargs=-1, required=True,
                type=click.Path(exists=True, dir_okay=False, readable=True, path_type=Path))
@click.option("--format", "format", type=click.Choice(["text", "json"]), default="text", show_default=True,
              help="text: diagnostics with carets and a summary line per file; json: diagnostics as JSON "
                   "lines on stderr and one document on stdout (docs/JSON.md)")
@click.option("--dump-after", type=click.Choice(STAGES), default=None,
              help="print the program after this stage: the formatted AST (parse), the symbol table "
                   "(resolve) or the typed IR (lower)")
@click.pass_context
@guarded
def check(ctx: click.Context, /, files: tuple[Path, ...], format: str, dump_after: str | None,
          **_demo_options: Any) -> None:
    """Check .asp policies (and score them on demonstration files given after them).

    Exit status: 0 when every policy checks (warnings allowed), 1 on any error, 3 when a policy file (or
    one it uses) is not readable UTF-8 text, or a demonstration file cannot be read or is of another
    domain, 4 below --fail-under (docs/EXIT_CODES.md).
    """
    policies, demos = _split_files(files)
    if demos and not _scorer_available():
        raise click.UsageError("scoring demonstrations is not available in this installation")
    json_mode = format == "json"
    doc = open_document(files=[]) if json_mode else None
    reporter = Reporter(format)
    summaries: list[dict[str, Any]] = []
    compiled: list[tuple[dict[str, Any], Compilation]] = []
    unreadable = False
    for path in policies:
        summary, comp, dump = _check_one(path, reporter, dump_after)
        unreadable = unreadable or comp is None or comp.unreadable
        if doc is not None:
            summary.update({"demos": None, **({"dump": dump} if dump_after else {})})
            doc["files"].append(summary)
        else:
            if dump is not None:
                click.echo(dump, nl=False)
            click.echo(summary_line(summary))
        summaries.append(summary)
        if comp is not None:
            compiled.append((summary, comp))
    if unreadable:  # a file that cannot be read says more than what the others hold
        ctx.exit(EXIT_BAD_INPUT)
    if not all(s["ok"] for s in summaries):
        ctx.exit(EXIT_DIAGNOSTICS)
    if demos:
        _score_all(ctx, compiled, demos, json_mode)
    ctx.exit(EXIT_OK)


__all__ = ["caret_text", "check", "format_symbols", "merge_options", "read_program", "summarize", "summary_line"]
