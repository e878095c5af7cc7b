"""The main job's last step: emitted C compiled with strict gcc flags agrees with the interpreter."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from idipsc.demos.examples import Examples
from idipsc.eval import demo, learn

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _demos() -> Examples:
    return learn.record(learn.DemoSpec("door", 2, seed=2, kind="door", time_limit=8.0))


def test_recording_episode_by_episode_gives_one_recording() -> None:
    from idipsc.sim.record import record_examples

    spec = learn.DemoSpec("door", 2, seed=2, kind="door", time_limit=8.0)
    ex = learn.record(spec)
    whole = record_examples("door", trials=spec.trials(), seed=2, kind="door", time_limit=8.0)
    assert len(ex) == len(whole) > 0 and set(ex.source) == {"oracle:door"}
    assert (ex.prev == whole.prev).all() and (ex.next == whole.next).all() and (ex.episode == whole.episode).all()
    assert all((ex.inputs[k] == whole.inputs[k]).all() for k in ex.inputs)
    assert spec.trials() == [0, 7]


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_emitted_c_compiles_strictly_and_agrees(tmp_path: Path) -> None:
    lines = demo.emit_and_run_c(EXAMPLES / "door.asp", tmp_path, _demos(), lambda text: None)
    assert (tmp_path / "c" / "nice_door.c").is_file() and (tmp_path / "c" / "driver").is_file()
    assert "compiled with gcc -std=c99 -Wall -Wextra -Werror -pedantic" in lines[0]
    assert "on 6/6 demonstrated states" in lines[1]


def test_starting_policy_is_nice_or_door_without_its_door_line() -> None:
    text = demo.starting_policy()
    assert "use socnav;" in text
    if not (EXAMPLES / "nice.asp").is_file():
        assert "door_open" not in text
