"""Nothing shown is lost: the journal of a killed server becomes a finished MCAP when a new one starts."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import urllib.request
from pathlib import Path

import pytest
from click.testing import CliRunner
from conftest import NICE, ROOT, client_of, make_teacher
from starlette.testclient import TestClient

from idipsc.cli import main
from idipsc.demos.mcap_format import read_mcap
from idipsc.domain import SOCNAV
from idipsc.teach.journal import JOURNAL_FORMAT, journal_path, replay
from idipsc.teach.session import SOURCE_LABEL


def _teach(tmp: Path, steps: int, label: str | None = None) -> TestClient:
    client = client_of(make_teacher(tmp))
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
    bodies = replay(journal, SOCNAV)
    assert [b["next"] for b in bodies] == ["GoAlone"] * 4 + ["Follow"]
    assert make_teacher(tmp_path).store.recovered == 5
    assert len(read_mcap(tmp_path / "demos.mcap", SOCNAV)) == 5


def test_recovery_adds_to_what_was_saved(tmp_path: Path) -> None:
    client = _teach(tmp_path, 6, "Halt")
    assert client.post("/api/save", json={}).json()["saved"]["examples"] == 7
    client.post("/api/step", json={"n": 3})
    lines = journal_path(tmp_path / "demos.mcap").read_text(encoding="utf-8").splitlines()
    assert json.loads(lines[0])["format"] == JOURNAL_FORMAT and len(lines) == 4  # header + 3 steps
    again = make_teacher(tmp_path)
    assert again.store.recovered == 3
    ex = read_mcap(tmp_path / "demos.mcap", SOCNAV)
    assert len(ex) == 10 and ex.source.count(SOURCE_LABEL) == 1
    view = client_of(again).get("/api/state").json()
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


def test_bad_journal_lines_are_reported_by_number_and_skipped(tmp_path: Path) -> None:
    _teach(tmp_path, 4)
    journal = journal_path(tmp_path / "demos.mcap")
    lines = journal.read_text(encoding="utf-8").splitlines()
    good = json.loads(lines[1])
    bad_body = {**good, "step": 9, "body": {**good["body"], "next": "Fly"}}
    lines[2:2] = ["{not json", "[1, 2]", json.dumps({"op": "teleport"}), json.dumps(bad_body)]
    journal.write_text("\n".join(lines) + "\n", encoding="utf-8")
    again = make_teacher(tmp_path)  # no exception: the server starts without the bad lines
    problems = "\n".join(again.store.problems)
    assert "line 3 skipped: not JSON" in problems and "line 4 skipped: not a JSON object" in problems
    assert "line 5 skipped: unknown operation 'teleport'" in problems
    assert "line 6 skipped: its example is unusable" in problems and "Fly" in problems
    assert again.store.recovered == 4 and len(read_mcap(tmp_path / "demos.mcap", SOCNAV)) == 4


def test_a_journal_already_folded_is_not_added_twice(tmp_path: Path) -> None:
    _teach(tmp_path, 5)
    journal = journal_path(tmp_path / "demos.mcap")
    kept = journal.read_text(encoding="utf-8")
    make_teacher(tmp_path)  # folds the 5 examples into demos.mcap and removes the journal
    journal.write_text(kept, encoding="utf-8")  # as if stopped between writing the demos and the journal
    again = make_teacher(tmp_path)
    assert again.store.recovered == 0 and "already in" in again.store.problems[0]
    assert len(read_mcap(tmp_path / "demos.mcap", SOCNAV)) == 5


def _start_cli(tmp: Path, *extra: str) -> tuple[subprocess.Popen[str], str]:
    """`idipsc teach` in its own process on a free loopback port; the address it printed."""
    cmd = [sys.executable, "-c", "from idipsc.cli import main; main()", "teach", str(NICE), "--scenario", "door",
           "--demos", str(tmp / "demos.mcap"), "-o", str(tmp / "out.asp"), "--port", "0", *extra]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    assert proc.stdout is not None
    for line in proc.stdout:
        m = re.search(r"(http://127\.0\.0\.1:\d+/\?token=\S+)", line)
        if m:
            return proc, m.group(1)
    proc.kill()
    raise AssertionError(f"no address printed: {proc.communicate()}")


def _post(url: str, name: str, body: dict[str, object]) -> dict[str, object]:
    base, token = url.split("/?token=")
    req = urllib.request.Request(f"{base}/api/{name}?token={token}", data=json.dumps(body).encode(),
                                 headers={"Content-Type": "application/json"}, method="POST")
    with urllib.request.urlopen(req, timeout=30) as resp:
        data: dict[str, object] = json.loads(resp.read())
        return data


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_stop_signal_flushes_the_journal_and_exits_cleanly(tmp_path: Path, sig: signal.Signals) -> None:
    journal = journal_path(tmp_path / "demos.mcap")
    journal.write_text('{"format":"idips.teach-journal/2","domain":"socnav"}\n{torn\n{"op":"cut"}\n',
                       encoding="utf-8")
    proc, url = _start_cli(tmp_path)
    try:
        _post(url, "step", {"n": 6})
        _post(url, "label", {"action": "Halt"})
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert "line 2 skipped: not JSON" in err and "line 3 skipped" in err  # reported, and teach went on
    assert "wrote 7 new demonstrations" in out and "stopped" in out
    ex = read_mcap(tmp_path / "demos.mcap", SOCNAV)
    assert len(ex) == 7 and ex.source[-1] == SOURCE_LABEL
    assert not journal.exists()  # no repair: nothing else to keep
