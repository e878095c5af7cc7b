"""Progress lines: tasks done / total, and how many workers are alive to run the rest."""

from __future__ import annotations

import io

from rich.console import Console

from idipsc.cli.progress import progress_bars
from idipsc.parallel import Processes, Workers


def _render(workers: Workers | None) -> str:
    out = io.StringIO()
    console = Console(file=out, force_terminal=True, width=120, color_system=None)
    with progress_bars(workers, console=console) as bars:
        update = bars("trials")
        assert update is not None
        update(3, 8)
    return out.getvalue()


def test_a_bar_shows_tasks_done_of_total_and_the_workers_alive() -> None:
    text = _render(Processes(2))
    assert "trials (2 workers alive)" in text
    assert "3/8" in text


def test_without_workers_a_bar_shows_its_label_alone() -> None:
    text = _render(None)
    assert "trials" in text and "workers alive" not in text


def test_off_a_terminal_there_are_no_bars() -> None:
    with progress_bars(Processes(2)) as bars:  # pytest's stderr is not a terminal
        assert bars("trials") is None
