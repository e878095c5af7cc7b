"""A clone carries everything: no test, benchmark, doc or the README reads the `shared/` folder beside it."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# `../shared`, `"shared" / "data"` and `shared/data|design|paper` all mean the folder beside a developer's checkout.
OUTSIDE = re.compile(r"\.\./shared|[\"']shared[\"']\s*/|(?<![\w/])shared/(data|design|paper)\b")


def _files() -> list[Path]:
    paths = [ROOT / "README.md", *(ROOT / "docs").rglob("*.md")]
    for folder in ("tests", "bench", "idipsc", "examples", ".ci"):
        paths += [p for p in (ROOT / folder).rglob("*") if p.is_file() and p.suffix in {".py", ".md", ".toml", ""}]
    return [p for p in paths if "data/pips" not in p.as_posix() and p != Path(__file__).resolve()]


def test_nothing_reads_the_folder_beside_the_clone() -> None:
    hits = [
        f"{p.relative_to(ROOT)}:{n}: {line.strip()}"
        for p in _files()
        for n, line in enumerate(p.read_text(encoding="utf-8", errors="replace").splitlines(), 1)
        if OUTSIDE.search(line)
    ]
    assert not hits, "these read ../shared, which a user's clone does not have:\n" + "\n".join(hits)


def test_the_bundled_pips_data_says_where_it_came_from() -> None:
    pips = ROOT / "tests" / "data" / "pips"
    assert (pips / "LICENSE").read_text(encoding="utf-8").startswith("MIT License")
    assert "ut-amrl/pips" in (pips / "README.md").read_text(encoding="utf-8")
    assert len(list((pips / "examples").glob("del_*.json"))) == 4
