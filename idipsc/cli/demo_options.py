"""Click options shared by every command that reads demonstrations (check, synth, repair, demos)."""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import click

from idipsc.cli.base import Reporter
from idipsc.demos.examples import Examples
from idipsc.demos.load import load_many
from idipsc.demos.pips import read_varmap
from idipsc.diagnostics import Diagnostic
from idipsc.domain import SOCNAV, Domain

F = TypeVar("F", bound=Callable[..., Any])

BUILTIN_DOMAINS = {"socnav": SOCNAV}


@dataclass(frozen=True)
class DemoOptions:
    """How to read demonstrations: `--salvage`, `--window K`, `--varmap FILE`, `--mapping FILE`."""

    salvage: bool = False
    window: int | None = None
    varmap: Path | None = None
    mapping: Path | None = None


def demo_options(fn: F) -> F:
    """Add the demonstration-reading options; the command receives them as one `demo_opts: DemoOptions`."""

    @functools.wraps(fn)
    def wrapper(*args: Any, salvage: bool, window: int | None, varmap: str | None, mapping: str | None,
                **kwargs: Any) -> Any:
        opts = DemoOptions(salvage, window, Path(varmap) if varmap else None,
                           Path(mapping) if mapping else None)
        return fn(*args, demo_opts=opts, **kwargs)

    options = [
        click.option("--salvage", is_flag=True,
                     help="Keep the examples before the first bad record of a damaged file (and say "
                          "how many)."),
        click.option("--window", type=click.IntRange(min=0), default=None, metavar="K",
                     help="Keep only examples within K steps of an action change, plus a 10% seeded sample "
                          "of the rest (pips' windowing; a speed option, off by default)."),
        click.option("--varmap", type=click.Path(dir_okay=False), default=None, metavar="FILE",
                     help="pips variable map (JSON or TOML): pips name -> input, e.g. front_p -> "
                          "human_pos[0]."),
        click.option("--mapping", type=click.Path(dir_okay=False), default=None, metavar="FILE",
                     help="TOML mapping that reads a ROS 2 bag (.mcap) as demonstrations (\"ROS 2 bags\" in "
                          "docs/DEMOS.md)."),
    ]
    out: Callable[..., Any] = wrapper
    for opt in reversed(options):
        out = opt(out)
    return out  # type: ignore[return-value]


def domain_option(fn: F) -> F:
    """`--domain NAME|POLICY.asp`: the domain to read demonstrations with (socnav, or a policy's)."""
    return click.option("--domain", "domain_spec", default=None, metavar="NAME|POLICY.asp",
                        help="Read the demonstrations as this domain: socnav, or the domain of a policy file "
                             "(default: the domain the files carry).")(fn)


def resolve_domain(spec: str | None) -> Domain | None:
    """The domain `--domain` names; a policy file's domain is read through the compiler."""
    if spec is None:
        return None
    if spec in BUILTIN_DOMAINS:
        return BUILTIN_DOMAINS[spec]
    if spec.endswith(".asp"):
        from idipsc.pipeline import load_policy  # only when asked: the compiler is not needed otherwise

        policy, _ = load_policy(spec, allow_holes=True)
        return policy.domain
    raise click.BadParameter(f"{spec!r}: use {', '.join(BUILTIN_DOMAINS)} or a policy .asp file",
                             param_hint="--domain")


def options_of(options: Mapping[str, Any]) -> DemoOptions:
    """The DemoOptions in a command's keyword arguments (packed by `demo_options`, or as raw options)."""
    packed = options.get("demo_opts")
    if isinstance(packed, DemoOptions):
        return packed
    varmap, mapping, window = options.get("varmap"), options.get("mapping"), options.get("window")
    return DemoOptions(bool(options.get("salvage")), int(window) if window is not None else None,
                       Path(varmap) if varmap else None, Path(mapping) if mapping else None)


def load_kwargs(options: Mapping[str, Any]) -> dict[str, Any]:
    """`load_many` keyword arguments for a command's options (the variable map file read here)."""
    opts = options_of(options)
    return {"salvage": opts.salvage, "window": opts.window, "mapping": opts.mapping,
            "varmap": read_varmap(opts.varmap) if opts.varmap is not None else None}


def read_demos(paths: Sequence[str | Path], domain: Domain | None, opts: DemoOptions,
               reporter: Reporter | None = None, expected_by: str | None = None) -> Examples:
    """Load demonstrations as the options say; warnings (e.g. "kept 812 examples") go to stderr.

    `expected_by` names the policy (or domain) `domain` comes from: then a file of another domain is an
    error (exit 3), where without it inputs and actions are only matched by name (`demos convert`).
    """
    notes: list[Diagnostic] = []
    ex = load_many(list(paths), domain, notes=notes, expected_by=expected_by, **load_kwargs({"demo_opts": opts}))
    (reporter or Reporter()).emit(notes)
    return ex
