"""`idipsc check POLICY DEMOS`: the report, its JSON form, the exit codes, and pips files end to end."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from analysis_support import ROWS, TOY, build_examples, policy_from_text
from click.testing import CliRunner

from idipsc.cli import main
from idipsc.demos.load import save_demos

PIPS = Path(__file__).resolve().parents[1] / "data" / "pips"  # bundled, see its README


@pytest.fixture
def toy_files(tmp_path: Path) -> tuple[Path, Path]:
    policy = tmp_path / "toy.asp"
    policy.write_text(TOY)
    domain = policy_from_text(TOY).domain
    ex = build_examples(domain, [{"x": x, "ok": ok} for _, _, x, ok in ROWS], [r[0] for r in ROWS],
                        [r[1] for r in ROWS])
    demos = tmp_path / "toy.jsonl"
    save_demos(demos, ex)
    return policy, demos


def run(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(main, ["check", *args])
    return result.exit_code, result.stdout, result.stderr


def test_text_report(toy_files: tuple[Path, Path]) -> None:
    policy, demos = toy_files
    code, out, _ = run(str(policy), str(demos))
    assert code == 0, out
    rows = [line for line in out.splitlines() if " when " in line]
    assert len(rows) == 3
    first = rows[0].split()
    # faulty mark, from, to, line, the source line, then pos neg FP FN score
    assert first[:4] == ["*", "A", "B", "6"] and "to B when x > 1 m;" in rows[0]
    assert first[-6:] == ["2", "4", "1", "1", "0.667", "faulty"]
    assert "satisfaction 0.5000" in out
    assert "unexplained: 2 examples (switches no line can make: B → C ×1, C → A ×1)" in out


def test_json_report(toy_files: tuple[Path, Path]) -> None:
    policy, demos = toy_files
    code, out, _ = run(str(policy), str(demos), "--format", "json", "--min-score", "0.6")
    assert code == 0
    doc = json.loads(out)
    assert doc["ok"] is True
    (entry,) = doc["files"]
    report = entry["demos"]
    assert report["files"] == [str(demos)]
    assert report["satisfaction"] == 0.5 and report["examples"] == 12 and report["unexplained"] == 2
    assert [t["faulty"] for t in report["transitions"]] == [False, True, False]
    assert report["transitions"][1] == {"from": "A", "to": "C", "line": 7, "positives": 1, "negatives": 3,
                                        "false_positives": 2, "false_negatives": 0, "score": 0.5,
                                        "faulty": True}
    for key in ("baseline_stay", "transition_recall", "transition_precision", "closed_loop"):
        assert 0.0 <= report[key] <= 1.0


def test_fail_under_is_exit_4(toy_files: tuple[Path, Path]) -> None:
    policy, demos = toy_files
    assert run(str(policy), str(demos), "--fail-under", "0.6")[0] == 4
    assert run(str(policy), str(demos), "--fail-under", "0.5")[0] == 0


def test_holes_cannot_be_scored(toy_files: tuple[Path, Path]) -> None:
    policy, demos = toy_files
    policy.write_text(TOY.replace("x > 1 m", "??"))
    code, _, err = run(str(policy), str(demos))
    assert code == 1 and "has-holes" in err and "Traceback" not in err


def test_unreadable_demos_are_exit_3(toy_files: tuple[Path, Path], tmp_path: Path) -> None:
    policy, _ = toy_files
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"prev": "A", "next": "Q", "state": {"x": 1.0, "ok": true}}\n')
    code, _, err = run(str(policy), str(bad))
    assert code == 3 and "Traceback" not in err


@pytest.mark.skipif(not PIPS.is_dir(), reason="the pips data is not shipped here")
def test_imported_pips_policy_scored_on_a_pips_file(tmp_path: Path) -> None:
    """import-pips, then check on the pips file itself: the inputs are the pips variable names."""
    folder = tmp_path / "halt"
    folder.mkdir()
    norm = {"node": "UnOp", "op": "Norm", "input": {"node": "Var", "name": "front_p", "type": 3,
                                                    "dim": [1, 0, 0]}}
    pred = {"node": "BinOp", "op": "Lt", "left": {"node": "Feature", "name": "fX1", "value": norm},
            "right": {"node": "Param", "name": "pX1", "value": {"node": "Num", "value": 1.0}}}
    (folder / "GoAlone_Halt.json").write_text(json.dumps(pred))
    out = tmp_path / "halt.asp"
    # the file names only GoAlone and Halt; the demonstrations also Follow
    args = ["import-pips", str(folder), "-o", str(out), "--semantics", "fixed",
            "--actions", "GoAlone,Halt,Follow"]
    assert CliRunner().invoke(main, args).exit_code == 0
    code, stdout, err = run(str(out), str(PIPS / "experiments/nice_srtr/merged.json"), "--format", "json")
    assert code == 0, err
    report = json.loads(stdout)["files"][0]["demos"]
    assert report["examples"] == 492
    [line] = report["transitions"]
    assert (line["from"], line["to"]) == ("GoAlone", "Halt")
    assert line["positives"] == 2  # GoAlone → Halt is demonstrated twice in nice_srtr


def test_the_report_points_at_a_part_that_does_more_harm_than_good(tmp_path: Path) -> None:
    text = """domain d; action A, B; input x: num[m]; input y: num[m];
from A {
    to B when x > 1 m || y > 1 m;
}
"""
    policy = tmp_path / "two.asp"
    policy.write_text(text)
    states = [{"x": 0.0, "y": 2.0}] * 4 + [{"x": 0.0, "y": 0.0}] * 196 + [{"x": 2.0, "y": 0.0}] * 10
    ex = build_examples(policy_from_text(text).domain, states, ["A"] * 210, ["A"] * 200 + ["B"] * 10,
                        episode=list(range(210)))
    demos = tmp_path / "two.jsonl"
    save_demos(demos, ex)
    code, out, _ = run(str(policy), str(demos))
    assert code == 0, out
    assert "parts of `||` lines that do more harm than good" in out
    assert "  line 3 (A → B), part 2 of 2: `y > 1 m` alone fires wrongly 4×, rightly 0×" in out
    assert "part 1 of 2" not in out
    code, out, _ = run(str(policy), str(demos), "--format", "json")
    report = json.loads(out)["files"][0]["demos"]
    assert report["parts"] == [
        {"line": 3, "part": 0, "parts": 2, "alone_right": 10, "alone_wrong": 0, "harmful": False},
        {"line": 3, "part": 1, "parts": 2, "alone_right": 0, "alone_wrong": 4, "harmful": True},
    ]
