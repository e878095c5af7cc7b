"""pips' own data: SRTR and predicate repair of the shipped nice/dipsl3 policy, beside BASELINE.md."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from repair_pips_data import PIPS, pips_examples

from idipsc.demos.window import window
from idipsc.pipeline import compile_file
from idipsc.pips_import import import_pips
from idipsc.pips_translate import ObstacleInput
from idipsc.synth.idips import Options, RepairResult, repair


@pytest.fixture(scope="module")
def dipsl3(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, str]:
    path = tmp_path_factory.mktemp("pips") / "dipsl3.asp"
    text = import_pips(PIPS / "experiments" / "nice" / "dipsl3", obstacles=ObstacleInput("human_states", 10))
    path.write_text(text, encoding="utf-8")
    return str(path), text


def _run(dipsl3: tuple[str, str], folder: str, *, windowed: bool = False, **kw: object) -> RepairResult:
    path, text = dipsl3
    policy = compile_file(path, text=text).policy
    assert policy is not None
    ex = pips_examples(PIPS / "experiments" / folder / "merged.json", policy.domain)
    if windowed:
        ex = window(ex, 3, rest=0.0)  # pips scores on examples within 3 steps of a switch only
    t0 = time.perf_counter()
    res = repair(path, text, ex, None, Options(**kw))  # type: ignore[arg-type]
    secs = time.perf_counter() - t0
    print(
        f"\n{folder}{' windowed' if windowed else ''} ({len(ex)} examples), {secs:.2f} s; "
        f"satisfaction {res.before.satisfaction:.3f} → {res.after.satisfaction:.3f} "
        f"(always stay {res.after.baseline_stay:.3f})"
    )
    for s in res.scores:
        print(f"  {s.source} → {s.target}: {s.before if s.before is None else round(s.before, 3)} → {s.after:.3f}")
    assert compile_file(path, text=res.text).ok
    return res


def test_srtr_on_nice_srtr(dipsl3: tuple[str, str]) -> None:
    # BASELINE.md: pips `srtr`, 0.17 s, windowed: Halt→Follow 0.909→1, GoAlone→Follow 0.857→1,
    # GoAlone→Halt 0.857→1; five transitions unchanged below 1.
    res = _run(dipsl3, "nice_srtr", params_only=True)
    assert res.reached and res.after.satisfaction > res.before.satisfaction
    assert {c.kind for c in res.changes} == {"params"}
    assert res.text.count("\nparam ") == dipsl3[1].count("\nparam ")  # SRTR adds nothing, only retunes


@pytest.mark.slow
def test_srtr_on_nice_srtr_windowed(dipsl3: tuple[str, str]) -> None:
    win = _run(dipsl3, "nice_srtr", windowed=True, params_only=True)
    fixed = {(s.source, s.target) for s in win.scores if s.before is not None and s.before < 1 and s.after == 1}
    assert {("GoAlone", "Follow"), ("GoAlone", "Halt")} <= fixed


def test_dipr_on_nice_dipr_keeps_every_original_predicate(dipsl3: tuple[str, str]) -> None:
    # BASELINE.md: pips `dipr`, 0.20 s, windowed: all six cross transitions repaired to 1.
    res = _run(dipsl3, "nice_dipr")
    assert res.reached and res.after.satisfaction > res.before.satisfaction
    path, text = dipsl3
    before = compile_file(path, text=text).policy
    after = compile_file(path, text=res.text).policy
    assert before is not None and after is not None and len(after.rules) >= len(before.rules)
    flat = " ".join(res.text.split())  # a long line is broken to fit in 100 columns
    for rule in before.rules:  # extensions wrap P, SRTR edits only `param` lines: every P is still there
        assert " ".join(text[rule.pred_span.start_pos : rule.pred_span.end_pos].split()) in flat


@pytest.mark.slow
def test_dipr_on_nice_dipr_windowed(dipsl3: tuple[str, str]) -> None:
    res = _run(dipsl3, "nice_dipr", windowed=True)
    assert res.reached
    extended = [c for c in res.changes if c.kind == "extend"]
    for c in extended:
        assert c.after > c.before


@pytest.mark.slow
def test_a_false_start_on_pips_data_terminates(dipsl3: tuple[str, str]) -> None:
    # pips' `dipr` ran for more than 600 s on a `false` starting predicate (BASELINE.md).
    path, text = dipsl3
    start = text.index("    to Halt when sfpl_lt(target")
    end = text.index(";\n", start) + 2
    broken = text[:start] + "    to Halt when false;\n" + text[end:]
    t0 = time.monotonic()
    res = _run((path, broken), "nice_dipr", windowed=True, timeout=60)
    assert time.monotonic() - t0 < 60 and not res.timed_out
    assert "to Halt when false;" not in res.text
    line = next(s for s in res.scores if (s.source, s.target) == ("GoAlone", "Halt"))
    assert line.before is not None and line.after > line.before


DEL_1_DOMAIN = """// the domain of del_1.json, as `idipsc synth del_1.json` declares it (it found no line worth adding)
domain pips;
action GO_ALONE, STOP, FOLLOW;
input goal_pose: vec[m];
input bot_theta: num[1];
input target_pose: vec[m];
input bot_pose: vec[m];
input closest_pose: vec[m];
input target_vel: vec[m/s];
input closest_vel: vec[m/s];
"""


def test_repair_on_del_2_adds_the_missing_lines(tmp_path: Path) -> None:
    # BASELINE.md: pips `dipr` on del_2.json with sketches from del_1.json ran > 600 s (stuck on STOP→STOP).
    path = tmp_path / "del.asp"
    policy = compile_file(path, text=DEL_1_DOMAIN).policy
    assert policy is not None
    ex = pips_examples(PIPS / "examples" / "del_2.json", policy.domain)
    t0 = time.monotonic()
    res = repair(str(path), DEL_1_DOMAIN, ex, None, Options(timeout=120))
    print(
        f"\ndel_2 repair: {time.monotonic() - t0:.2f} s, satisfaction {res.before.satisfaction:.3f} → "
        f"{res.after.satisfaction:.3f} (always stay {res.after.baseline_stay:.3f}), recall "
        f"{res.before.transition_recall:.3f} → {res.after.transition_recall:.3f}"
    )
    assert not res.timed_out and res.reached
    assert {(c.kind, c.source, c.target) for c in res.changes} == {
        ("new_rule", "GO_ALONE", "STOP"),
        ("new_rule", "STOP", "FOLLOW"),
        ("new_rule", "FOLLOW", "GO_ALONE"),
    }
    # The new lines switch up to three steps before the person did (leniency): better than staying put
    # once that is forgiven, and most demonstrated switches made.
    assert res.after.lenient_satisfaction > res.after.baseline_stay
    assert res.after.transition_recall >= 0.7
    assert res.text.startswith(DEL_1_DOMAIN)  # every original line in place; lines only appended
    assert "param go_alone_stop_" in res.text
