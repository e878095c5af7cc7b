"""The teaching server's API through Starlette's test client: every endpoint, bad requests, save, repair."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest
from starlette.testclient import TestClient

from idipsc.demos.mcap_format import read_mcap
from idipsc.domain import SOCNAV
from idipsc.pipeline import compile_file
from idipsc.teach.journal import journal_path
from idipsc.teach.server import COOKIE, MAX_BODY, Teacher, create_app
from idipsc.teach.session import LABEL_WEIGHT, REWIND_STEPS, SOURCE_LABEL


@pytest.fixture
def client(teacher: Teacher) -> TestClient:
    return TestClient(create_app(teacher))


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


def test_state_gives_each_browser_its_own_world(teacher: Teacher) -> None:
    a, b = TestClient(create_app(teacher)), TestClient(create_app(teacher))
    sa = a.get("/api/state")
    assert COOKIE in sa.cookies
    post(a, "step", {"n": 7})
    assert a.get("/api/state").json()["step"] == 7
    vb = b.get("/api/state").json()
    assert vb["step"] == 0 and vb["episode"] != sa.json()["episode"]
    assert len(teacher.sessions) == 2
    v = sa.json()
    assert v["kind"] == "door" and v["door"]["closed"] and v["action"] == "GoAlone"
    assert v["actions"] == list(SOCNAV.actions) and v["robot"]["pos"] == [1.0, 1.1]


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
    r = client.post("/api/label", content=b"{}", headers={"content-length": "999999999"})
    assert r.status_code == 413
    r = client.get("/api/step")
    assert r.status_code == 405 and "error" in r.json()


def _drive_into_the_door(client: TestClient) -> dict[str, Any]:
    for _ in range(20):
        v = post(client, "step", {"n": 100})
        if v["collisions"]:
            return v
    raise AssertionError("nice.asp never reached the door")


def test_repair_undo_and_save(client: TestClient, teacher: Teacher, tmp_path: Path) -> None:
    v = _drive_into_the_door(client)
    assert "collision" in v["notice"] and not v["playing"]
    # Back 1.5 s: close enough that the door starts opening, far enough to stop before it.
    post(client, "rewind", {"step": v["step"] - 15})
    post(client, "label", {"action": "Halt"})
    post(client, "step", {"n": 20})
    v = post(client, "repair", status=202)
    assert v["repair"]["state"] == "running"
    post(client, "repair", status=409)
    for _ in range(300):
        v = client.get("/api/state").json()
        if v["repair"]["state"] != "running":
            break
        time.sleep(0.1)
    r = v["repair"]
    assert r["state"] == "done", r
    assert r["diff"].startswith("---") and "+" in r["diff"]
    assert r["after"]["satisfaction"] > r["before"]["satisfaction"]
    assert v["policy"]["versions"] == 2 and v["step"] == 0  # the same trial again, under the new policy
    assert [lab["now"] for lab in v["labels"]] == ["Halt"]  # the repaired policy halts where it was shown
    saved = post(client, "save")["saved"]
    out = Path(saved["policy"])
    assert out == tmp_path / "taught.asp" and compile_file(out).ok
    assert out.read_text(encoding="utf-8") != teacher.base.text
    ex = read_mcap(saved["demos"], SOCNAV)
    assert len(ex) == saved["examples"] == v["demos"] and ex.source.count(SOURCE_LABEL) == 1
    assert not journal_path(teacher.store.demos).exists()
    v = post(client, "undo")
    assert v["policy"]["versions"] == 1 and v["labels"][0]["now"] == "GoAlone"
    post(client, "undo", status=409)
