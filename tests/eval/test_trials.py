"""Seeded trials for several policies: the table, the JSON, parallel runs, the social baseline."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from idipsc.eval import trials as tr
from idipsc.eval.report import dump_json
from idipsc.eval.social import run_social
from idipsc.pipeline import load_policy
from idipsc.sim.runner import run_trial
from idipsc.sim.scenarios import HumanSpec, staged, trial_scenario

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
# Three trials spread over the configurations (stride 7).
SMALL = tr.Plan(kind="hallway", seed=11, trials=3, stride=7)


def test_parse_entry() -> None:
    assert tr.parse_entry("Nice-I=out/nice.asp") == tr.Entry("Nice-I", "out/nice.asp")
    assert tr.parse_entry("examples/door.asp") == tr.Entry("door", "examples/door.asp")
    assert tr.parse_entry("goalone") == tr.Entry("goalone", "goalone")


def test_plan_stride_meets_every_human_count() -> None:
    plan = tr.Plan(trials=16, stride=7)
    counts = {trial_scenario("hallway", 0, k).humans.__len__() for k in plan.trial_ids()}
    assert counts == {1, 5, 8, 10, 15}


@pytest.fixture(scope="module")
def small() -> tr.Evaluation:
    entries = [tr.Entry("GoAlone", "goalone"), tr.Entry("Social", "social"),
               tr.Entry("Door", str(EXAMPLES / "door.asp"))]
    return tr.evaluate(entries, SMALL)


def test_table_shape(small: tr.Evaluation) -> None:
    rows = tr.table(small)
    assert rows[0] == ["policy", "trials", "success %", "collision %", "force", "blame", "time to goal (s)"]
    assert [r[0] for r in rows[1:]] == ["GoAlone", "Social", "Door"]
    assert all(len(r) == len(rows[0]) and r[1] == "3" for r in rows[1:])
    md = tr.markdown(rows)
    assert md.count("\n") == 1 + len(rows)


def test_every_policy_meets_the_same_trials(small: tr.Evaluation) -> None:
    keys = {name: [(r.trial, r.humans, r.start_lane, r.goal_lane) for r in res]
            for name, res in small.results.items()}
    assert keys["GoAlone"] == keys["Social"] == keys["Door"]
    assert [k[0] for k in keys["GoAlone"]] == [0, 7, 14]


def test_json_is_complete_and_loadable(small: tr.Evaluation, tmp_path: Path) -> None:
    path = tmp_path / "r.json"
    dump_json(path, small.to_json())
    data = json.loads(path.read_text())
    assert data["plan"]["trials"] == 3
    assert [p["name"] for p in data["policies"]] == ["GoAlone", "Social", "Door"]
    first = data["policies"][0]
    assert set(first["summary"]) == {"success", "collision", "force", "blame", "time_to_goal", "min_distance"}
    assert len(first["trials"]) == 3
    counts = {str(len(trial_scenario("hallway", SMALL.seed, k).humans)) for k in SMALL.trial_ids()}
    assert set(first["by_humans"]) == counts


def test_interpreter_and_python_backend_give_the_same_trial() -> None:
    scenario = trial_scenario("door", 3, 14)
    policy, _ = load_policy(EXAMPLES / "door.asp")
    a = run_trial(tr.InterpretedPolicy(policy), scenario, trial=14, seed=3).result
    b = run_trial(tr.load(str(EXAMPLES / "door.asp")), scenario, trial=14, seed=3).result
    assert a == b


@pytest.mark.slow
def test_jobs_do_not_change_results(small: tr.Evaluation) -> None:
    again = tr.evaluate(list(small.entries), SMALL, jobs=2)
    assert again.results == small.results
    assert json.dumps(again.to_json()) == json.dumps(small.to_json())


def test_social_baseline_yields_to_an_oncoming_human() -> None:
    # Head-on in the middle of the hallway: the social robot steps aside and still reaches its goal.
    human = HumanSpec(x=15.0, y=0.0, direction=-1, speed=1.0, lane=0.0)
    res = run_social(staged((human,)))
    assert res.success and res.collisions == 0
    assert res.min_distance is not None and res.min_distance > 0.65 + 0.1


def test_social_baseline_alone_drives_straight_to_the_goal() -> None:
    res = run_social(staged())
    assert res.success and res.time_to_goal is not None
    # 28 m at up to 1.5 m/s after accelerating at 1 m/s²: a little over 28 / 1.5 ≈ 18.7 s.
    assert 18.0 < res.time_to_goal < 21.0


def test_results_read_back_from_json(small: tr.Evaluation, tmp_path: Path) -> None:
    path = tmp_path / "r.json"
    dump_json(path, small.to_json())
    again = tr.from_json(json.loads(path.read_text()))
    assert again.plan == small.plan and again.entries == small.entries
    assert again.results == small.results
