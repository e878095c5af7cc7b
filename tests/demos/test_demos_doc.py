"""docs/DEMOS.md shows what is true: its mcap script runs and prints what it shows, its JSON lines read,
and its ROS 2 worked example (a real rosbag2 test bag, tests/data/ros2) gives the output it shows."""

from __future__ import annotations

import re
import runpy
from pathlib import Path

import pytest
from click.testing import CliRunner

from idipsc.cli import main
from idipsc.demos.jsonl import read_jsonl
from idipsc.demos.load import load_demos
from idipsc.demos.ros2 import read_ros2
from idipsc.diagnostics import InputFileError
from idipsc.domain import SOCNAV

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "DEMOS.md"
ROS2 = ROOT / "tests" / "data" / "ros2"
BAG = ROS2 / "test_bag_for_seek_0.mcap"
FENCE = re.compile(r"^```(\w*)\n(.*?)^```$", re.M | re.S)


def _section(heading: str) -> str:
    """The text under a `#`-heading of the document, up to the next heading of the same or a higher level."""
    text = DOC.read_text(encoding="utf-8")
    m = re.search(rf"^(#+) {re.escape(heading)}\n", text, re.M)
    assert m is not None, f"DEMOS.md has no section {heading!r}"
    rest = text[m.end():]
    end = re.search(rf"^#{{1,{len(m.group(1))}}} ", rest, re.M)
    return rest[: end.start()] if end else rest


def _blocks(heading: str, lang: str) -> list[str]:
    return [body for kind, body in FENCE.findall(_section(heading)) if kind == lang]


def _run(args: list[str]) -> str:
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, (result.output, result.exception)
    return result.stdout


def test_the_mcap_library_script_prints_what_the_document_shows(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    heading = "Reading our files with the mcap library"
    (command,) = _blocks(heading, "sh")
    (script,) = _blocks(heading, "python")
    (shown,) = _blocks(heading, "text")
    monkeypatch.chdir(tmp_path)
    args = command.split()
    assert args[0] == "idipsc"
    _run(args[1:])
    (tmp_path / "script.py").write_text(script, encoding="utf-8")
    capsys.readouterr()
    runpy.run_path(str(tmp_path / "script.py"), run_name="__main__")
    assert capsys.readouterr().out == shown


def test_the_json_lines_example_reads_as_the_document_says(tmp_path: Path) -> None:
    (example,) = _blocks("JSON lines", "jsonl")
    (tmp_path / "two.jsonl").write_text(example, encoding="utf-8")
    ex = read_jsonl(tmp_path / "two.jsonl", SOCNAV)
    assert len(ex) == 2 and set(ex.episode.tolist()) == {0}
    assert [SOCNAV.actions[a] for a in ex.next] == ["GoAlone", "Halt"] and ex.source == ("", "user")
    inferred = read_jsonl(tmp_path / "two.jsonl")  # no header, no --domain: a domain inferred from it
    assert inferred.domain.name == "jsonl" and inferred.domain.actions == ("GoAlone", "Halt")
    assert [s.name for s in inferred.domain.inputs] == [s.name for s in SOCNAV.inputs]


def test_the_bag_is_rosbag2s_with_its_license() -> None:
    assert BAG.read_bytes()[:8] == b"\x89MCAP0\r\n" and BAG.stat().st_size < 4096
    assert "Apache License" in (ROS2 / "LICENSE").read_text(encoding="utf-8")
    readme = (ROS2 / "README.md").read_text(encoding="utf-8")
    assert "ros2/rosbag2" in readme and "test_bag_for_seek_0.mcap" in readme


def test_the_worked_ros2_example_gives_the_output_the_document_shows(monkeypatch: pytest.MonkeyPatch) -> None:
    (mapping,) = _blocks("Worked example", "toml")
    assert mapping == (ROS2 / "seek.toml").read_text(encoding="utf-8"), "DEMOS.md must show seek.toml verbatim"
    (command,) = _blocks("Worked example", "sh")
    (shown,) = _blocks("Worked example", "text")
    monkeypatch.chdir(ROS2)
    args = command.split()
    assert args[0] == "idipsc"
    assert _run(args[1:]) == shown


def test_the_worked_example_examples_and_what_the_table_adds(tmp_path: Path) -> None:
    ex = read_ros2(BAG, ROS2 / "seek.toml")
    assert [SOCNAV.actions[a] for a in ex.next] == ["GoAlone", "GoAlone", "Halt", "Halt", "GoAlone"]
    assert [SOCNAV.actions[a] for a in ex.prev] == ["GoAlone", "GoAlone", "GoAlone", "Halt", "Halt"]
    assert ex.t.tolist() == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])
    assert ex.inputs["robot_vel"].tolist() == [[0.0, 0.0]] * 5 and not ex.inputs["door_open"].any()
    assert ex.source == ("ros2:test_bag_for_seek_0",) * 5
    # Converted, the examples read back without the mapping.
    _run(["demos", "convert", str(BAG), str(tmp_path / "seek.mcap"), "--mapping", str(ROS2 / "seek.toml")])
    assert load_demos(tmp_path / "seek.mcap", None).equals(ex)
    # Without [label.actions] the integer codes are no action names; an unlisted code is named.
    text = (ROS2 / "seek.toml").read_text(encoding="utf-8")
    bare = re.sub(r"\[label\.actions\].*?\n\n", "", text, flags=re.S)
    (tmp_path / "bare.toml").write_text(bare, encoding="utf-8")
    with pytest.raises(InputFileError, match=r"label 1 is not an action of domain 'socnav'") as err:
        read_ros2(BAG, tmp_path / "bare.toml")
    assert "[label.actions]" in err.value.diagnostics[0].notes[0]  # the note says what to add
    (tmp_path / "short.toml").write_text(text.replace('5 = "GoAlone"\n', ""), encoding="utf-8")
    with pytest.raises(InputFileError, match=r"label 5 has no entry in \[label\.actions\]") as err:
        read_ros2(BAG, tmp_path / "short.toml")
    assert "label message on topic1, 5" in str(err.value.diagnostics[0].location)
    (tmp_path / "fly.toml").write_text(text.replace('5 = "GoAlone"', '5 = "Fly"'), encoding="utf-8")
    with pytest.raises(InputFileError, match=r"\[label\.actions\] names Fly"):
        read_ros2(BAG, tmp_path / "fly.toml")
