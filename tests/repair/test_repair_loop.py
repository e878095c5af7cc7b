"""The IDIPS loop on the door policy: minimal, byte-preserving repairs that check and re-format."""

from __future__ import annotations

import difflib
import time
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
    assert len(added) == 2 and added[0].startswith("param go_alone_halt_") and "to Halt when !door_open" in added[1]
    assert res.text.index("to Halt when") > res.text.index("to Follow when")  # appended, not reordered
    _checks(res)


def test_a_false_start_terminates_fast_and_is_replaced() -> None:
    broken = _door().replace(DOOR_LINE, "    to Halt   when false;\n")
    t0 = time.monotonic()
    res = _run(broken, min_score=0.99)
    assert time.monotonic() - t0 < 10
    assert res.reached and [c.kind for c in res.changes] == ["extend"]
    assert "to Halt   when false" not in res.text and "!door_open" in res.text
    _checks(res)


def test_the_both_case_keeps_the_original_predicate() -> None:
    p = "norm(door_pos) < door_stop && norm(door_pos) > 1.0 m"
    broken = _door().replace("!door_open && norm(door_pos) < door_stop", p)
    res = _run(broken, min_score=0.99)
    *tuned, extended = res.changes  # SRTR may retune door_stop first; the extension is on top of it
    assert all(c.kind == "params" for c in tuned) and extended.detail == "both: (P && ??) || ??"
    line = next(x for x in res.text.splitlines() if "to Halt" in x)
    assert line.startswith(f"    to Halt   when ({p} && ") and ") || " in line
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


def _episodes(demos: Examples) -> Examples:
    """The door demonstrations as ten episodes of consecutive examples."""
    episode = np.arange(len(demos), dtype=np.int64) // (len(demos) // 10)
    return Examples(demos.domain, demos.inputs, demos.prev, demos.next, episode, demos.t, demos.weight,
                    demos.source)


def _far_goals(demos: Examples, where: np.ndarray) -> Examples:
    """The demonstrator also halts wherever `where` puts the goal beyond 20 m (a `|| ??` to learn)."""
    goal = demos.inputs["goal"].copy()
    goal[where, 0] = np.random.default_rng(7).uniform(21.0, 25.0, int(where.sum()))
    go, halt = ACTIONS.index("GoAlone"), ACTIONS.index("Halt")
    nxt = np.where(where & (demos.prev == go), halt, demos.next)
    return Examples(demos.domain, {**demos.inputs, "goal": goal}, demos.prev, nxt, demos.episode, demos.t,
                    demos.weight, demos.source)


def _door_halts(demos: Examples) -> tuple[Examples, np.ndarray]:
    """A third of the states put the robot before a closed door, where the door line halts it."""
    rng = np.random.default_rng(8)
    near = rng.random(len(demos)) < 0.3
    door = demos.inputs["door_pos"].copy()
    door[near, 0] = rng.uniform(0.2, 1.4, int(near.sum()))
    inputs = {**demos.inputs, "door_pos": door, "door_open": demos.inputs["door_open"] & ~near}
    halt = ACTIONS.index("Halt")
    nxt = np.where(near & (demos.prev == ACTIONS.index("GoAlone")), halt, demos.next)
    out = Examples(demos.domain, inputs, demos.prev, nxt, demos.episode, demos.t, demos.weight, demos.source)
    return out, near & (demos.prev == ACTIONS.index("GoAlone"))


def _drives_on(demos: Examples, where: np.ndarray) -> Examples:
    """The demonstrator drives on at the closed door where `where` holds (the door line fires wrongly)."""
    nxt = np.where(where, ACTIONS.index("GoAlone"), demos.next)
    return Examples(demos.domain, demos.inputs, demos.prev, nxt, demos.episode, demos.t, demos.weight,
                    demos.source)


def _slips(demos: Examples, halts: np.ndarray) -> Examples:
    """Door halts the demonstrator skipped, each half of the episodes for its own accidental reason: the
    goal left of the lane in even episodes, the target left of the robot in odd ones."""
    even = demos.episode % 2 == 0
    why = np.where(even, demos.inputs["goal"][:, 1] > 0.5, demos.inputs["target"][:, 1] > 0.3)
    return _drives_on(demos, halts & why)


def test_a_veto_must_hold_on_the_episodes_it_was_not_fitted_to() -> None:
    """Skipped door halts that one reason explains in every episode (the robot faster than 1.2 m/s) are learned
    as `P && ??`; those that each half of the episodes explains differently are refused: synthesized on
    one half, the veto only vetoes the other half's right halts."""
    demos, halts = _door_halts(_episodes(_demos()))
    fast = halts & (np.random.default_rng(9).random(len(demos)) < 0.3)
    vel = demos.inputs["robot_vel"].copy()
    vel[fast, 0] = np.random.default_rng(10).uniform(1.3, 1.5, int(fast.sum()))
    speedy = Examples(demos.domain, {**demos.inputs, "robot_vel": vel}, demos.prev, demos.next, demos.episode,
                      demos.t, demos.weight, demos.source)
    res = repair(str(DOOR), _door(), _drives_on(speedy, fast), None, Options(min_score=0.999))
    gone, added = _changed_lines(_door(), res.text)
    assert [(c.kind, c.source, c.target) for c in res.changes] == [("extend", "GoAlone", "Halt")]
    assert gone == [DOOR_LINE.rstrip("\n")]
    assert any(a.startswith(DOOR_LINE.rstrip(";\n") + " && robot_vel.x < ") for a in added), added
    _checks(res)
    res = repair(str(DOOR), _door(), _slips(demos, halts), None, Options(min_score=0.999))
    assert DOOR_LINE in res.text, res.changes


def test_of_both_parts_only_the_one_that_holds_out_is_kept() -> None:
    """Every episode halts for a far goal (a `|| ??` to learn) and skips door halts for accidental reasons
    (a veto that does not hold out): the line gets the `|| ??` alone."""
    demos, halts = _door_halts(_episodes(_demos()))
    spread = np.random.default_rng(7).random(len(demos)) < 0.1
    quirky = _slips(_far_goals(demos, spread & ~halts), halts)
    res = repair(str(DOOR), _door(), quirky, None, Options(min_score=0.999))
    halt_line = next(line for line in res.text.splitlines() if line.startswith("    to Halt   when"))
    assert halt_line == DOOR_LINE.rstrip(";\n") + " || goal.x > go_alone_halt_goal;", res.changes
    _checks(res)
