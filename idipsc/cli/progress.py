"""Progress bars on stderr for commands that run many tasks (trials, episodes): rich on a terminal only."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

Progress = Callable[[int, int], None]


@contextmanager
def progress_bars() -> Iterator[Callable[[str], Progress | None]]:
    """A factory of progress callbacks: rich bars on a terminal, nothing otherwise (logs stay clean)."""
    if not sys.stderr.isatty():
        yield lambda label: None
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TaskID, TextColumn, TimeRemainingColumn

    bars = Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        transient=False,
    )

    def factory(label: str) -> Callable[[int, int], None]:
        task: list[TaskID] = []

        def update(done: int, total: int) -> None:
            if not task:
                task.append(bars.add_task(label, total=total))
            bars.update(task[0], completed=done, total=total)

        return update

    with bars:
        yield factory


__all__ = ["Progress", "progress_bars"]
