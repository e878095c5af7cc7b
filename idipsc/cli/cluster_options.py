"""`--cluster ADDRESS` for every command that fans out (eval, sim, experiment): which workers run the tasks."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

import click

from idipsc.parallel import ClusterError, Dask, Workers, workers

F = TypeVar("F", bound=Callable[..., Any])


class ClusterUnavailable(click.ClickException):
    """A cluster that cannot be reached or was lost (exit 2, like a bad argument): the message names it."""

    exit_code = 2


def cluster_option(f: F) -> F:
    return click.option(
        "--cluster", metavar="ADDRESS", default=None,
        help="run the tasks on Dask: local:N (N worker processes for this command) or a running scheduler, "
             "tcp://HOST:8786 (pip install 'idipsc[cluster]'); the output is the same as with --jobs",
    )(f)


@contextlib.contextmanager
def opened(jobs: int, cluster: str | None) -> Iterator[Workers]:
    """The workers `--jobs`/`--cluster` ask for, stopped on the way out; cluster faults are exit 2."""
    try:
        with workers(jobs, cluster) as w:
            if isinstance(w, Dask):
                click.echo(f"{w.description}: {w.alive()} workers alive", err=True)
            yield w
    except ClusterError as exc:
        raise ClusterUnavailable(str(exc)) from exc


__all__ = ["ClusterUnavailable", "cluster_option", "opened"]
