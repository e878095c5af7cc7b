"""`idipsc demos info` and `idipsc demos convert`: inspect and convert demonstration files."""

from __future__ import annotations

from pathlib import Path

import click

from idipsc.cli.base import Reporter, guarded, main, open_document
from idipsc.cli.demo_options import DemoOptions, demo_options, domain_option, read_demos, resolve_domain
from idipsc.demos.info import DemoInfo, demo_info
from idipsc.demos.load import DEMO_EXTENSIONS, save_demos
from idipsc.fileio import check_output


@main.group("demos")
def demos() -> None:
    """Inspect and convert demonstrations (.mcap, .jsonl, pips .json, ROS 2 bags with --mapping)."""


def _span(info: DemoInfo) -> str:
    if info.t_min is None or info.t_max is None:
        return "no examples"
    return f"t {info.t_min:g} to {info.t_max:g} s, {info.duration:g} s demonstrated"


def _text(info: DemoInfo) -> str:
    plural = "" if info.episodes == 1 else "s"
    lines = [
        f"{', '.join(info.files)}: {info.examples} examples, {info.episodes} episode{plural}, "
        f"{info.switches} switches ({_span(info)})",
        f"  domain {info.domain}: actions {', '.join(info.actions)}",
        "  inputs: " + ", ".join(f"{n}: {d}" for n, d in info.inputs),
    ]
    if info.transitions:
        w1 = max(4, *(len(t.source) for t in info.transitions))
        w2 = max(2, *(len(t.target) for t in info.transitions))
        lines.append(f"  {'from':<{w1}}  {'to':<{w2}}  {'count':>7}")
        for t in info.transitions:
            stay = "  (stay)" if t.stay else ""
            lines.append(f"  {t.source:<{w1}}  {t.target:<{w2}}  {t.count:>7}{stay}")
    if info.sources:
        lines.append("  sources: " + ", ".join(f"{s or '(none)'} {c}" for s, c in info.sources))
    return "\n".join(lines)


@demos.command("info")
@click.argument("files", nargs=-1, required=True)
@domain_option
@demo_options
@click.option("--format", "fmt", type=click.Choice(["text", "json"]), default="text", show_default=True,
              help="json: one document on stdout (docs/JSON.md), diagnostics as JSON lines on stderr")
@guarded
def info_cmd(files: tuple[str, ...], domain_spec: str | None, demo_opts: DemoOptions, fmt: str) -> None:
    """Examples, episodes, the transitions table (a1 -> a2 counts), sources and time span of each FILE."""
    doc = open_document(files=[]) if fmt == "json" else None
    domain = resolve_domain(domain_spec)
    reporter = Reporter(fmt)
    for f in files:
        info = demo_info(read_demos([f], domain, demo_opts, reporter), [f])
        if doc is not None:
            doc["files"].append(info.to_json())  # file by file: a later bad file keeps the earlier ones
        else:
            click.echo(_text(info))


@demos.command("convert")
@click.argument("src")
@click.argument("dst")
@domain_option
@demo_options
@click.option("--compression", type=click.Choice(["zstd", "lz4", "none"]), default="zstd", show_default=True,
              help="Chunk compression of an .mcap output.")
@guarded
def convert_cmd(src: str, dst: str, domain_spec: str | None, demo_opts: DemoOptions,
                compression: str) -> None:
    """Convert SRC to DST, formats chosen by extension (.mcap, .jsonl, pips .json); pips -> MCAP included.

    DST is written atomically: it is complete, or (on any error) not written at all.
    """
    if Path(dst).suffix.lower() not in DEMO_EXTENSIONS:
        raise click.UsageError(f"{dst}: the output must end in {', '.join(DEMO_EXTENSIONS)}")
    check_output(dst)
    domain = resolve_domain(domain_spec)
    examples = read_demos([src], domain, demo_opts)
    try:
        save_demos(dst, examples, compression=compression)
    except ValueError as exc:  # the output format cannot hold these examples (e.g. angles in pips)
        raise click.UsageError(f"cannot write {dst}: {exc}") from None
    click.echo(f"wrote {len(examples)} examples to {dst}", err=True)
