"""docs/LANGUAGE.md lists exactly the diagnostic codes of idipsc.diagnostics.CODES, in order."""

from __future__ import annotations

import re
from pathlib import Path

from idipsc.diagnostics import CODES

DOC = Path(__file__).resolve().parent.parent / "docs" / "LANGUAGE.md"
ROW = re.compile(r"^\| `([a-z-]+)` \| (.*) \|$")


def code_table() -> str:
    """The table as docs/LANGUAGE.md must contain it (paste this when CODES changes)."""
    return "| Code | Meaning |\n|---|---|\n" + "".join(f"| `{c}` | {m} |\n" for c, m in CODES.items())


def test_code_table_matches_codes() -> None:
    text = DOC.read_text(encoding="utf-8")
    rows = [m.groups() for m in map(ROW.match, text.splitlines()) if m]
    assert rows == list(CODES.items()), "regenerate the table in docs/LANGUAGE.md:\n" + code_table()
    assert code_table() in text


def test_reference_example_is_door_asp() -> None:
    """The complete example of the reference is examples/door.asp, verbatim."""
    door = (DOC.parent.parent / "examples" / "door.asp").read_text(encoding="utf-8")
    assert f"```\n{door}```" in DOC.read_text(encoding="utf-8")
