"""The IDIPS loop on the door policy: minimal, byte-preserving repairs that check and re-format."""

from __future__ import annotations

import difflib
from functools import cache
from pathlib import Path

import numpy as np
from repair_helpers import label, random_states

from idipsc.demos.examples import Examples
from idipsc.parse import parse_module
from idipsc.pipeline import compile_file
from idipsc.printer import format_text
from idipsc.synth.idips import Options, RepairResult, repair

DOOR = Path(__file__).resolve().parents[2] / "examples" / "door.asp"
DOOR_LINE = "    to Halt   when !door_open && norm(door_pos) < door_stop;\n"
ACTIONS = ["GoAlone", "Halt", "Follow", "Pass"]


@cache
def _demos(seed: int = 11, n: int = 1500) -> Examples:
    truth = compile_file(DOOR).policy
    assert truth is not None
    return label(truth, random_states(n, seed), ACTIONS)


def _door() -> str:
    return DOOR.read_text(encoding="utf-8")


def _run(text: str, **kw: object) -> RepairResult:
    keep = kw.pop("keep", None)
    return repair(str(DOOR), text, _demos(), keep, Options(**kw))  # type: ignore[arg-type]


def _checks(res: RepairResult) -> None:
    """The output type-checks, keeps every comment, and round-trips through the formatter."""
    comp = compile_file(DOOR, text=res.text)
    assert comp.ok, comp.diagnostics
    for c in parse_module(res.original, str(DOOR)).comments:
        assert c.text in res.text
    formatted = format_text(res.text, str(DOOR))
    assert compile_file(DOOR, text=formatted).ok
    assert parse_module(formatted, str(DOOR)) == parse_module(res.text, str(DOOR))
    assert format_text(formatted, str(DOOR)) == formatted


def _changed_lines(a: str, b: str) -> tuple[list[str], list[str]]:
    """The lines of `a` removed and of `b` added (all others are byte-identical and in place)."""
    la, lb = a.splitlines(keepends=True), b.splitlines(keepends=True)
    gone: list[str] = []
    added: list[str] = []
    for tag, i1, i2, j1, j2 in difflib.SequenceMatcher(a=la, b=lb, autojunk=False).get_opcodes():
        if tag != "equal":
            gone += [x.rstrip("\n") for x in la[i1:i2]]
            added += [x.rstrip("\n") for x in lb[j1:j2]]
    return gone, added


def test_a_missing_condition_gets_exactly_one_extension_with_p_kept() -> None:
    broken = _door().replace(
        "to GoAlone when door_open && norm(human_pos[0]) > near;",
        "to GoAlone when norm(human_pos[0]) > near;",
    )
    res = _run(broken)
    assert res.reached
    assert [(c.kind, c.source, c.target) for c in res.changes] == [("extend", "Halt", "GoAlone")]
    gone, added = _changed_lines(broken, res.text)
    assert gone == ["    to GoAlone when norm(human_pos[0]) > near;"]
    assert added == ["    to GoAlone when norm(human_pos[0]) > near && door_open;"]
    assert res.changes[0].after == 1.0 and res.changes[0].newly_satisfied
    _checks(res)


def test_a_missing_line_is_added_after_the_sources_last_line() -> None:
    broken = _door().replace(DOOR_LINE, "")
    res = _run(broken)
    assert res.reached
    assert [(c.kind, c.source, c.target) for c in res.changes] == [("new_rule", "GoAlone", "Halt")]
    gone, added = _changed_lines(broken, res.text)
    assert gone == []
    # the new line lines up its `when` with the block's, as `idipsc fmt` does
    assert len(added) == 2 and added[0].startswith("param go_alone_halt_") and "to Halt   when !door_open" in added[1]
    assert res.text.index("to Halt   when") > res.text.index("to Follow when")  # appended, not reordered
    _checks(res)


def test_a_false_start_terminates_fast_and_is_replaced() -> None:
    broken = _door().replace(DOOR_LINE, "    to Halt   when false;\n")
    res = _run(broken, min_score=0.99)
    assert res.reached and [c.kind for c in res.changes] == ["extend"]
    assert "to Halt   when false" not in res.text and "!door_open" in res.text
    _checks(res)


def test_the_both_case_keeps_the_original_predicate() -> None:
    p = "norm(door_pos) < door_stop && norm(door_pos) > 1.0 m"
    broken = _door().replace("!door_open && norm(door_pos) < door_stop", p, 1)  # the line, not a property
    res = _run(broken, min_score=0.99)
    *tuned, extended = res.changes  # SRTR may retune door_stop first; the extension is on top of it
    assert all(c.kind == "params" for c in tuned) and extended.detail == "both: (P && ??) || ??"
    start = res.text.index("    to Halt   when ")
    rule = " ".join(res.text[start : res.text.index(";", start)].split())  # the line, broken or not
    assert rule.startswith(f"to Halt when ({p} && ") and ") || " in rule
    assert all(len(x) <= 100 for x in res.text.splitlines())
    assert extended.after > res.changes[0].before
    _checks(res)


def test_params_only_fixes_one_wrong_threshold_with_the_minimal_change() -> None:
    broken = _door().replace("param door_stop: m = 1.5 m;", "param door_stop: m = 3.0 m;")
    res = _run(broken, params_only=True)
    assert res.reached and [c.kind for c in res.changes] == ["params"]
    gone, added = _changed_lines(broken, res.text)
    assert gone == ["param door_stop: m = 3.0 m;"] and len(added) == 1
    value = compile_file(DOOR, text=res.text).policy.param("door_stop").default  # type: ignore[union-attr]
    d = np.linalg.norm(_demos().inputs["door_pos"], axis=1)
    assert d[d < 1.5].max() < value < d[d > 1.5].min()  # mid-way between the examples around 1.5 m
    _checks(res)


def test_keep_holes_writes_the_sketch() -> None:
    broken = _door().replace(
        "to GoAlone when door_open && norm(human_pos[0]) > near;",
        "to GoAlone when norm(human_pos[0]) > near;",
    )
    res = _run(broken, keep_holes=True)
    assert "    to GoAlone when norm(human_pos[0]) > near && ??;" in res.text
    comp = compile_file(DOOR, text=res.text)
    assert comp.ok and comp.lowered is not None and comp.lowered.pred_holes == 1


def test_kept_demonstrations_do_not_lose_satisfaction() -> None:
    broken = _door().replace(DOOR_LINE, "")
    truth = compile_file(DOOR).policy
    assert truth is not None
    keep = label(truth, random_states(600, 99), ACTIONS)
    res = _run(broken, keep=keep)
    assert res.keep_before is not None and res.keep_after is not None
    assert res.keep_after >= res.keep_before


def test_an_untouched_policy_comes_back_byte_identical() -> None:
    res = _run(_door())
    assert res.text == _door() and res.diff == "" and res.changes == () and res.reached


def test_same_bytes_every_run() -> None:
    broken = _door().replace(DOOR_LINE, "").replace("param near:    m   = 2.0 m;", "param near:    m   = 2.6 m;")
    a, b = _run(broken), _run(broken)
    assert a.text == b.text and a.diff == b.diff


def test_jobs_do_not_change_the_output() -> None:
    broken = _door().replace(DOOR_LINE, "")
    assert _run(broken, jobs=1).text == _run(broken, jobs=2).text


def test_a_tiny_budget_returns_the_best_so_far_and_says_so() -> None:
    broken = _door().replace(DOOR_LINE, "")
    res = _run(broken, timeout=1e-6)
    assert res.timed_out and not res.reached and res.text == broken
    assert any("out of time" in n for n in res.notes)


def test_an_extension_must_earn_its_atoms_against_srtr_alone() -> None:
    """A wrong threshold on noisy labels: SRTR alone gets the line nearly right, and an extension that fits
    a few more of the flipped labels does not buy enough agreement per atom to be preferred to it."""
    demos = _demos()
    halt, go = ACTIONS.index("Halt"), ACTIONS.index("GoAlone")
    stays = np.flatnonzero((demos.prev == go) & (demos.next == go))
    flipped = demos.next.copy()
    flipped[np.random.default_rng(5).choice(stays, size=12, replace=False)] = halt  # slips of the demonstrator
    noisy = Examples(demos.domain, demos.inputs, demos.prev, flipped, demos.episode, demos.t, demos.weight,
                     demos.source)
    broken = _door().replace("param door_stop: m = 1.5 m;", "param door_stop: m = 3.0 m;")
    res = repair(str(DOOR), broken, noisy, None, Options(min_score=0.999))
    assert [(c.kind, c.source, c.target) for c in res.changes] == [("params", "GoAlone", "Halt")]
    gone, added = _changed_lines(broken, res.text)
    assert gone == ["param door_stop: m = 3.0 m;"] and len(added) == 1
    _checks(res)



JUNK = "norm(door_pos) < door_stop && robot_vel.x < fast"  # the second atom holds on every example


def _with_junk() -> str:
    """door.asp as an earlier repair might have left it: an atom and a param on the door line."""
    text = _door().replace("!door_open && norm(door_pos) < door_stop", JUNK, 1)
    return text.replace("param door_stop: m = 1.5 m;\n", "param door_stop: m = 1.5 m;\nparam fast: m/s = 5.0 m/s;\n", 1)


def test_an_atom_an_earlier_repair_added_goes_when_it_no_longer_pays() -> None:
    # door.asp is where the repairs started; an earlier one left `robot_vel.x < fast`, which decides
    # nothing these demonstrations show: once the line is extended again, it goes, and its param with it
    res = _run(_with_junk(), origin=_door())
    assert [(c.kind, c.detail) for c in res.changes] == [
        ("extend", "false_positives: P && ??"),
        ("simplify", "dropped `robot_vel.x < fast`, param fast"),
    ]
    assert "    to Halt   when norm(door_pos) < door_stop && !door_open;\n" in res.text
    assert "fast" not in res.text
    _checks(res)


def test_what_the_repairs_started_from_is_kept() -> None:
    res = _run(_with_junk())  # the input is the origin: every atom of it stays, as every extension keeps P
    assert [c.kind for c in res.changes] == ["extend"]
    assert f"{JUNK} && !door_open;" in res.text
