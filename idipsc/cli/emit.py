"""`idipsc emit`: compile a checked policy to C (NAME.h and NAME.c) or to one Python module."""

from __future__ import annotations

import re
from pathlib import Path

import click

from idipsc import ir
from idipsc.backend.c import CLimitError, c_identifier, emit_c
from idipsc.backend.python import emit_python
from idipsc.cli.base import Reporter, guarded, main
from idipsc.diagnostics import ProgramError, error
from idipsc.fileio import write_atomic
from idipsc.pipeline import Compilation, load_policy


def default_name(stem: str) -> str:
    """A file stem made a name: other characters than letters, digits and _ become _, and a name that does
    not start with a letter gets a leading `p`."""
    name = re.sub(r"[^A-Za-z0-9_]", "_", stem)
    return name if name[:1].isascii() and name[:1].isalpha() else "p" + name


def _check_name(ctx: click.Context, param: click.Parameter, value: str | None) -> str | None:
    if value is not None and (problem := c_identifier(value)) is not None:
        raise click.BadParameter(f"{value!r}: {problem}", ctx, param)
    return value


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve()
    except OSError:
        return False


@main.command()
@click.option("--target", "-t", type=click.Choice(["c", "python"]), required=True,
              help="c: NAME.h and NAME.c (C99); python: one module that needs only the standard library.")
@click.argument("file", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("-o", "--output", type=click.Path(path_type=Path),
              help="c: a directory, or NAME.c / NAME.h to write both beside each other; "
                   "python: the .py file to write, or a directory. Written atomically.")
@click.option("--name", callback=_check_name,
              help="The name of the output: the prefix of every C identifier, the file names. "
                   "Default: the output file's stem, else the input's.")
@guarded
def emit(target: str, file: Path, output: Path | None, name: str | None) -> None:
    """Compile FILE, a policy without holes, to code that runs without idipsc.

    \b
    --target c    writes NAME.h and NAME.c into -o DIR (default: the current directory), or beside
                  -o DIR/NAME.c. Compile them as C99, without -ffast-math, with -ffp-contract=off.
    --target python
                  prints the module on standard output, or writes -o FILE.py (or -o DIR/NAME.py).

    A program with errors or holes (`??`) is refused with its diagnostics (exit 1): fill holes with
    `idipsc synth` first. Warnings are shown and the code is still written.
    """
    policy, comp = load_policy(file)
    warnings = [d for d in comp.diagnostics if not d.is_error]
    if warnings:
        reporter = Reporter()
        for path, text in comp.sources.items():
            reporter.add_source(path, text)
        reporter.emit(warnings)
    if target == "c":
        _emit_c(policy, comp, file, output, name)
    else:
        _emit_python(policy, file, output, name)


def _c_limit(exc: CLimitError, comp: Compilation) -> ProgramError:
    """The refusal of a policy too large for C, at the declaration that makes it so."""
    sym = comp.resolved.symbols.get(exc.name)
    return ProgramError(error("too-large", str(exc), None if sym is None else sym.decl.span,
                              "a C compiler need not take a larger object, and a robot's stack may not hold it"))


def _emit_c(policy: ir.Policy, comp: Compilation, policy_file: Path, output: Path | None, name: str | None
            ) -> None:
    if output is not None and output.suffix in (".c", ".h"):
        directory, stem = output.parent, output.stem
    else:
        directory, stem = output or Path("."), policy_file.stem
        if directory.exists() and not directory.is_dir():
            raise click.BadParameter(f"{str(directory)!r} is a file: give a directory or DIR/NAME.c",
                                     param_hint="'-o'")
    name = name or default_name(stem)
    try:
        header, source = emit_c(policy, name=name)  # both made before either is written
    except CLimitError as exc:
        raise _c_limit(exc, comp) from None
    h_path, c_path = directory / f"{name}.h", directory / f"{name}.c"
    for path in (h_path, c_path):
        if _same_file(path, policy_file):
            raise click.BadParameter(f"{str(path)!r} is the input file", param_hint="'-o'")
    write_atomic(h_path, header)
    write_atomic(c_path, source)
    click.echo(f"idipsc: wrote {h_path} and {c_path}", err=True)


def _emit_python(policy: ir.Policy, policy_file: Path, output: Path | None, name: str | None) -> None:
    if output is None or str(output) == "-":
        click.echo(emit_python(policy, name=name or default_name(policy_file.stem)), nl=False)
        return
    if output.is_dir() or str(output).endswith(("/", "\\")):
        name = name or default_name(policy_file.stem)
        output = output / f"{name}.py"
    name = name or default_name(output.stem)
    if _same_file(output, policy_file):
        raise click.BadParameter(f"{str(output)!r} is the input file", param_hint="'-o'")
    write_atomic(output, emit_python(policy, name=name))
