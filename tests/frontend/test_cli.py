"""`idipsc check` and `idipsc fmt` from the command line: output, exit codes, files never clobbered."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from idipsc.cli import check as check_module
from idipsc.cli import fmt as fmt_module
from idipsc.cli import main
from idipsc.diagnostics import CODES

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "examples").glob("*.asp"))
DOOR = ROOT / "examples" / "door.asp"
DATA = ROOT / "tests" / "data"


def run(*args: str) -> click.testing.Result:
    return CliRunner().invoke(main, list(args))


def test_check_examples() -> None:
    result = run("check", *map(str, EXAMPLES))
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()
    assert len(lines) == len(EXAMPLES)
    door = next(line for line in lines if "door.asp" in line)
    assert door.endswith("door.asp: ok (domain socnav): 4 actions, 8 inputs, 4 params, 6 rules; "
                         "holes: 0 predicate, 0 parameter")
    thermo = next(line for line in lines if "thermostat.asp" in line)
    assert "(domain thermostat): 3 actions, 4 inputs, 5 params" in thermo
    assert result.stderr == ""


def test_check_reports_errors_with_caret() -> None:
    path = DATA / "dims.asp"
    result = run("check", str(path))
    assert result.exit_code == 1
    err = result.stderr.splitlines()
    head = f"{path}:12:20: error[dim-mismatch]: `+` needs operands of the same dimension"
    i = err.index(head)
    assert err[i + 1] == "  12 |     to Halt   when norm(goal) + wait < near;                 // E: dim-mismatch@20"
    assert err[i + 2] == "       " + " " * 19 + "^" * len("norm(goal) + wait")
    assert err[i + 3] == "  = note: left side is m, right side is s"
    assert sum(line.startswith(f"{path}:") and "error[" in line for line in err) == 16  # several per run
    assert result.stdout.strip() == f"{path}: 16 errors"


def test_check_several_files_one_bad() -> None:
    result = run("check", str(DOOR), str(DATA / "syntax_missing_semi.asp"), str(DATA / "unreachable.asp"))
    assert result.exit_code == 1
    assert f"{DATA / 'syntax_missing_semi.asp'}:4:22: error[syntax]: missing ';'" in result.stderr
    assert "warning[unreachable]" in result.stderr
    assert "unreachable.asp: ok, 4 warnings" in result.stdout


def test_warnings_alone_exit_zero() -> None:
    result = run("check", str(DATA / "unreachable.asp"))
    assert result.exit_code == 0
    assert result.stderr.count("warning[unreachable]") >= 4


def test_duplicate_shows_both_places() -> None:
    result = run("check", str(DATA / "duplicate.asp"))
    assert f"{DATA / 'duplicate.asp'}:6:7: error[duplicate]: 'near' is declared twice" in result.stderr
    assert f"{DATA / 'duplicate.asp'}:5:7: note: first declared here" in result.stderr


def test_json_format() -> None:
    result = run("check", "--format", "json", str(DATA / "names.asp"), str(DOOR))
    assert result.exit_code == 1
    diags = [json.loads(line) for line in result.stderr.splitlines()]
    assert {d["code"] for d in diags} == {"unknown-name", "unknown-action", "not-a-value"}
    first = diags[0]
    assert (first["line"], first["col"], first["severity"]) == (7, 25, "error")
    assert all(d["code"] in CODES for d in diags)
    doc = json.loads(result.stdout)
    assert (doc["command"], doc["ok"], doc["exit_code"]) == ("check", False, 1)
    assert doc["diagnostics"] == diags  # the document holds what stderr got
    bad, good = doc["files"]
    assert (bad["ok"], bad["errors"], bad["holes"], bad["demos"]) == (False, 8, None, None)
    assert bad["diagnostics"] == [d for d in diags if d["file"] == str(DATA / "names.asp")]
    assert good == {"file": str(DOOR), "ok": True, "errors": 0, "warnings": 0, "domain": "socnav",
                    "actions": 4, "inputs": 8, "params": 4, "rules": 6, "holes": {"predicate": 0, "parameter": 0},
                    "diagnostics": [], "demos": None}


def test_holes_are_summarized(tmp_path: Path) -> None:
    sketch = tmp_path / "sketch.asp"
    sketch.write_text("use socnav;\nparam p: m = ??;\nfrom GoAlone {\n    to Halt when ?? && norm(goal) < p;\n"
                      "    to Pass when norm(goal) > ?? || ??;\n}\n")
    result = run("check", str(sketch))
    assert result.exit_code == 0, result.output
    assert result.stdout.strip().endswith("1 param, 2 rules; holes: 2 predicate, 2 parameter")


@pytest.mark.parametrize(("stage", "expected"), [
    ("parse", "    to Halt   when !door_open && norm(door_pos) < door_stop;"),
    ("resolve", "param near: m = 2.0 m"),
    ("lower", "rule line 10: GoAlone -> Halt when (!(door_open) && (norm(door_pos) < door_stop))"),
])
def test_dump_after(stage: str, expected: str) -> None:
    result = run("check", "--dump-after", stage, str(ROOT / "examples" / "door.asp"))
    assert result.exit_code == 0, result.output
    assert any(line.startswith(expected) for line in result.stdout.splitlines())
    assert result.stdout.splitlines()[-1].endswith("holes: 0 predicate, 0 parameter")


def test_dump_after_in_json() -> None:
    result = run("check", "--format", "json", "--dump-after", "lower", str(ROOT / "examples" / "door.asp"))
    (file_summary,) = json.loads(result.stdout)["files"]
    assert file_summary["dump"].startswith("policy ")


def test_usage_errors() -> None:
    assert run("check").exit_code == 2
    assert run("check", str(DATA / "nope.asp")).exit_code == 2
    result = run("check", str(ROOT / "README.md"))
    assert result.exit_code == 2 and "not a policy" in result.output
    assert run("check", "--dump-after", "emit", str(DOOR)).exit_code == 2


def test_not_utf8(tmp_path: Path) -> None:
    """A file that is not UTF-8 is an input file idipsc cannot read (exit 3), shown at its first bad byte."""
    bad = tmp_path / "latin.asp"
    bad.write_bytes(b"use socnav;\nparam caf\xe9: m = 1 m;\n")
    result = run("check", str(bad))
    assert result.exit_code == 3
    assert f"{bad}:2:10: error[bad-encoding]: byte 0xe9 at offset 21 is not UTF-8 text" in result.stderr
    assert result.stdout == f"{bad}: 1 error\n"
    assert run("fmt", str(bad)).exit_code == 3
    assert bad.read_bytes() == b"use socnav;\nparam caf\xe9: m = 1 m;\n"


def _copy(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


MESSY = ("// a policy\nuse socnav;   // the hallway\nparam  near :m=2 m ;\n\n\n/* thresholds\n   above */\n"
         "from GoAlone{to Halt when norm(goal)<near; // close\n}\n")
TIDY = ("// a policy\nuse socnav;   // the hallway\nparam near: m = 2 m;\n\n/* thresholds\n   above */\n"
        "from GoAlone {\n    to Halt when norm(goal) < near;        // close\n}\n")


def test_fmt_rewrites_and_keeps_comments(tmp_path: Path) -> None:
    path = _copy(tmp_path, "messy.asp", MESSY)
    os.chmod(path, 0o644)
    result = run("fmt", str(path))
    assert result.exit_code == 0, result.output
    assert path.read_text() == TIDY
    assert result.stdout.strip() == f"{path}: formatted"
    assert oct(path.stat().st_mode & 0o777) == "0o644"  # the atomic rename keeps the file's mode
    assert run("fmt", str(path)).stdout == ""  # idempotent: nothing left to do
    assert path.read_text() == TIDY


def test_fmt_check(tmp_path: Path) -> None:
    messy, tidy = _copy(tmp_path, "messy.asp", MESSY), _copy(tmp_path, "tidy.asp", TIDY)
    result = run("fmt", "--check", str(messy), str(tidy))
    assert result.exit_code == 1
    assert result.stdout.strip() == f"{messy}: not formatted"
    assert messy.read_text() == MESSY  # --check changes nothing
    assert run("fmt", "--check", str(tidy)).exit_code == 0
    assert run("fmt", "--check", *map(str, EXAMPLES)).exit_code == 0  # every example is formatted


def test_fmt_refuses_a_file_that_does_not_parse(tmp_path: Path) -> None:
    text = "use socnav;\nparam near: m = 2 m\nfrom GoAlone { to Halt when door_open; }\n"
    path = _copy(tmp_path, "broken.asp", text)
    before = path.stat().st_mtime_ns
    result = run("fmt", str(path))
    assert result.exit_code == 1
    assert f"{path}:2:20: error[syntax]: missing ';'" in result.stderr
    assert "   2 | param near: m = 2 m" in result.stderr
    assert path.read_text() == text and path.stat().st_mtime_ns == before
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind


def test_fmt_never_writes_what_does_not_round_trip(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The safety net: if the printer ever dropped a comment, fmt stops (exit 70) and leaves the file."""
    path = _copy(tmp_path, "messy.asp", MESSY)
    monkeypatch.setattr(fmt_module, "format_text", lambda text, file: TIDY.replace("// close", ""))
    crash_dir = tmp_path / "crash"
    crash_dir.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(crash_dir))  # the crash report, kept out of the real /tmp
    result = run("fmt", str(path))
    assert result.exit_code == 70
    assert path.read_text() == MESSY
    (report,) = crash_dir.glob("idipsc-crash-*.txt")
    assert str(report) in result.output and "FormatterBug" in report.read_text()


def test_merge_demo_options() -> None:
    """Options exported by the demo scorer join `check`'s; one it shares (`--format`) is not duplicated."""
    @click.option("--format", type=click.Choice(["text", "json"]), default="text")
    def command(**kwargs: object) -> None:
        pass

    extra = [click.option("--min-score", type=float, default=None),
             click.option("--format", type=click.Choice(["text", "json", "csv"]), default="text")]
    merged = check_module.merge_options(command, extra)
    params = merged.__click_params__  # type: ignore[attr-defined]
    assert sorted(p.name for p in params) == ["format", "min_score"]
    fmt = next(p for p in params if p.name == "format")
    assert isinstance(fmt.type, click.Choice) and "csv" not in fmt.type.choices


def test_installed_command_runs_from_elsewhere(tmp_path: Path) -> None:
    """The console entry point works from any directory (the stdlib ships inside the package)."""
    proc = subprocess.run([sys.executable, "-c", "from idipsc.cli import main; main()", "check",
                           str(ROOT / "examples" / "door.asp")], cwd=tmp_path, capture_output=True, text=True,
                          check=False)
    assert proc.returncode == 0, proc.stderr
    assert "door.asp: ok" in proc.stdout


def _demo_file(tmp_path: Path) -> Path:
    state = {"goal": [8.0, 0.0], "target": [1.0, 0.0], "robot_vel": [1.0, 0.0],
             "human_pos": [[1.5, 0.0], [2.0, 0.0], [100.0, 0.0]], "human_vel": [[0.0, 0.0]] * 3,
             "human_present": [True, True, False], "door_open": True, "door_pos": [10.0, 0.0]}
    lines = [{"episode": 0, "t": 0.1 * i, "prev": "GoAlone" if i < 2 else "Follow",
              "next": "GoAlone" if i < 1 else "Follow", "state": state} for i in range(4)]
    path = tmp_path / "demos.jsonl"
    path.write_text("".join(json.dumps(line) + "\n" for line in lines))
    return path


def test_check_scores_demonstrations(tmp_path: Path) -> None:
    """Demonstration files after the policy are scored (by idipsc.cli.check_demos) with check's options."""
    demos = _demo_file(tmp_path)
    door = str(ROOT / "examples" / "door.asp")
    result = run("check", door, str(demos))
    assert result.exit_code == 0, result.output
    summary, *report = result.stdout.splitlines()
    assert summary.endswith("door.asp: ok (domain socnav): 4 actions, 8 inputs, 4 params, 6 rules; "
                            "holes: 0 predicate, 0 parameter")
    assert any("satisfaction" in line for line in report)
    result = run("check", "--format", "json", door, str(demos))
    (entry,) = json.loads(result.stdout)["files"]  # one document: the check and the score of each policy
    assert entry["ok"] is True and "satisfaction" in entry["demos"] and entry["demos"]["files"] == [str(demos)]
    assert run("check", "--fail-under", "1.0", door, str(demos)).exit_code in (0, 4)
    assert run("check", str(DATA / "dims.asp"), str(demos)).exit_code == 1  # a bad policy is not scored
