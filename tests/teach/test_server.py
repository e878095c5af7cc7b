"""The teaching server's API through Starlette's test client: every endpoint, bad requests, save, repair,
the one session that every tab shares, and the check of a repair on trials never shown."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest
from conftest import client_of, make_teacher
from starlette.testclient import TestClient

from idipsc.demos.mcap_format import read_mcap
from idipsc.domain import SOCNAV
from idipsc.pipeline import compile_file
from idipsc.teach.check import HELDOUT_FIRST, heldout_trials
from idipsc.teach.journal import journal_path, read_journal
from idipsc.teach.server import MAX_BODY, Teacher
from idipsc.teach.session import LABEL_WEIGHT, REWIND_STEPS, SOURCE_LABEL


@pytest.fixture
def client(teacher: Teacher) -> TestClient:
    return client_of(teacher)


def post(client: TestClient, name: str, body: Any = None, status: int = 200) -> dict[str, Any]:
    r = client.post(f"/api/{name}", json={} if body is None else body)
    assert r.status_code == status, r.text
    data: dict[str, Any] = r.json()
    return data


def test_assets_are_served_and_nothing_else(client: TestClient) -> None:
    page = client.get("/")
    assert page.status_code == 200 and "text/html" in page.headers["content-type"]
    assert '<canvas id="hall"' in page.text and "default-src 'self'" in page.headers["content-security-policy"]
    # No CDN: every script and stylesheet is one of the server's own.
    assert "http" not in page.text.split("<body>")[0].replace("http-equiv", "")
    assert "function drawHall" in client.get("/app.js").text
    assert "--Halt" in client.get("/style.css").text
    for path in ("/static/app.js", "/../pyproject.toml", "/idipsc/teach/server.py", "/app.js/../server.py"):
        r = client.get(path)
        assert r.status_code == 404 and "error" in r.json()


def test_every_browser_sees_the_one_session(teacher: Teacher) -> None:
    a, b = client_of(teacher), client_of(teacher)
    v = a.get("/api/state").json()
    assert v["kind"] == "door" and v["door"]["closed"] and v["action"] == "GoAlone"
    assert v["actions"] == list(SOCNAV.actions) and v["robot"]["pos"] == [1.0, 1.1]
    post(a, "step", {"n": 7})
    vb = b.get("/api/state").json()
    assert vb["step"] == 7 and vb["episode"] == v["episode"]  # the same world, never a second one


def test_a_second_tab_watches_until_it_takes_over(teacher: Teacher) -> None:
    a, b = client_of(teacher), client_of(teacher)
    assert post(a, "claim", {"tab": "tabA"})["control"] == {"yours": True, "free": False}
    assert not post(b, "claim", {"tab": "tabB"})["control"]["yours"]  # A is live: B only watches
    err = post(b, "step", {"n": 1, "tab": "tabB"}, 409)["error"]
    assert "another tab controls this session" in err and "Take over" in err
    assert b.get("/api/state", params={"tab": "tabB"}).json()["control"]["yours"] is False
    post(a, "step", {"n": 2, "tab": "tabA"})
    assert post(b, "claim", {"tab": "tabB", "force": True})["control"]["yours"]  # take over
    assert "another tab" in post(a, "play", {"playing": True, "tab": "tabA"}, 409)["error"]
    assert a.get("/api/state", params={"tab": "tabA"}).json()["control"] == {"yours": False, "free": False}
    post(b, "leave", {"tab": "tabB"})  # B was closed: A may take the session back without forcing
    assert post(a, "claim", {"tab": "tabA"})["control"]["yours"]
    assert post(a, "step", {"n": 1, "tab": "tabA"})["step"] == 3
    post(a, "claim", {}, 400)
    post(a, "claim", {"tab": "no spaces"}, 400)


def test_frame_previews_a_past_moment(client: TestClient) -> None:
    then = post(client, "step", {"n": 2})
    post(client, "step", {"n": 9})
    f = client.get("/api/frame", params={"step": 2}).json()
    assert f["step"] == 2 and f["t"] == pytest.approx(0.2) and f["robot"] == then["robot"]
    assert f["action"] == "GoAlone" and f["humans"] == then["humans"]
    now = client.get("/api/frame", params={"step": 11}).json()
    assert now["robot"] == client.get("/api/state").json()["robot"]
    assert client.get("/api/state").json()["step"] == 11  # a preview changes nothing
    for bad in ("12", "abc", "-1", ""):
        r = client.get("/api/frame", params={"step": bad})
        assert r.status_code == 400 and "error" in r.json()


def test_step_play_tick_speed(client: TestClient, teacher: Teacher) -> None:
    v = post(client, "step", {"n": 3})
    assert v["step"] == 3 and v["t"] == pytest.approx(0.3)
    assert v["timeline"] == [["GoAlone", 0, 3, "teach:policy"]]
    post(client, "speed", {"speed": 4})
    post(client, "play", {"playing": True})
    assert post(client, "tick")["step"] == 7
    post(client, "step", status=409)  # stepping while playing
    post(client, "speed", {"speed": 0.5})
    assert [post(client, "tick")["step"] for _ in range(4)] == [7, 8, 8, 9]
    v = post(client, "play", {"playing": False})
    assert not v["playing"] and post(client, "tick")["step"] == 9
    assert teacher.store.session_count() == 9  # every step let run is a demonstration


def test_rewind_takes_back_later_steps(client: TestClient, teacher: Teacher) -> None:
    first = post(client, "step", {"n": 4})["robot"]["pos"]
    post(client, "step", {"n": 20})
    v = post(client, "rewind", {"step": 4})
    assert v["step"] == 4 and v["robot"]["pos"] == pytest.approx(first)
    assert teacher.store.session_count() == 4
    post(client, "step", {"n": 100})  # stops at the door (step 103): the moment to see is the collision
    v = post(client, "step", {"n": 31})
    assert v["collisions"] == 1 and v["step"] == 134
    assert v["window"] == [134 - REWIND_STEPS, 134]
    err = post(client, "rewind", {"step": 10}, 400)
    assert "outside the rewind window" in err["error"]
    post(client, "rewind", {"step": 135}, 400)
    assert post(client, "rewind", {"step": 134 - REWIND_STEPS})["step"] == 134 - REWIND_STEPS


def test_label_holds_the_action_and_release_hands_back(client: TestClient, teacher: Teacher) -> None:
    post(client, "step", {"n": 5})
    v = post(client, "label", {"action": "Halt"})
    assert v["action"] == "Halt" and v["hold"] == "Halt" and v["step"] == 6
    assert v["labels"][0]["prev"] == "GoAlone" and v["labels"][0]["next"] == "Halt"
    assert v["labels"][0]["now"] == "GoAlone"  # nice.asp does not halt there (yet)
    v = post(client, "step", {"n": 10})
    assert v["timeline"][-2:] == [["Halt", 5, 6, SOURCE_LABEL], ["Halt", 6, 16, "teach:hold"]]
    bodies = teacher.store.bodies()
    assert [b["next"] for b in bodies[5:]] == ["Halt"] * 11
    assert bodies[5]["weight"] == LABEL_WEIGHT and bodies[5]["prev"] == "GoAlone"
    assert all(b["prev"] == b["next"] == "Halt" for b in bodies[6:])  # held steps are "stay" examples
    assert post(client, "release")["hold"] is None
    post(client, "play", {"playing": True})
    assert "pause first" in post(client, "label", {"action": "Pass"}, 409)["error"]


def test_restart_and_next_trial(client: TestClient) -> None:
    post(client, "step", {"n": 5})
    v = post(client, "restart", {"trial": 2})
    assert v["trial"] == 2 and v["step"] == 0 and v["timeline"] == []
    assert post(client, "restart")["trial"] == 2
    post(client, "restart", {"trial": -1}, 400)


@pytest.mark.parametrize(
    ("name", "body", "status", "words"),
    [
        ("label", {"action": "Fly"}, 400, "unknown action"),
        ("label", {"action": 3}, 400, "must be an action name"),
        ("label", {}, 400, "missing field"),
        ("step", {"n": 0}, 400, "between 1 and"),
        ("step", {"n": 101}, 400, "between 1 and"),
        ("step", {"n": "3"}, 400, "must be an integer"),
        ("step", {"n": True}, 400, "must be an integer"),
        ("rewind", {"step": 1.5}, 400, "must be an integer"),
        ("speed", {"speed": 3}, 400, "speed must be one of"),
        ("speed", {"speed": "fast"}, 400, "must be a number"),
        ("play", {"playing": 1}, 400, "true or false"),
        ("restart", {"trial": 10**7}, 400, "trial must be"),
        ("restart", {"trial": HELDOUT_FIRST}, 400, "between 0 and 999999"),  # held out for the checks
        ("step", {"n": 1, "steps": 2}, 400, "unknown field 'steps'; this request takes n, tab"),
        ("label", {"action": "Halt" * 20}, 400, "longer than"),
        ("nope", {}, 404, "no such request"),
        ("undo", {}, 409, "nothing to undo"),
        ("repair", {}, 409, "no demonstrations"),
    ],
)
def test_bad_requests_get_a_clear_error(client: TestClient, name: str, body: Any, status: int, words: str) -> None:
    assert words in post(client, name, body, status)["error"]
    assert client.get("/api/state").status_code == 200  # and the server goes on


def test_malformed_bodies(client: TestClient) -> None:
    for data, status in ((b"{not json", 400), (b"[1, 2]", 400), (b"\xff\xfe", 400), (b"x" * (MAX_BODY + 1), 413)):
        r = client.post("/api/step", content=data, headers={"content-type": "application/json"})
        assert r.status_code == status and "error" in r.json()
    r = client.post("/api/label", content=b"{}", headers={"content-length": "999999999",
                                                          "content-type": "application/json"})
    assert r.status_code == 413
    r = client.get("/api/step")
    assert r.status_code == 405 and "error" in r.json()


def _drive_into_the_door(client: TestClient) -> dict[str, Any]:
    for _ in range(20):
        v = post(client, "step", {"n": 100})
        if v["collisions"]:
            return v
    raise AssertionError("nice.asp never reached the door")


def _wait_for(client: TestClient, done: Any, what: str, timeout: float = 120.0) -> dict[str, Any]:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v: dict[str, Any] = client.get("/api/state").json()
        if done(v):
            return v
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def test_repair_is_journalled_checked_resumed_undone_and_saved(tmp_path: Path) -> None:
    teacher = make_teacher(tmp_path, check_trials=2)
    client = client_of(teacher)
    v = _drive_into_the_door(client)
    assert "collision" in v["notice"] and not v["playing"]
    # Back 1.5 s: close enough that the door starts opening, far enough to stop before it.
    post(client, "rewind", {"step": v["step"] - 15})
    post(client, "label", {"action": "Halt"})
    post(client, "step", {"n": 20})
    v = post(client, "repair", status=202)
    assert v["repair"]["state"] == "running"
    assert v["repair"]["stage"] == "repair" and [s[0] for s in v["repair"]["stages"]][:2] == ["collect", "repair"]
    post(client, "repair", status=409)
    v = _wait_for(client, lambda v: v["repair"]["state"] != "running", "the repair")
    r = v["repair"]
    assert r["state"] == "done", r
    assert r["diff"].startswith("---") and "+" in r["diff"]
    assert r["after"]["satisfaction"] > r["before"]["satisfaction"]
    assert v["policy"]["versions"] == 2 and v["step"] == 0  # the same trial again, under the new policy
    assert [lab["now"] for lab in v["labels"]] == ["Halt"]  # the repaired policy halts where it was shown
    assert v["policy"]["origin"] == "repair 1" and v["policy"]["text"] != teacher.base.text
    # Does it generalize: both policies on trials the page never shows, in the background.
    v = _wait_for(client, lambda v: all(v["repair"][k] and v["repair"][k]["state"] == "done"
                                        for k in ("check_before", "check_after")), "the checks")
    before, after = v["repair"]["check_before"], v["repair"]["check_after"]
    assert before["total"] == after["total"] == 2 and before["done"] == 2
    assert before["door_collisions"] == 2 and before["successes"] == 0  # nice.asp drives into the door
    assert after["door_collisions"] < 2
    assert heldout_trials(2) == [HELDOUT_FIRST, HELDOUT_FIRST + 3]
    # The repair is in the journal: a restarted server resumes with it (and knows its checks).
    j = read_journal(journal_path(teacher.store.demos), SOCNAV)
    assert not j.problems and [p["origin"] for p in j.policies[teacher.base.id]] == ["repair 1"]
    again = client_of(make_teacher(tmp_path, check_trials=2)).get("/api/state").json()
    assert again["policy"]["origin"] == "repair 1" and again["policy"]["text"] == v["policy"]["text"]
    assert again["repair"]["state"] == "done" and "resumed" in again["repair"]["message"]
    assert again["repair"]["check_after"] == after and again["server"] != v["server"]
    saved = post(client, "save")["saved"]
    out = Path(saved["policy"])
    assert out == tmp_path / "taught.asp" and compile_file(out).ok
    assert out.read_text(encoding="utf-8") != teacher.base.text
    ex = read_mcap(saved["demos"], SOCNAV)
    assert len(ex) == saved["examples"] == v["demos"] and ex.source.count(SOURCE_LABEL) == 1
    j = read_journal(journal_path(teacher.store.demos), SOCNAV)  # Save keeps only the repairs in the journal
    assert not j.bodies and len(j.policies[teacher.base.id]) == 1 and not j.problems
    v = post(client, "undo")
    assert v["policy"]["versions"] == 1 and v["labels"][0]["now"] == "GoAlone"
    post(client, "undo", status=409)
    again = client_of(make_teacher(tmp_path)).get("/api/state").json()
    assert again["policy"]["origin"] == "nice.asp"  # the undo is journalled too
