"""Switch scores: the policy replayed from every demonstrated switch, matched within ±window steps.

One episode of a cart that cruises, stops for an obstacle and cruises on; `gap` falls by one metre a
step, so `gap < θ` fires at a step the test chooses, and the demonstrator's own switches are fixed.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
from analysis_support import build_examples, policy_from_text
from click.testing import CliRunner

from idipsc.analysis.episodes import episode_order
from idipsc.analysis.localize import demo_segments, localize
from idipsc.analysis.vector import rule_values
from idipsc.cli import main
from idipsc.demos.examples import Examples
from idipsc.demos.load import save_demos
from idipsc.synth import objective

CART = """domain cart;
action Cruise, Stop;
input gap: num[m];
input clear: bool;
from Cruise {{ to Stop when gap < {theta} m; }}
from Stop {{ to Cruise when clear; }}
"""
STOP_AT, GO_AT, STEPS = 10, 20, 30  # the demonstrator stops at step 10 (gap 10 m), goes at step 20


def cart(theta: float, episodes: int = 1) -> tuple[Examples, object]:
    policy = policy_from_text(CART.format(theta=theta))
    states, prev, nxt, ep = [], [], [], []
    for e in range(episodes):
        for s in range(STEPS):
            states.append({"gap": 20.0 - s if s < GO_AT else 50.0, "clear": s >= GO_AT})
            stopped = STOP_AT <= s < GO_AT
            nxt.append("Stop" if stopped else "Cruise")
            prev.append("Stop" if STOP_AT < s <= GO_AT else "Cruise")
            ep.append(e)
    return build_examples(policy.domain, states, prev, nxt, episode=ep), policy


def counts(theta: float, window: int = 3) -> dict[tuple[str, str], tuple[int, int, int, int]]:
    ex, policy = cart(theta)
    loc = localize(policy, ex, tolerance=window)  # type: ignore[arg-type]
    assert loc.switches.window == window
    return {(t.source, t.target): (t.demonstrated, t.caught, t.predicted, t.right)
            for t in loc.switches.transitions}


def test_a_switch_a_little_early_or_late_is_caught_once() -> None:
    on_time = counts(10.5)  # fires at step 10, with the demonstrator
    assert on_time == {("Cruise", "Stop"): (1, 1, 1, 1), ("Stop", "Cruise"): (1, 1, 1, 1)}
    assert counts(12.5)[("Cruise", "Stop")] == (1, 1, 1, 1)  # two steps early
    # two steps late: open loop never sees it (the demonstrator already stopped), the replay does
    assert counts(8.5)[("Cruise", "Stop")] == (1, 1, 1, 1)
    ex, policy = cart(8.5)
    assert localize(policy, ex).caught_switches == 1  # open loop: only Stop → Cruise  # type: ignore[arg-type]


def test_too_early_is_one_wrong_switch_and_a_miss() -> None:
    # fires from step 5 on: open loop counts six predicted stops (steps 5 … 10), the robot makes one, five
    # steps early
    assert counts(15.5)[("Cruise", "Stop")] == (1, 0, 1, 0)
    ex, policy = cart(15.5)
    assert localize(policy, ex).policy_switches == 6 + 1  # and Stop → Cruise  # type: ignore[arg-type]
    assert counts(15.5, window=5)[("Cruise", "Stop")] == (1, 1, 1, 1)


def test_too_late_is_a_miss_and_no_switch() -> None:
    assert counts(6.5)[("Cruise", "Stop")] == (1, 0, 0, 0)  # would fire at step 14: past the window


def test_a_missed_switch_does_not_hide_the_next_line() -> None:
    ex, policy = cart(0.5)  # never stops
    loc = localize(policy, ex)  # type: ignore[arg-type]
    assert {(t.source, t.target): t.caught for t in loc.switches.transitions} == {
        ("Cruise", "Stop"): 0, ("Stop", "Cruise"): 1}
    assert loc.closed_loop < 1.0  # one replay of the whole episode never leaves Cruise


def test_switches_match_only_within_their_episode() -> None:
    ex, policy = cart(10.5, episodes=2)
    loc = localize(policy, ex)  # type: ignore[arg-type]
    assert (loc.switches.demonstrated, loc.switches.caught, loc.switches.predicted, loc.switches.right) == (
        4, 4, 4, 4)


def test_examples_drawn_one_by_one_are_runs_of_their_own() -> None:
    """Where an example's previous action is not the one chosen just before, nothing is replayed across."""
    ex, policy = cart(10.5)
    shuffled = ex.subset(np.random.default_rng(0).permutation(len(ex)))
    shuffled = replace(shuffled, t=np.arange(len(ex), dtype=np.float64))  # time in the shuffled order
    seg = demo_segments(shuffled, episode_order(shuffled))
    assert len(np.unique(seg.run_start)) > 10  # only stays of one action still continue each other
    loc = localize(policy, shuffled)  # type: ignore[arg-type]
    assert loc.switches.caught == loc.switches.right == 2  # each switch decided on its own example


def test_line_events_agree_with_the_report() -> None:
    """The objective synthesis uses counts a line's switches as the report does."""
    for theta, window in ((10.5, 3), (12.5, 3), (8.5, 3), (15.5, 3), (15.5, 5), (6.5, 3)):
        ex, policy = cart(theta)
        values = rule_values(policy, ex)  # type: ignore[arg-type]
        eo = episode_order(ex)
        events = objective.line_events(values[0], np.zeros(len(ex), dtype=np.bool_), eo, demo_segments(ex, eo),
                                       0, 1, window=window)
        got = counts(theta, window)[("Cruise", "Stop")]
        assert (events.demonstrated, events.caught) == got[:2]
        assert events.spurious == got[2] - got[3]


def test_switch_weights_count_a_stretch_of_stays_as_one_switch() -> None:
    ex, _ = cart(10.5)
    eo = episode_order(ex)
    seg = demo_segments(ex, eo)
    pos = (ex.prev == 0) & (ex.next == 1)
    neg = (ex.prev == 0) & (ex.next == 0)
    w = objective.switch_weights(eo, seg, 0, pos, neg)
    assert w[pos].sum() == 1.0
    assert np.isclose(w[neg].sum(), 2 * objective.SPURIOUS_SWITCH_COST)  # two stretches of Cruise


def test_reports_print_and_document_the_switch_scores(tmp_path: Path) -> None:
    ex, _ = cart(12.5)
    policy, demos = tmp_path / "cart.asp", tmp_path / "cart.jsonl"
    policy.write_text(CART.format(theta=12.5))
    save_demos(demos, ex)
    result = CliRunner().invoke(main, ["check", str(policy), str(demos), "--switch-window", "1"])
    assert result.exit_code == 0, result.output
    assert ("switches within ±1 steps (replayed from each demonstrated switch): 1/2 demonstrated switches "
            "caught, 1/2 predicted switches right") in result.stdout
    assert "  Cruise → Stop: caught 0/1, right 0/1" in result.stdout
    result = CliRunner().invoke(main, ["check", "--format", "json", str(policy), str(demos)])
    sw = json.loads(result.stdout)["files"][0]["demos"]["switches"]
    assert (sw["window"], sw["replay"], sw["caught"], sw["right"]) == (3, "from each demonstrated switch", 2, 2)
    assert sw["transitions"][0] == {"from": "Cruise", "to": "Stop", "demonstrated": 1, "caught": 1,
                                    "predicted": 1, "right": 1}
