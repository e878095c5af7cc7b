"""End to end in headless Chromium: the teaching loop (pause, rewind with a preview, label a Halt, repair,
see the new policy halt there and how it does on new trials), two tabs, and a server that is killed
and restarted under the open page."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from conftest import ACCESS, HAVE_CHROMIUM, NICE, ROOT, TOKEN, chromium, make_teacher, running

from idipsc.teach.server import Teacher, create_app
from idipsc.teach.session import SOURCE_POLICY

ARTIFACTS = ROOT / "tests" / "artifacts"

pytestmark = [
    pytest.mark.browser,
    pytest.mark.slow,
    pytest.mark.skipif(not HAVE_CHROMIUM,
                       reason="needs Debian's chromium and chromium-driver (/usr/bin/chromium, /usr/bin/chromedriver)"
                              " and selenium"),
]


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[str, Teacher]]:
    """A real uvicorn server on a free loopback port, in a thread; the address with the token."""
    teacher = make_teacher(tmp_path, check_trials=3)
    with running(create_app(teacher, ACCESS)) as port:
        yield f"http://127.0.0.1:{port}/?token={TOKEN}", teacher


@pytest.fixture
def driver() -> Iterator[Any]:
    with chromium() as d:
        yield d


def _wait(what: str, cond: Any, timeout: float = 60.0) -> Any:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        got = cond()
        if got:
            return got
        time.sleep(0.2)
    raise AssertionError(f"timed out waiting for {what}")


def _text(d: Any, element: str) -> str:
    from selenium.webdriver.common.by import By

    return str(d.find_element(By.ID, element).text)


def _shown(d: Any, element: str) -> bool:
    from selenium.webdriver.common.by import By

    return bool(d.find_element(By.ID, element).is_displayed())


def _select(d: Any, element: str, value: str) -> None:
    d.execute_script(f"const e = document.getElementById('{element}'); e.value = '{value}';"
                     "e.dispatchEvent(new Event('change'));")


def _drive_into_the_door_and_label_halt(d: Any) -> None:
    from selenium.webdriver.common.by import By

    _wait("the page", lambda: "door" in _text(d, "scenario"))
    _select(d, "speed", "8")
    d.find_element(By.ID, "play").click()
    # nice.asp drives into the closed door; the page stops at the collision.
    _wait("the collision", lambda: "collision" in _text(d, "status"))
    assert _text(d, "play").endswith("Play")
    # Back 1.5 s on the rewind slider, then "from here the robot should have done Halt" (key 2).
    d.execute_script("const r = document.getElementById('rewind'); r.value = Number(r.max) - 15;"
                     "r.dispatchEvent(new Event('change'));")
    _wait("the rewind", lambda: "collision" not in _text(d, "status"))
    d.find_element(By.TAG_NAME, "body").send_keys("2")
    _wait("the label", lambda: "GoAlone → Halt" in _text(d, "labels"))
    assert "holds your Halt" in _text(d, "drive")


def test_label_a_halt_and_repair_in_the_browser(served: tuple[str, Teacher], driver: Any) -> None:
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    url, teacher = served
    d = driver
    d.get(url)
    _wait("the token out of the address bar", lambda: d.current_url == url.split("?")[0])
    _drive_into_the_door_and_label_halt(d)
    session = teacher.session
    _select(d, "speed", "2")
    d.find_element(By.ID, "play").click()
    time.sleep(1.5)
    d.find_element(By.ID, "play").click()
    _wait("the pause", lambda: _text(d, "play").endswith("Play"))
    # Rewind, frame by frame: pointing at the slider previews a moment without going there.
    steps = len(session.history)
    rewind = d.find_element(By.ID, "rewind")
    ActionChains(d).move_to_element_with_offset(rewind, -rewind.size["width"] // 4, 0).perform()
    _wait("the preview", lambda: "s ago" in _text(d, "rewind-at"))
    assert len(session.history) == steps  # only a preview
    ActionChains(d).move_to_element(d.find_element(By.ID, "repair")).perform()
    d.find_element(By.ID, "back").click()
    _wait("one step back", lambda: len(session.history) == steps - 1)
    d.find_element(By.TAG_NAME, "body").send_keys(Keys.ARROW_LEFT)
    _wait("another step back", lambda: len(session.history) == steps - 2)
    d.find_element(By.TAG_NAME, "body").send_keys(Keys.ARROW_RIGHT)
    _wait("one step forward", lambda: len(session.history) == steps - 1)
    # Repair: the stages show while it runs (the POST's answer already does: the observer sees it).
    d.execute_script("window.stagesSeen = ''; new MutationObserver(() => { const s = document.getElementById('stages');"
                     " if (!s.hidden) window.stagesSeen += s.textContent; })"
                     ".observe(document.getElementById('stages'), {attributes: true, childList: true, subtree: true});")
    d.find_element(By.ID, "repair").click()
    _wait("the diff", lambda: _shown(d, "diff"), 120)
    assert "localization, SRTR, predicate repair" in d.execute_script("return window.stagesSeen")
    assert "+" in _text(d, "diff") and "agreement" in _text(d, "scores")
    assert "the policy now does Halt ✓" in _text(d, "labels")
    # Does it generalize: 3 trials the page never shows, before and after, in the background.
    _wait("the new trials", lambda: _text(d, "general").count("of 3 succeeded") == 2, 120)
    assert "never shows you" in _text(d, "general")
    # The repaired policy wraps in its panel: the page never scrolls sideways.
    d.find_element(By.CSS_SELECTOR, "#policy-box summary").click()
    assert "repair 1" in _text(d, "policy-box") and session.policy.text.split("\n")[0] in _text(d, "policy-text")
    assert d.execute_script("return document.documentElement.scrollWidth <= document.documentElement.clientWidth")
    # Watch the repaired policy in the same trial: it halts before the door by itself now.
    _select(d, "speed", "8")
    d.find_element(By.ID, "play").click()
    _wait("the policy to halt", lambda: any(r.next == "Halt" and r.source == SOURCE_POLICY for r in session.history))
    time.sleep(0.5)
    d.find_element(By.ID, "play").click()
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    d.save_screenshot(str(ARTIFACTS / "teach.png"))
    assert session.world.collisions[2] == 0  # no door collision this time
    errors = [e["message"] for e in d.get_log("browser") if e["level"] == "SEVERE"]
    assert not errors, errors  # the page's script ran without an error


def test_a_second_tab_watches_and_can_take_over(served: tuple[str, Teacher], driver: Any) -> None:
    from selenium.webdriver.common.by import By

    url, teacher = served
    d = driver
    d.get(url)
    _wait("the page", lambda: "door" in _text(d, "scenario"))
    first = d.current_window_handle
    d.switch_to.new_window("tab")
    d.get(url)
    _wait("the read-only banner", lambda: _shown(d, "watching"))
    assert "only watches" in _text(d, "watching") and not d.find_element(By.ID, "play").is_enabled()
    d.switch_to.window(first)
    d.find_element(By.ID, "step").click()  # the first tab still controls the session ...
    _wait("the step", lambda: len(teacher.session.history) == 1)
    d.switch_to.window(d.window_handles[1])
    _wait("the step, watched", lambda: "t = 0.1 s" in _text(d, "clock"))  # ... and the second one follows it
    d.find_element(By.ID, "takeover").click()
    _wait("the take-over", lambda: not _shown(d, "watching"))
    d.find_element(By.ID, "step").click()
    _wait("its step", lambda: len(teacher.session.history) == 2)
    d.switch_to.window(first)
    _wait("the first tab to know", lambda: "Another tab took over" in _text(d, "watching"), 15)


# -- a killed server --------------------------------------------------------------------------------------
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _start(tmp: Path, port: int, token: str | None) -> tuple[subprocess.Popen[str], str]:
    env = {k: v for k, v in os.environ.items() if k != "IDIPSC_TEACH_TOKEN"}
    if token:
        env["IDIPSC_TEACH_TOKEN"] = token
    cmd = [sys.executable, "-c", "from idipsc.cli import main; main()", "teach", str(NICE), "--scenario", "door",
           "--demos", str(tmp / "demos.mcap"), "-o", str(tmp / "out.asp"), "--port", str(port),
           "--check-trials", "0", "--min-score", "0.95", "--repair-timeout", "30"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT, env=env)
    assert proc.stdout is not None
    said = ""
    for line in proc.stdout:
        said += line
        if "?token=" in line:
            return proc, said
    proc.kill()
    raise AssertionError(f"the server did not start: {said}")


def _api(port: int, name: str, body: dict[str, object] | None = None) -> dict[str, Any]:
    url = f"http://127.0.0.1:{port}/api/{name}?token={TOKEN}"
    req = urllib.request.Request(url, data=None if body is None else json.dumps(body).encode(),
                                 headers={"Content-Type": "application/json"}, method="GET" if body is None else "POST")
    with urllib.request.urlopen(req, timeout=30) as resp:
        data: dict[str, Any] = json.loads(resp.read())
        return data


def _repair_over_http(port: int) -> None:
    """Demonstrate (the user's clicks, sent as the page sends them) and repair, until it is done."""
    v: dict[str, Any] = {}
    for _ in range(20):
        v = _api(port, "step", {"n": 100})
        if v["collisions"]:
            break
    _api(port, "rewind", {"step": v["step"] - 15})
    _api(port, "label", {"action": "Halt"})
    _api(port, "step", {"n": 20})
    _api(port, "repair", {})
    _wait("the repair", lambda: _api(port, "state")["repair"]["state"] != "running", 120)
    assert _api(port, "state")["policy"]["origin"] == "repair 1"


def test_the_page_survives_a_killed_server_and_resumes_after_a_restart(tmp_path: Path, driver: Any) -> None:
    d = driver
    port = _free_port()
    proc, _ = _start(tmp_path, port, TOKEN)
    try:
        d.get(f"http://127.0.0.1:{port}/?token={TOKEN}")
        _wait("the page", lambda: "door" in _text(d, "scenario"))
        _repair_over_http(port)
        _wait("the repaired policy on the page", lambda: "repair 1" in _text(d, "policy"))
        repaired = _text(d, "diff")
        proc.send_signal(signal.SIGKILL)  # no clean-up at all: only the journal is left
        proc.wait(10)
        _wait("the banner", lambda: _shown(d, "offline"), 15)
        assert "does not answer" in _text(d, "offline") and "Trying again in" in _text(d, "offline")
        # The same options and token: the page reconnects by itself and the repaired policy drives again.
        proc, said = _start(tmp_path, port, TOKEN)
        assert "resuming with the policy of repair 1" in said
        _wait("the reconnection", lambda: not _shown(d, "offline"), 30)
        _wait("the restart notice", lambda: "restarted" in _text(d, "notice"))
        assert "repair 1" in _text(d, "policy") and _text(d, "diff") == repaired
        assert not d.find_element("id", "play").get_attribute("disabled")  # this tab controls it again
        # A restart with a new token: the page says what to do instead of retrying in silence.
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(30) == 0
        _wait("the banner again", lambda: _shown(d, "offline"), 15)
        proc, said = _start(tmp_path, port, None)
        _wait("the refusal", lambda: "refuses this page" in _text(d, "offline"), 30)
        assert "new token" in _text(d, "offline")
    finally:
        proc.kill()
        proc.wait(10)
