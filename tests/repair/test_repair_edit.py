"""Text edits: every byte outside the edited spans stays as it was, and the result still checks."""

from __future__ import annotations

from pathlib import Path

import pytest

from idipsc.pipeline import compile_file
from idipsc.synth import edit

DOOR = Path(__file__).resolve().parents[2] / "examples" / "door.asp"
UNITS = """// units as written are kept
use socnav;
param d: m = 30 cm;      // centimetres
param c: m/s = -0.5 m/s; /* negative */

from GoAlone {
    to Halt when norm(door_pos) < d;
}
from Follow, Pass {
    to GoAlone when robot_vel.x > c;
}
"""


def _comp(text: str, path: str = "u.asp"):  # type: ignore[no-untyped-def]
    comp = compile_file(path, text=text)
    assert comp.ok, comp.diagnostics
    return comp


def test_replacing_a_predicate_touches_only_its_span() -> None:
    text = DOOR.read_text()
    comp = _comp(text, str(DOOR))
    rule = comp.policy.rules[3]  # Halt → GoAlone
    e = edit.replace_predicate(rule, "door_open", str(DOOR))
    out = edit.apply(text, [e])
    assert out[: e.start] == text[: e.start] and out[e.start + len("door_open") :] == text[e.end :]
    new = _comp(out, str(DOOR))
    assert [r.target for r in new.policy.rules] == [r.target for r in comp.policy.rules]
    diff = edit.unified_diff(text, out, "door.asp")
    assert diff.count("\n-    to GoAlone") == 1 and diff.count("\n+    to GoAlone when door_open;") == 1


def test_param_defaults_keep_their_written_unit_and_sign_form() -> None:
    comp = _comp(UNITS)
    out = edit.apply(UNITS, [edit.param_default(comp, "d", "25"), edit.param_default(comp, "c", "0.2")])
    assert "param d: m = 25 cm;      // centimetres\n" in out
    assert "param c: m/s = 0.2 m/s;  /* negative */\n" in out  # the comment keeps its column
    assert edit.literal_unit(comp, "d") == "cm"
    new = _comp(out)
    assert new.policy.default_params() == {"d": 0.25, "c": 0.2}
    assert out.replace("25 cm", "30 cm").replace("0.2 m/s;  ", "-0.5 m/s; ") == UNITS


def test_new_params_go_after_the_last_param() -> None:
    comp = _comp(UNITS)
    out = edit.apply(UNITS, [edit.new_params(comp, UNITS, ["param e: m = 1.0 m;"])])
    lines = out.splitlines()
    assert lines[4] == "param e: m = 1.0 m;" and lines[3].startswith("param c")
    assert _comp(out).policy.param("e") is not None


def test_new_rule_in_a_single_source_block_and_a_new_block_for_a_shared_one() -> None:
    comp = _comp(UNITS)
    pol = comp.policy
    one = edit.new_rule(comp, UNITS, pol, "GoAlone", "Follow", "door_open")
    shared = edit.new_rule(comp, UNITS, pol, "Pass", "Halt", "!door_open")
    out = edit.apply(UNITS, [one, shared])
    assert "    to Halt when norm(door_pos) < d;\n    to Follow when door_open;\n}" in out
    assert out.endswith("\nfrom Pass {\n    to Halt when !door_open;\n}\n")
    new = _comp(out)
    assert [(r.source, r.target) for r in new.policy.rules] == [
        ("GoAlone", "Halt"),
        ("GoAlone", "Follow"),
        ("Follow", "GoAlone"),
        ("Pass", "GoAlone"),
        ("Pass", "Halt"),
    ]


def test_overlapping_edits_are_refused() -> None:
    with pytest.raises(edit.EditError):
        edit.apply("abcdef", [edit.Edit(0, 3, "x"), edit.Edit(2, 4, "y")])
    assert edit.apply("abc", []) == "abc"
    assert edit.unified_diff("abc\n", "abc\n", "x") == ""


def test_an_extended_line_leaves_room_for_its_trailing_comment() -> None:
    """A held-out everyday repair (series 219) extended `to Halt when leader() && gap() < too_close;   //
    too close behind: let the gap open` and printed a 130-column last line: the comment stays, and the
    condition is broken so that the line with it fits in 100 columns."""
    from idipsc.synth.idips import _fitted, _rest_of_line

    line = "    to Halt    when leader() && gap() < too_close;   // too close behind: let the gap open\n"
    start = line.index("leader")
    end = line.index(";")
    pred = ("(leader() && gap() < too_close && human_pos[0].x < follow_halt_human0_x)"
            " || dot(human_pos[0], goal - door_pos) < follow_halt_human0_goal_door_dot")
    tail = _rest_of_line(line, end)
    assert tail == len(";   // too close behind: let the gap open")
    out = line[:start] + _fitted(pred, start, tail) + line[end:]
    assert max(len(x) for x in out.splitlines()) <= 100, out
    assert out.rstrip().endswith("_dot;   // too close behind: let the gap open")


def test_a_new_line_in_an_aligned_block_lines_up_its_when() -> None:
    """`idipsc fmt` lines up every `when` of a block: a line repair adds to such a block does too, so a
    formatted file stays formatted (and the lines already there stay as they are)."""
    from idipsc.printer import format_text

    text = format_text("use socnav;\nparam d: m = 1 m;\nfrom GoAlone {\n    to Halt when norm(door_pos) < d;\n"
                       "    to Follow when door_open;\n}\n")
    assert "    to Halt   when norm(door_pos) < d;" in text
    comp = _comp(text)
    out = edit.apply(text, [edit.new_rule(comp, text, comp.policy, "GoAlone", "Pass", "!door_open")])
    assert "    to Pass   when !door_open;" in out and format_text(out) == out
    assert out.startswith(text.rsplit("}", 1)[0])  # every line before it byte for byte
