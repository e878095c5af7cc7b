"""The README is a user's page: short, its two commands are the ones CI runs, and every link resolves."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").glob("*.md"))
MAX_LINES = 250

DEMO_COMMAND = "python3 -m venv .venv && .venv/bin/pip install -q -e . && .venv/bin/idipsc demo --out report/"
TEST_COMMAND = (
    "python3 -m venv .venv && .venv/bin/pip install -q -e '.[test]' -c .ci/constraints.txt"
    " && .venv/bin/pytest -q -n 2"
)
# The documentation pages the README must link (some are written beside this test; all must exist).
LINKED_DOCS = ("LANGUAGE.md", "TEACH.md", "DEMOS.md", "JSON.md", "RESULTS.md", "ARCHITECTURE.md")
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
OUTSIDE = ".." + "/shared"  # spelt in two pieces so that this file does not match itself


def _pages() -> list[Path]:
    return [README, *DOCS]


def test_readme_is_short() -> None:
    n = len(README.read_text(encoding="utf-8").splitlines())
    assert n <= MAX_LINES, f"README.md has {n} lines; at most {MAX_LINES} (details go to docs/)"


def test_readme_has_the_two_commands_byte_for_byte() -> None:
    lines = README.read_text(encoding="utf-8").splitlines()
    assert DEMO_COMMAND in lines
    assert TEST_COMMAND in lines


def _ci_lines() -> list[str]:
    return [line.strip() for line in (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()]


def test_readme_test_command_is_what_ci_runs() -> None:
    """The install arguments and the pytest call of .ci/run, as the README's test command spells them."""
    ci = _ci_lines()
    installs = [shlex.split(line) for line in ci if " pip install " in line and "'.[test]'" in line]
    assert len(installs) == 1, ".ci/run should install the test extras once"
    args = installs[0][installs[0].index("install") + 1:]
    args = [a for a in args if a not in ("--quiet", "-q")]
    readme_install = shlex.split(TEST_COMMAND.split(" && ")[1])
    assert readme_install[readme_install.index("install") + 1:] == ["-q", *args]
    pytest_runs = [line for line in ci if line.startswith(".venv/bin/pytest")]
    assert pytest_runs, ".ci/run runs no pytest"
    assert TEST_COMMAND.endswith(" && " + pytest_runs[-1])


def test_readme_links_every_doc() -> None:
    targets = set(LINK.findall(README.read_text(encoding="utf-8")))
    missing = [name for name in LINKED_DOCS if f"docs/{name}" not in targets]
    assert not missing, f"README.md does not link {missing}"


@pytest.mark.parametrize("page", _pages(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_relative_links_resolve(page: Path) -> None:
    broken = []
    for target in LINK.findall(page.read_text(encoding="utf-8")):
        if re.match(r"[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue  # a URL, or an anchor in the same page
        path = target.split("#", 1)[0]
        if not (page.parent / path).exists():
            broken.append(target)
    broken = sorted(set(broken))
    assert not broken, f"{page.relative_to(ROOT)} links to files that do not exist: {broken}"


@pytest.mark.parametrize("page", _pages(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_no_page_points_outside_the_clone(page: Path) -> None:
    hits = [n for n, line in enumerate(page.read_text(encoding="utf-8").splitlines(), 1) if OUTSIDE in line]
    assert not hits, f"{page.relative_to(ROOT)} mentions {OUTSIDE} on lines {hits}"
