"""Shared set-up of the teach tests: a teaching server over examples/nice.asp in the door scenario."""

from __future__ import annotations

import contextlib
import importlib.util
import shutil
import socket
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from starlette.testclient import TestClient
from starlette.types import ASGIApp

from idipsc.domain import SOCNAV
from idipsc.teach.journal import DemoStore
from idipsc.teach.server import Access, Teacher, create_app
from idipsc.teach.session import Config, compile_policy

ROOT = Path(__file__).resolve().parents[2]
NICE = ROOT / "examples" / "nice.asp"
TOKEN = "test-token-0123456789abcdef"
ACCESS = Access.for_host("127.0.0.1", TOKEN)
BASE_URL = "http://127.0.0.1:8765"  # what a browser sends as Host; no socket is opened at this port


_STORES: list[DemoStore] = []  # closed after each test, as `idipsc teach` closes its store on the way out


def make_teacher(tmp: Path, *, kind: str = "door", demos: str = "demos.mcap", check_trials: int = 0) -> Teacher:
    """A teacher as `idipsc teach examples/nice.asp --scenario door` builds it, writing under `tmp`.

    No held-out trials by default: they would only slow the tests that are not about them."""
    config = Config(str(NICE), kind, 0, 0, None, tmp / "taught.asp", 0.95, 30.0,  # type: ignore[arg-type]
                    check_trials=check_trials)
    base = compile_policy(str(NICE), NICE.read_text(encoding="utf-8"), NICE.name)
    store = DemoStore(tmp / demos, SOCNAV)
    _STORES.append(store)
    return Teacher(config, store, base)


def client_of(teacher: Teacher, *, token: bool = True) -> TestClient:
    """A client through the guard, as the page is: the token given once in the address, then its cookie."""
    client = TestClient(create_app(teacher, ACCESS), base_url=BASE_URL)
    if token:
        assert client.get(f"/?token={TOKEN}").status_code == 200
    return client


@pytest.fixture(autouse=True)
def _close_stores() -> Iterator[None]:
    """Close every journal a test's teachers opened (a "killed" server's too: the OS would have)."""
    yield
    while _STORES:
        _STORES.pop().close()


@pytest.fixture
def teacher(tmp_path: Path) -> Teacher:
    return make_teacher(tmp_path)


@contextlib.contextmanager
def running(app: ASGIApp) -> Iterator[int]:
    """A real uvicorn server of `app` on a free loopback port, in a thread; its port."""
    import uvicorn

    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(16)
    server = uvicorn.Server(uvicorn.Config(app, log_level="warning", lifespan="off", proxy_headers=False))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    for _ in range(200):
        if server.started:
            break
        time.sleep(0.05)
    try:
        yield int(sock.getsockname()[1])
    finally:
        server.should_exit = True
        thread.join(10)
        sock.close()


CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")
HAVE_CHROMIUM = CHROMIUM.exists() and CHROMEDRIVER.exists() and importlib.util.find_spec("selenium") is not None
# The flags a root, offline machine needs (no sandbox; no background connections the network refuses).
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--window-size=1320,1250")


@contextlib.contextmanager
def chromium() -> Iterator[Any]:
    """Headless Chromium through chromedriver, with a fresh profile."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    profile = tempfile.mkdtemp(prefix="idipsc-chromium-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = str(CHROMIUM)
    for flag in (*FLAGS, f"--user-data-dir={profile}"):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})  # the page's console, for its errors
    d = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=opts)
    try:
        yield d
    finally:
        d.quit()
        shutil.rmtree(profile, ignore_errors=True)
