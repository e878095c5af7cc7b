"""Shared set-up of the teach tests: a teaching server over examples/nice.asp in the door scenario."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from idipsc.domain import SOCNAV
from idipsc.teach.journal import DemoStore
from idipsc.teach.server import Teacher
from idipsc.teach.session import Config, compile_policy

ROOT = Path(__file__).resolve().parents[2]
NICE = ROOT / "examples" / "nice.asp"


_STORES: list[DemoStore] = []  # closed after each test, as `idipsc teach` closes its store on the way out


def make_teacher(tmp: Path, *, kind: str = "door", demos: str = "demos.mcap") -> Teacher:
    """A teacher as `idipsc teach examples/nice.asp --scenario door` builds it, writing under `tmp`."""
    config = Config(str(NICE), kind, 0, 0, None, tmp / "taught.asp", 0.95, 30.0)  # type: ignore[arg-type]
    base = compile_policy(str(NICE), NICE.read_text(encoding="utf-8"), NICE.name)
    store = DemoStore(tmp / demos, SOCNAV)
    _STORES.append(store)
    return Teacher(config, store, base)


@pytest.fixture(autouse=True)
def _close_stores() -> Iterator[None]:
    """Close every journal a test's teachers opened (a "killed" server's too: the OS would have)."""
    yield
    while _STORES:
        _STORES.pop().close()


@pytest.fixture
def teacher(tmp_path: Path) -> Teacher:
    return make_teacher(tmp_path)
