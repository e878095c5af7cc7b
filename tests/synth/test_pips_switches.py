"""Learning from the paper's own recordings (tests/data/pips): switches, not stays, and why del_* stay put.

The `del_*` files are four recordings of one demonstrator (GO_ALONE → STOP behind a walker, STOP → FOLLOW,
FOLLOW → GO_ALONE, GO_ALONE → STOP at the goal). Learned from three and scored on the fourth with the
switch objective, no line that survives the leave-one-file-out check fires on the file left out, so the
policy stays and makes no wrong switch; `test_the_demonstrator_switches_long_after_the_situation_arises`
is the reason the figures hold.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from idipsc.analysis import vector
from idipsc.analysis.localize import localize
from idipsc.cli import main
from idipsc.demos.examples import Examples, concat
from idipsc.demos.pips import read_pips
from idipsc.pipeline import compile_file
from idipsc.printer import format_text
from idipsc.synth import ldips
from idipsc.synth.enumerate import build_features, robot_frame, slot_guards
from idipsc.synth.render import render

PIPS = Path(__file__).resolve().parents[1] / "data" / "pips"  # bundled, see its README
DELS = [PIPS / "examples" / f"del_{i}.json" for i in range(1, 5)]
WINDOW = 3

# Per held-out file: always stay (= satisfaction, nothing switches), demonstrated switches.
FIGURES = {1: (0.9915, 4), 2: (0.9924, 4), 3: (0.9926, 4), 4: (0.9897, 4)}


def _learn(train: list[Examples]) -> tuple[str, list[ldips.RuleReport]]:
    """As `idipsc synth FILES...` learns: robot frame, slot guards, switch objective, one fold per file."""
    ex = concat(train)
    groups = np.concatenate([np.full(len(x), k, dtype=np.int64) for k, x in enumerate(train)])
    frame = robot_frame(ex)
    fs = build_features(ex, depth=2, frame=frame, guards=slot_guards(ex, frame))
    rules, reports, timed_out = ldips.synthesize_policy(ex, fs, ldips.Options(objective="switches"), groups)
    assert not timed_out
    return ldips.policy_text(ex.domain, rules, "// test\n"), reports


@pytest.mark.parametrize("held", [1, 2, 3, 4])
def test_leave_one_file_out_on_the_del_recordings(held: int) -> None:
    dels = [read_pips(p) for p in DELS]
    text, reports = _learn([d for i, d in enumerate(dels, 1) if i != held])
    comp = compile_file("del.asp", text=text)
    assert comp.ok and comp.policy is not None
    loc = localize(comp.policy, dels[held - 1], tolerance=WINDOW)
    sw = loc.switches
    print(f"\ndel_{held} held out: satisfaction {loc.satisfaction:.4f} (always stay {loc.baseline_stay:.4f}), "
          f"switches caught {sw.caught}/{sw.demonstrated}, predicted right {sw.right}/{sw.predicted}")
    for r in reports:
        print(f"  {r.source} -> {r.target}: fitted {r.fitted}, held out {r.held_out}: {r.text}")
    stay, demonstrated = FIGURES[held]
    assert round(loc.baseline_stay, 4) == stay and loc.satisfaction == loc.baseline_stay
    assert (sw.demonstrated, sw.caught, sw.predicted, sw.right) == (demonstrated, 0, 0, 0)
    # every line was tried; one is kept only if it gained on the training files it was not fitted to, and
    # none that is kept fires on the held-out file (a STOP → FOLLOW line is never reached without a STOP)
    assert {(r.source, r.target) for r in reports} == {("GO_ALONE", "STOP"), ("STOP", "FOLLOW"),
                                                       ("FOLLOW", "GO_ALONE")}
    for r in reports:
        assert r.held_out is not None and (r.held_out.gain > 0 or not r.kept)


def _relative(ex: Examples, name: str) -> np.ndarray:
    return np.asarray(ex.inputs[name] - ex.inputs["bot_pose"], dtype=np.float64)


@pytest.mark.parametrize("path", DELS, ids=lambda p: p.stem)
def test_the_demonstrator_switches_long_after_the_situation_arises(path: Path) -> None:
    """What no predicate on the current state can time within ±3 steps: the demonstrator stops 12 or more
    steps after the robot reached its goal, and 14 or more after the nearest walker came within 2.4 m (the
    farthest it ever stopped behind one). A condition on what the robot sees holds from then on, so it
    switches early (a wrong switch and a missed one), or it is timed to one file's delay."""
    ex = read_pips(path)
    actions = ex.domain.actions
    go, stop = actions.index("GO_ALONE"), actions.index("STOP")
    switches = np.flatnonzero((ex.prev == go) & (ex.next == stop))
    first_stop, goal_stop = int(switches[0]), int(switches[-1])
    at_goal = np.hypot(*_relative(ex, "goal_pose").T) < 0.2
    near = np.hypot(*_relative(ex, "closest_pose").T) < 2.4
    goal_lag = goal_stop - int(np.flatnonzero(at_goal)[0])
    walker_lag = first_stop - int(np.flatnonzero(near[:first_stop + 1])[0])
    assert goal_lag >= 12 > WINDOW and walker_lag >= 14 > WINDOW


def test_world_frame_features_read_everything_from_the_robot() -> None:
    ex = read_pips(DELS[0])
    frame = robot_frame(ex)
    assert frame is not None and (frame.position, frame.heading) == ("bot_pose", "bot_theta")
    fs = build_features(ex, depth=2, frame=frame)
    for e, values in zip(fs.exprs, fs.values, strict=True):
        text = render(e)
        # the robot's own pose only as what other things are measured from
        assert "bot_pose" not in re.sub(r"\w+ - bot_pose", "", text), text
        assert "bot_theta" not in re.sub(r"(cos|sin)\(bot_theta\)|bot_theta \* 1\.0 rad", "", text), text
        assert not re.search(r"(pose|vel)\)?\.[xy]\b", text), text  # no world-frame component
        assert np.array_equal(values, vector.eval_expr(e, ex), equal_nan=True), text


def test_empty_sensor_slots_are_never_thresholded(tmp_path: Path) -> None:
    """nice_dipr read with its own domain stores an absent walker at ~14 km: its features are undefined
    there, and every learned atom on a slot is written behind `norm(slot) < 1000.0 m`."""
    data = PIPS / "experiments" / "nice_dipr" / "merged.json"
    ex = read_pips(data)
    guards = slot_guards(ex)
    assert {render(g.expr) for g in guards} == {f"norm({s}) < 1000.0 m" for s in ("fLeft_p", "fRight_p", "front_p")}
    fs = build_features(ex, depth=1, guards=guards)
    empty = ~next(g for g in guards if render(g.expr).startswith("norm(front_p)")).values
    for k, e in enumerate(fs.exprs):
        if "front_" in render(e):
            assert np.isnan(fs.values[k][empty]).all(), render(e)
    out = tmp_path / "nice.asp"
    result = CliRunner().invoke(main, ["synth", str(data), "-o", str(out)])
    assert result.exit_code == 0, result.output
    text = out.read_text()
    assert max(map(len, text.splitlines())) <= 100 and format_text(text) == text  # readable, fmt-clean
    # each `to` line whole (a long condition is broken over lines, as `idipsc fmt` breaks it)
    for line in (" ".join(x.split()) for x in out.read_text().split(";") if " when " in x):
        for slot in re.findall(r"\b(front|fLeft|fRight)_[pv]\b", line):
            assert f"norm({slot}_p) < 1000.0 m &&" in line, line
    loc = localize(compile_file(out).policy, ex)  # type: ignore[arg-type]
    assert loc.satisfaction > loc.baseline_stay and loc.switches.right == loc.switches.predicted


def test_thresholds_sit_mid_gap_with_their_margin() -> None:
    """toy.json: GO → STOP at `distance_to_human < θ`, θ in the middle of the gap between the farthest
    stop and the nearest go it decides, and the margin the report gives is half that gap."""
    ex = read_pips(PIPS / "examples" / "toy.json")
    fs = build_features(ex, depth=1)
    rules, reports, _ = ldips.synthesize_policy(ex, fs, ldips.Options(objective="switches"))
    (rule,) = [r for s, t, r in rules if (s, t) == ("GO", "STOP")]
    (param,) = rule.params
    theta = float(param.default or 0.0)
    d = ex.inputs["distance_to_human"]
    go = ex.prev == ex.domain.actions.index("GO")
    stop_now = go & (ex.next != ex.prev)
    lo, hi = float(d[stop_now].max()), float(d[go & ~stop_now & (d > theta)].min())
    assert lo < theta < hi and not np.isin(theta, d)
    assert abs(theta - (lo + hi) / 2) <= 0.05 * (hi - lo)
    (report,) = [r for r in reports if (r.source, r.target) == ("GO", "STOP")]
    assert report.margins == ((param.name, pytest.approx(min(theta - lo, hi - theta))),)


def test_the_command_line_split(tmp_path: Path) -> None:
    """The README row: `idipsc synth del_1.json del_2.json del_3.json -o del.asp`, then `idipsc check del.asp
    del_4.json`."""
    runner, out = CliRunner(), str(tmp_path / "del.asp")
    result = runner.invoke(main, ["synth", *map(str, DELS[:3]), "-o", out])
    assert result.exit_code == 0, result.output
    assert "choices checked: leave-one-file-out over 3 files" in result.stderr
    result = runner.invoke(main, ["check", "--format", "json", out, str(DELS[3])])
    demos = json.loads(result.stdout)["files"][0]["demos"]
    assert demos["satisfaction"] == demos["baseline_stay"] and round(demos["baseline_stay"], 4) == 0.9897
    sw = demos["switches"]
    assert (sw["window"], sw["demonstrated"], sw["caught"], sw["predicted"], sw["right"]) == (3, 4, 0, 0, 0)
