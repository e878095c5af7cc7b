"""End to end in headless Chromium: pause, rewind, label a Halt, repair, and see the new policy halt there."""

from __future__ import annotations

import shutil
import socket
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from conftest import ROOT, make_teacher

from idipsc.teach.server import Teacher, create_app
from idipsc.teach.session import SOURCE_POLICY

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")
ARTIFACTS = ROOT / "tests" / "artifacts"
# The flags a root, offline machine needs (no sandbox; no background connections the network refuses).
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--window-size=1320,1250")

pytestmark = [
    pytest.mark.browser,
    pytest.mark.slow,
    pytest.mark.skipif(not (CHROMIUM.exists() and CHROMEDRIVER.exists()),
                       reason="needs Debian's chromium and chromium-driver (/usr/bin/chromium, /usr/bin/chromedriver)"),
]


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[str, Teacher]]:
    """A real uvicorn server on a free loopback port, in a thread."""
    import uvicorn

    teacher = make_teacher(tmp_path)
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(16)
    server = uvicorn.Server(uvicorn.Config(create_app(teacher), log_level="warning", lifespan="off"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    for _ in range(100):
        if server.started:
            break
        time.sleep(0.05)
    try:
        yield f"http://127.0.0.1:{sock.getsockname()[1]}/", teacher
    finally:
        server.should_exit = True
        thread.join(10)
        sock.close()


@pytest.fixture
def driver() -> Iterator[Any]:
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    profile = tempfile.mkdtemp(prefix="idipsc-chromium-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = str(CHROMIUM)
    for flag in (*FLAGS, f"--user-data-dir={profile}"):
        opts.add_argument(flag)
    d = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=opts)
    try:
        yield d
    finally:
        d.quit()
        shutil.rmtree(profile, ignore_errors=True)


def _wait(what: str, cond: Any, timeout: float = 60.0) -> Any:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        got = cond()
        if got:
            return got
        time.sleep(0.2)
    raise AssertionError(f"timed out waiting for {what}")


def _select(d: Any, element: str, value: str) -> None:
    d.execute_script(f"const e = document.getElementById('{element}'); e.value = '{value}';"
                     "e.dispatchEvent(new Event('change'));")


def test_label_a_halt_and_repair_in_the_browser(served: tuple[str, Teacher], driver: Any) -> None:
    from selenium.webdriver.common.by import By

    url, teacher = served
    d = driver
    d.get(url)

    def text(element: str) -> str:
        return str(d.find_element(By.ID, element).text)

    _wait("the page", lambda: "door" in text("scenario"))
    _select(d, "speed", "8")
    d.find_element(By.ID, "play").click()
    # nice.asp drives into the closed door; the page stops at the collision.
    _wait("the collision", lambda: "collision" in text("status"))
    assert text("play").endswith("Play")
    # Back 1.5 s on the rewind slider, then "from here the robot should have done Halt" (key 2).
    d.execute_script("const r = document.getElementById('rewind'); r.value = Number(r.max) - 15;"
                     "r.dispatchEvent(new Event('change'));")
    _wait("the rewind", lambda: "collision" not in text("status"))
    d.find_element(By.TAG_NAME, "body").send_keys("2")
    _wait("the label", lambda: "GoAlone → Halt" in text("labels"))
    assert "holds your Halt" in text("drive")
    _select(d, "speed", "2")
    d.find_element(By.ID, "play").click()
    time.sleep(1.5)
    d.find_element(By.ID, "play").click()
    d.find_element(By.ID, "repair").click()
    _wait("the diff", lambda: d.find_element(By.ID, "diff").is_displayed(), 120)
    assert "+" in text("diff") and "satisfaction" in text("scores")
    assert "the policy now does Halt ✓" in text("labels")
    # Watch the repaired policy in the same trial: it halts before the door by itself now.
    _select(d, "speed", "8")
    d.find_element(By.ID, "play").click()
    (session,) = teacher.sessions.values()
    _wait("the policy to halt", lambda: any(r.next == "Halt" and r.source == SOURCE_POLICY
                                            for r in session.history))
    time.sleep(0.5)
    d.find_element(By.ID, "play").click()
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    d.save_screenshot(str(ARTIFACTS / "teach.png"))
    assert session.world.collisions[2] == 0  # no door collision this time
