"""`idipsc repair` end to end: outputs, the report, exit codes, and never clobbering the input."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner
from repair_helpers import label, random_states

from idipsc.cli import main
from idipsc.demos.jsonl import write_jsonl
from idipsc.pipeline import compile_file

DOOR = Path(__file__).resolve().parents[2] / "examples" / "door.asp"
DOOR_LINE = "    to Halt   when !door_open && norm(door_pos) < door_stop;\n"


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("repair")
    truth = compile_file(DOOR).policy
    assert truth is not None
    demos, keep = d / "demos.jsonl", d / "keep.jsonl"
    write_jsonl(demos, label(truth, random_states(800, 21), ["GoAlone", "Halt", "Follow", "Pass"]))
    write_jsonl(keep, label(truth, random_states(300, 22), ["GoAlone", "Halt", "Follow", "Pass"]))
    shutil.copy(DOOR, d / "door.asp")  # `use socnav;` is a stdlib module: the copy checks anywhere
    broken = d / "broken.asp"
    broken.write_text(DOOR.read_text().replace(DOOR_LINE, ""), encoding="utf-8")
    return {"demos": demos, "keep": keep, "broken": broken, "dir": d}


def _run(*args: str) -> tuple[int, str, str]:
    r = CliRunner().invoke(main, ["repair", *args], catch_exceptions=False)
    return r.exit_code, r.stdout, r.stderr


def test_repair_writes_a_checked_policy_and_reports(files: dict[str, Path]) -> None:
    out = files["dir"] / "out.asp"
    code, stdout, _ = _run(
        str(files["broken"]), str(files["demos"]), "-o", str(out), "--keep", str(files["keep"]), "--explain"
    )
    assert code == 0
    text = out.read_text()
    assert compile_file(out, text=text).ok
    assert "GoAlone → Halt: new → 1.000" in stdout
    assert "new_rule GoAlone → Halt" in stdout and "now right: #" in stdout
    assert "kept demonstrations:" in stdout
    assert "\n+    to Halt   when !door_open" in stdout  # the unified diff
    code2, stdout2, _ = _run(
        str(files["broken"]), str(files["demos"]), "-o", str(out), "--keep", str(files["keep"]), "--explain"
    )
    assert code2 == 0 and out.read_text() == text and stdout2 == stdout  # same bytes every run


def test_below_min_score_exits_4_and_writes_only_when_asked(files: dict[str, Path]) -> None:
    out = files["dir"] / "partial.asp"
    args = [str(files["broken"]), str(files["demos"]), "-o", str(out), "--params-only", "--min-score", "1"]
    code, _, err = _run(*args)
    assert code == 4 and not out.exists() and "nothing written" in err
    code, _, err = _run(*args, "--write-partial")
    assert code == 4 and out.exists() and "wrote the partial repair" in err
    assert compile_file(out, text=out.read_text()).ok


def test_the_input_is_replaced_only_on_success(files: dict[str, Path]) -> None:
    victim = files["dir"] / "inplace.asp"
    original = files["broken"].read_text()
    victim.write_text(original)
    code, _, _ = _run(
        str(victim),
        str(files["demos"]),
        "-o",
        str(victim),
        "--params-only",
        "--min-score",
        "1",
        "--write-partial",
    )
    assert code == 4 and victim.read_text() == original
    code, _, _ = _run(str(victim), str(files["demos"]), "-o", str(victim))
    assert code == 0 and victim.read_text() != original and "to Halt when" in victim.read_text()


def test_keep_holes_output_is_a_sketch(files: dict[str, Path]) -> None:
    out = files["dir"] / "sketch.asp"
    code, _, _ = _run(str(files["broken"]), str(files["demos"]), "-o", str(out), "--keep-holes")
    assert code == 0
    text = out.read_text()
    assert "    to Halt   when ??;\n" in text and "param go_alone_halt" not in text  # its `when` lined up
    assert compile_file(out, text=text).ok


def test_a_bad_program_is_a_diagnostic(files: dict[str, Path]) -> None:
    bad = files["dir"] / "bad.asp"
    bad.write_text("use socnav;\nfrom GoAlone { to Halt when norm(goal) < 1 s; }\n")
    code, _, err = _run(str(bad), str(files["demos"]), "-o", str(files["dir"] / "x.asp"))
    assert code == 1 and "dim-mismatch" in err and not (files["dir"] / "x.asp").exists()


def test_fmt_accepts_the_repaired_file(files: dict[str, Path]) -> None:
    out = files["dir"] / "fmt.asp"
    assert _run(str(files["broken"]), str(files["demos"]), "-o", str(out))[0] == 0
    before = compile_file(out).policy
    r = CliRunner().invoke(main, ["fmt", str(out)], catch_exceptions=False)
    assert r.exit_code == 0
    after = compile_file(out).policy
    assert before is not None and after is not None and before.rules == after.rules


def test_the_report_names_a_part_that_only_misfires_which_repair_leaves(files: dict[str, Path]) -> None:
    # `|| human_vel[0].x > 0.9 m/s` halts for fast walkers, which the demonstrations never do; the halt
    # line still scores above --min-score (stays dominate), so repair leaves it, and says so.
    text = DOOR.read_text().replace(DOOR_LINE, DOOR_LINE.replace(";\n", " || human_vel[0].x > 0.9 m/s;\n"))
    policy = files["dir"] / "fast.asp"
    policy.write_text(text, encoding="utf-8")
    out = files["dir"] / "fast_out.asp"
    code, stdout, _ = _run(str(policy), str(files["demos"]), "-o", str(out))
    assert code == 0 and out.read_text() == text
    assert "parts of `||` lines that do more harm than good" in stdout
    assert "line 10 (GoAlone → Halt), part 2 of 2: `human_vel[0].x > 0.9 m/s` alone fires wrongly 13×" in stdout


def test_origin_lets_repair_drop_what_an_earlier_repair_added(files: dict[str, Path]) -> None:
    # an earlier repair of door.asp left `robot_vel.x < 5.0 m/s` on the door line, true on every example
    earlier = files["dir"] / "earlier.asp"
    junk = "norm(door_pos) < door_stop && robot_vel.x < 5.0 m/s"
    earlier.write_text(DOOR.read_text().replace("!door_open && norm(door_pos) < door_stop", junk, 1), encoding="utf-8")
    kept, dropped = files["dir"] / "kept.asp", files["dir"] / "dropped.asp"
    code, _, _ = _run(str(earlier), str(files["demos"]), "-o", str(kept))
    assert code == 0 and "robot_vel.x < 5.0 m/s && !door_open;" in kept.read_text()
    origin = str(files["dir"] / "door.asp")
    code, stdout, _ = _run(str(earlier), str(files["demos"]), "-o", str(dropped), "--origin", origin)
    assert code == 0 and "simplify GoAlone → Halt" in stdout and "dropped `robot_vel.x < 5.0 m/s`" in stdout
    assert "robot_vel" not in dropped.read_text().split("from GoAlone {")[1].split(";")[0]


def test_an_unreadable_origin_names_the_option(files: dict[str, Path]) -> None:
    r = CliRunner().invoke(main, ["repair", str(files["broken"]), str(files["demos"]), "-o",
                                  str(files["dir"] / "x.asp"), "--origin", str(files["dir"])])
    assert r.exit_code == 2 and "--origin" in r.output
