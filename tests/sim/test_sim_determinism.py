"""Determinism: the same seed gives the same trajectories and bytes, in one process or several."""

from __future__ import annotations

from pathlib import Path

from click.testing import CliRunner

from idipsc.cli import main
from idipsc.sim.runner import run_trials


def test_same_seed_same_trajectories_other_seed_other_ones() -> None:
    a = run_trials("greedy", seed=4, trials=2, humans=8, record=True, time_limit=20.0)
    b = run_trials("greedy", seed=4, trials=2, humans=8, record=True, time_limit=20.0)
    c = run_trials("greedy", seed=5, trials=2, humans=8, record=True, time_limit=20.0)
    assert [t.result for t in a] == [t.result for t in b]
    assert [[s.frame for s in t.steps] for t in a] == [[s.frame for s in t.steps] for t in b]
    assert [[s.frame for s in t.steps] for t in a] != [[s.frame for s in t.steps] for t in c]


def test_a_trial_does_not_depend_on_which_others_run_with_it() -> None:
    alone = run_trials("nice", seed=9, trials=1, first_trial=3, humans=5, time_limit=15.0)
    batch = run_trials("nice", seed=9, trials=4, humans=5, time_limit=15.0)
    assert alone[0].result == batch[3].result


def test_jobs_give_the_same_results_and_the_same_file_bytes(tmp_path: Path) -> None:
    runner = CliRunner()
    outs = []
    for jobs, name in ((1, "one.mcap"), (2, "two.mcap"), (1, "again.mcap")):
        res = runner.invoke(
            main,
            ["sim", "greedy", "--trials", "4", "--humans", "5", "--seed", "2", "--time-limit", "15",
             "--jobs", str(jobs), "--record", str(tmp_path / name)],
        )
        assert res.exit_code == 0, res.output
        outs.append(res.stdout)
    assert outs[0] == outs[1] == outs[2]
    one = (tmp_path / "one.mcap").read_bytes()
    assert one == (tmp_path / "two.mcap").read_bytes() == (tmp_path / "again.mcap").read_bytes()
