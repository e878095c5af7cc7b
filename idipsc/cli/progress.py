"""Progress bars on stderr for commands that run many tasks (trials, episodes): rich on a terminal only."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

from idipsc.parallel import Workers

if TYPE_CHECKING:
    from rich.console import Console

Progress = Callable[[int, int], None]

ALIVE_REFRESH_S = 1.0  # how often a bar asks the scheduler how many workers it has (a round trip each time)


def _alive_counter(workers: Workers) -> Callable[[], int]:
    """workers.alive(), asked at most once per ALIVE_REFRESH_S: a bar updates once per task."""
    last: list[float] = []
    count = [0]

    def alive() -> int:
        now = time.monotonic()
        if not last or now - last[0] >= ALIVE_REFRESH_S:
            count[0] = workers.alive()
            last[:] = [now]
        return count[0]

    return alive


@contextmanager
def progress_bars(workers: Workers | None = None, console: Console | None = None
                  ) -> Iterator[Callable[[str], Progress | None]]:
    """A factory of progress callbacks: rich bars on a terminal (or `console`), nothing otherwise (logs stay
    clean). Each bar shows tasks done / total and, with `workers`, how many workers are alive: a cluster
    that loses workers mid-run slows down, and the bar says why."""
    if console is None and not sys.stderr.isatty():
        yield lambda label: None
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TaskID, TextColumn, TimeRemainingColumn

    bars = Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        console=console or Console(stderr=True),
        transient=False,
    )
    alive = None if workers is None else _alive_counter(workers)

    def factory(label: str) -> Callable[[int, int], None]:
        task: list[TaskID] = []

        def update(done: int, total: int) -> None:
            text = label if alive is None else f"{label} ({alive()} workers alive)"
            if not task:
                task.append(bars.add_task(text, total=total))
            bars.update(task[0], completed=done, total=total, description=text)

        return update

    with bars:
        yield factory


__all__ = ["ALIVE_REFRESH_S", "Progress", "progress_bars"]
