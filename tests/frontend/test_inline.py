"""Inline expectations: tests/data/**/*.asp carry `// E: CODE` (error), `// W: CODE` (warning) and
`// R: CODE` (a related "first declared here" note) on the line a diagnostic points at, optionally with
`@COL` for the column."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import idipsc
from idipsc.diagnostics import CODES, ProgramError, Severity
from idipsc.pipeline import compile_file, load_policy

DATA = Path(__file__).resolve().parent.parent / "data"
# Files starting with `_` are only `use`d by others (the second half of a use cycle).
ROOTS = sorted(p for p in DATA.rglob("*.asp") if not p.name.startswith("_"))
MARK = re.compile(r"//\s*([EWR]):\s*([a-z-]+)(?:@(\d+))?")
# The front end's own modules; every code they can emit through compile_file must appear in tests/data.
FRONT_END = ["parse.py", "resolve.py", "dims.py", "unitexpr.py", "pipeline.py"]
EMIT = re.compile(r"""\b(?:error|warning|Diagnostic)\(\s*"([a-z-]+)\"""")
TESTED_ELSEWHERE = {"has-holes"}  # load_policy's refusal of holes: test_has_holes below
# The limits and unreadable files need inputs too big, too deep or too odd (invalid UTF-8, symlinks) for an
# annotated file: tests/frontend/test_bad_programs.py builds them.
TESTED_ELSEWHERE |= {"too-deep", "too-large", "bad-encoding", "bad-file"}

Key = tuple[str, int, str, str]  # (file, line, kind E/W/R, code)


def _expectations(files: list[Path]) -> tuple[set[Key], set[tuple[Key, int]]]:
    lines: set[Key] = set()
    cols: set[tuple[Key, int]] = set()
    for f in files:
        for n, text in enumerate(f.read_text(encoding="utf-8").splitlines(), start=1):
            for kind, code, col in MARK.findall(text):
                key = (str(f), n, kind, code)
                lines.add(key)
                if col:
                    cols.add((key, int(col)))
    return lines, cols


def _actual(path: Path) -> tuple[set[Key], set[tuple[Key, int]], list[Path]]:
    comp = compile_file(path)
    files = [Path(f).resolve() for f in comp.sources if not f.startswith("<")]
    lines: set[Key] = set()
    cols: set[tuple[Key, int]] = set()
    for d in comp.diagnostics:
        assert d.span is not None, d
        kind = "E" if d.severity is Severity.ERROR else "W"
        key = (str(Path(d.span.file).resolve()), d.span.line, kind, d.code)
        lines.add(key)
        cols.add((key, d.span.col))
        for _note, span in d.related:
            if not span.file.startswith("<"):
                rel = (str(Path(span.file).resolve()), span.line, "R", d.code)
                lines.add(rel)
                cols.add((rel, span.col))
    return lines, cols, files


@pytest.mark.parametrize("path", ROOTS, ids=[str(p.relative_to(DATA)) for p in ROOTS])
def test_inline_expectations(path: Path) -> None:
    actual, actual_cols, files = _actual(path)
    expected, expected_cols = _expectations(files)
    assert sorted(actual) == sorted(expected)
    assert expected_cols <= actual_cols, sorted(expected_cols - actual_cols)


def test_every_front_end_code_is_covered() -> None:
    used: set[str] = set()
    for f in DATA.rglob("*.asp"):
        used.update(code for _kind, code, _col in MARK.findall(f.read_text(encoding="utf-8")))
    assert used <= set(CODES), used - set(CODES)
    package = Path(idipsc.__file__).parent
    emitted = {code for name in FRONT_END for code in EMIT.findall((package / name).read_text(encoding="utf-8"))}
    assert emitted <= set(CODES)
    assert len(emitted) > 15  # the scan finds the calls
    assert emitted - TESTED_ELSEWHERE <= used, sorted(emitted - TESTED_ELSEWHERE - used)


def test_clean_file_has_no_diagnostics() -> None:
    comp = compile_file(DATA / "clean.asp")
    assert comp.diagnostics == []
    assert comp.policy is not None and len(comp.policy.rules) == 6


def test_holes_are_counted_by_kind() -> None:
    """The holes that do infer are counted even though others in the file are errors."""
    comp = compile_file(DATA / "holes.asp")
    assert comp.lowered is not None
    assert comp.lowered.pred_holes == 2  # `to Halt when ??` and `!??`


def test_load_policy_raises_the_errors() -> None:
    with pytest.raises(ProgramError) as info:
        load_policy(DATA / "holes.asp")
    assert {d.code for d in info.value.diagnostics} == {"uninferable-hole"}


def test_has_holes(tmp_path: Path) -> None:
    sketch = tmp_path / "sketch.asp"
    sketch.write_text("use socnav;\nparam p: m = ??;\nfrom GoAlone { to Halt when norm(goal) < p; }\n")
    with pytest.raises(ProgramError) as info:
        load_policy(sketch)
    assert [d.code for d in info.value.diagnostics] == ["has-holes"]
    policy, comp = load_policy(sketch, allow_holes=True)
    assert comp.lowered is not None and comp.lowered.param_holes == 1
    assert policy.param("p") is not None and policy.param("p").default is None  # type: ignore[union-attr]


def test_duplicate_shows_both_places() -> None:
    comp = compile_file(DATA / "duplicate.asp")
    near = [d for d in comp.diagnostics if d.code == "duplicate" and "'near'" in d.message]
    assert len(near) == 1
    (d,) = near
    assert d.span is not None and d.span.line == 6
    assert [(note, span.line, span.col) for note, span in d.related] == [("first declared here", 5, 7)]
