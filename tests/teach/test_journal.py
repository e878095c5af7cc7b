"""Nothing shown is lost: the journal of a killed server becomes a finished MCAP when a new one starts."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner
from conftest import NICE, make_teacher
from starlette.testclient import TestClient

from idipsc.cli import main
from idipsc.demos.mcap_format import read_mcap
from idipsc.domain import SOCNAV
from idipsc.teach.journal import journal_path, replay
from idipsc.teach.server import create_app
from idipsc.teach.session import SOURCE_LABEL


def _teach(tmp: Path, steps: int, label: str | None = None) -> TestClient:
    client = TestClient(create_app(make_teacher(tmp)))
    client.post("/api/step", json={"n": steps})
    if label:
        client.post("/api/label", json={"action": label})
    return client


def test_a_killed_servers_journal_is_recovered_into_the_mcap(tmp_path: Path) -> None:
    _teach(tmp_path, 12, "Halt")  # then the server "dies": nothing is saved or closed
    demos = tmp_path / "demos.mcap"
    assert journal_path(demos).exists() and not demos.exists()
    again = make_teacher(tmp_path)
    assert again.store.recovered == 13
    assert not journal_path(demos).exists()
    ex = read_mcap(demos, SOCNAV)
    assert len(ex) == 13 and ex.source[-1] == SOURCE_LABEL
    assert SOCNAV.actions[ex.next[-1]] == "Halt" and SOCNAV.actions[ex.prev[-1]] == "GoAlone"
    assert again.store.count() == 13  # the new server starts with them


def test_rewinds_are_replayed_and_a_torn_last_line_is_dropped(tmp_path: Path) -> None:
    client = _teach(tmp_path, 10)
    client.post("/api/rewind", json={"step": 4})
    client.post("/api/label", json={"action": "Follow"})
    journal = journal_path(tmp_path / "demos.mcap")
    with journal.open("a", encoding="utf-8") as f:
        f.write('{"op":"add","episode":0,"step":5,"body":{"epis')  # killed in the middle of a write
    bodies = replay(journal)
    assert [b["next"] for b in bodies] == ["GoAlone"] * 4 + ["Follow"]
    assert make_teacher(tmp_path).store.recovered == 5
    assert len(read_mcap(tmp_path / "demos.mcap", SOCNAV)) == 5


def test_recovery_adds_to_what_was_saved(tmp_path: Path) -> None:
    client = _teach(tmp_path, 6, "Halt")
    assert client.post("/api/save").json()["saved"]["examples"] == 7
    client.post("/api/step", json={"n": 3})
    lines = journal_path(tmp_path / "demos.mcap").read_text(encoding="utf-8").splitlines()
    assert json.loads(lines[0])["format"] == "idips.teach-journal/1" and len(lines) == 4  # header + 3 steps
    again = make_teacher(tmp_path)
    assert again.store.recovered == 3
    ex = read_mcap(tmp_path / "demos.mcap", SOCNAV)
    assert len(ex) == 10 and ex.source.count(SOURCE_LABEL) == 1
    view = TestClient(create_app(again)).get("/api/state").json()
    assert view["demos"] == 10 and view["labels"][0]["next"] == "Halt"


def test_cli_refuses_bad_inputs_before_serving(tmp_path: Path) -> None:
    run = CliRunner().invoke
    assert run(main, ["teach", str(tmp_path / "missing.asp")]).exit_code == 3
    bad = tmp_path / "bad.asp"
    bad.write_text("use socnav;\nfrom GoAlone { to Halt when nobody; }\n", encoding="utf-8")
    r = run(main, ["teach", str(bad), "--demos", str(tmp_path / "d.mcap")])
    assert r.exit_code == 1 and "nobody" in r.output
    r = run(main, ["teach", str(NICE), "--demos", str(tmp_path / "d.jsonl")])
    assert r.exit_code == 2 and ".mcap" in r.output
    r = run(main, ["teach", str(NICE), "--scenario", "maze"])
    assert r.exit_code == 2
    corrupt = tmp_path / "old.mcap"
    corrupt.write_bytes(b"not an mcap file at all")
    r = run(main, ["teach", str(NICE), "--demos", str(corrupt)])
    assert r.exit_code == 3 and "not an MCAP file" in r.output
