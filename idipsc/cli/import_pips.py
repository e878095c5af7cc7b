"""`idipsc import-pips DIR -o policy.asp`: a pips policy folder as an `.asp` file over the pips names."""

from __future__ import annotations

import re
from pathlib import Path
from typing import cast

import click

from idipsc.cli.base import guarded, main
from idipsc.diagnostics import InputFileError, error
from idipsc.fileio import check_output, write_atomic
from idipsc.pipeline import compile_file
from idipsc.pips_import import SEMANTICS, import_pips
from idipsc.pips_translate import ObstacleInput, Semantics

# The pips social-navigation demonstrations store the humans' poses as a list `human_states`; the pips
# reader gives it as this array input (absent humans padded far away), which StraightFreePathLength scans.
DEFAULT_OBSTACLES = ObstacleInput("human_states", 10)


# Compiler errors that a pips tree itself causes (an operator applied to operands of the wrong kind or
# dimension); any other error in the generated text is the importer's own bug.
_INPUT_FAULTS = frozenset({"type-mismatch", "dim-mismatch", "arity", "bad-exponent"})


class ImporterBug(RuntimeError):
    """The generated text does not check: a bug of the importer (guarded reports exit 70, nothing written)."""


def _obstacles(value: str | None) -> ObstacleInput:
    if value is None:
        return DEFAULT_OBSTACLES
    m = re.fullmatch(r"([A-Za-z_][A-Za-z0-9_]*)\[(\d+)\]", value.strip())
    if m is None or int(m.group(2)) < 1:
        raise click.BadParameter(f"expected NAME[N] (e.g. human_states[10]), got {value!r}",
                                 param_hint="--obstacles")
    return ObstacleInput(m.group(1), int(m.group(2)))


@main.command("import-pips")
@click.argument("folder", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="the .asp file to write (atomically); standard output when not given")
@click.option("--semantics", type=click.Choice(SEMANTICS), default="pips", show_default=True,
              help="pips: the operators as pips' stored policies were evaluated (SqDist = distance, "
                   "Norm = squared norm, Cross adds, a 1e-6 margin on Gt/Lt); fixed: as their names say")
@click.option("--actions", default=None, metavar="A,B,...",
              help="the action names, in order (the first is the initial action); needed when names with "
                   "`_` make the Start_Next.json file names ambiguous")
@click.option("--obstacles", default=None, metavar="NAME[N]",
              help="the array input holding pips' obstacle list, which StraightFreePathLength scans "
                   f"[default: {DEFAULT_OBSTACLES.name}[{DEFAULT_OBSTACLES.size}]]")
@guarded
def import_pips_command(folder: Path, output: Path | None, semantics: str, actions: str | None,
                        obstacles: str | None) -> None:
    """Turn a pips policy folder (Start_Next.json predicates, optional transitions.txt) into .asp.

    The domain is declared inline from the variables the predicates use (names, types and dimensions as
    pips stored them), the predicates become `to` lines in the order pips tries them, and a header says
    which operator semantics the file follows. Exit status: 0, or 3 when the folder cannot be read or
    uses an operator that has no .asp form.
    """
    if output is not None:
        check_output(output)
    names = [a.strip() for a in actions.split(",") if a.strip()] if actions else None
    text = import_pips(folder, cast(Semantics, semantics), actions=names, obstacles=_obstacles(obstacles))
    target = output if output is not None else folder / "imported.asp"
    comp = compile_file(target, text)
    if not comp.ok:  # the importer must only ever write programs that check
        errors = [d for d in comp.diagnostics if d.is_error]
        details = "; ".join(f"{d.span}: {d.message}" for d in errors)
        if all(d.code in _INPUT_FAULTS for d in errors):  # the predicates' own types do not fit together
            raise InputFileError(error("bad-pips", f"{folder}: the predicates do not type-check as .asp: "
                                                   f"{details}", None,
                                       "pips stores a type and dimension with each node; these contradict "
                                       "one another (a damaged or hand-edited file?)"))
        raise ImporterBug(f"the .asp text made from {folder} does not check: {details}")
    if output is None:
        click.echo(text, nl=False)
    else:
        write_atomic(output, text)
        click.echo(f"{output}: {len(comp.policy.rules) if comp.policy else 0} rules from {folder} "
                   f"({semantics} semantics)", err=True)


__all__ = ["DEFAULT_OBSTACLES", "import_pips_command"]
