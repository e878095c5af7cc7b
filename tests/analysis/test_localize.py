"""Fault localization on hand-made examples whose every count is known."""

from __future__ import annotations

import json

import numpy as np
import pytest
from analysis_support import ROWS, TOY, build_examples, policy_from_text
from hypothesis import given, settings
from hypothesis import strategies as st

from idipsc import interp, ir
from idipsc.analysis.localize import closed_loop_actions, episode_order, localize
from idipsc.analysis.vector import rule_values


@pytest.fixture
def toy() -> ir.Policy:
    return policy_from_text(TOY)


def toy_examples(policy: ir.Policy, weight: list[float] | None = None):  # type: ignore[no-untyped-def]
    states = [{"x": x, "ok": ok} for _, _, x, ok in ROWS]
    return build_examples(policy.domain, states, [r[0] for r in ROWS], [r[1] for r in ROWS], weight=weight)


def test_every_count(toy: ir.Policy) -> None:
    loc = localize(toy, toy_examples(toy))
    got = [(t.source, t.target, t.line, t.positives, t.negatives, t.false_positives, t.false_negatives)
           for t in loc.transitions]
    assert got == [("A", "B", 6, 2, 4, 1, 1), ("A", "C", 7, 1, 3, 2, 0), ("B", "A", 10, 1, 3, 1, 0)]
    assert [round(t.score, 6) for t in loc.transitions] == [round(4 / 6, 6), 0.5, 0.75]
    assert [t.faulty for t in loc.transitions] == [True, True, True]
    assert [t.false_positive_examples.tolist() for t in loc.transitions] == [[3], [1, 5], [7]]
    assert [t.false_negative_examples.tolist() for t in loc.transitions] == [[1], [], []]
    assert loc.satisfaction == 0.5
    assert loc.examples == 12
    assert loc.unexplained == 2
    assert [(m.source, m.target, m.count) for m in loc.missing] == [("B", "C", 1), ("C", "A", 1)]
    assert loc.baseline_stay == 5 / 12  # examples 5, 6, 8, 11 and 12
    # min_score decides what is faulty
    assert [t.faulty for t in localize(toy, toy_examples(toy), min_score=0.6).transitions] == [
        False, True, False]


def test_weights(toy: ir.Policy) -> None:
    weight = [1.0] * len(ROWS)
    weight[3] = 5.0  # the false positive of line 6 counts five times
    loc = localize(toy, toy_examples(toy, weight))
    assert loc.transitions[0].score == pytest.approx(1 - 6 / 10)
    assert loc.transitions[0].false_positives == 1  # counts stay numbers of examples
    assert loc.satisfaction == pytest.approx(6 / 16)


def test_json_shape(toy: ir.Policy) -> None:
    data = json.loads(json.dumps(localize(toy, toy_examples(toy)).to_json()))
    assert {"satisfaction", "examples", "transitions", "unexplained", "baseline_stay", "transition_recall",
            "transition_precision", "closed_loop"} <= data.keys()
    assert set(data["transitions"][0]) == {"from", "to", "line", "positives", "negatives", "false_positives",
                                           "false_negatives", "score", "faulty"}
    assert data["transitions"][0]["from"] == "A" and data["transitions"][0]["to"] == "B"


def test_no_examples(toy: ir.Policy) -> None:
    loc = localize(toy, build_examples(toy.domain, [], [], []))
    assert loc.examples == 0 and loc.satisfaction == 1.0 and loc.closed_loop == 1.0
    assert all(t.score == 1.0 and not t.faulty for t in loc.transitions)


def test_first_match_and_later_line_to_same_target() -> None:
    policy = policy_from_text("""domain d; action A, B; input x: num[m];
from A {
    to B when x > 2 m;
    to B when x > 1 m;
}
""")
    rows = [("A", "B", 3.0), ("A", "B", 1.5), ("A", "B", 0.5), ("A", "A", 1.2)]
    ex = build_examples(policy.domain, [{"x": x} for *_, x in rows], [r[0] for r in rows],
                        [r[1] for r in rows])
    first, second = localize(policy, ex).transitions
    # 1.5 m: the first line misses it but the second takes it, so the policy is right: no false negative
    assert (first.positives, first.negatives, first.false_positives, first.false_negatives) == (3, 1, 0, 1)
    assert first.false_negative_examples.tolist() == [2]
    # the second line sees only what the first let through: 1.5, 0.5 and the stay at 1.2
    counts = (second.positives, second.negatives, second.false_positives, second.false_negatives)
    assert counts == (2, 1, 1, 1)


CHASE = """domain d; action A, B; input x: num[m];
from A { to B when x > 1 m; }
from B { to A when x < 0 m; }
"""


def test_closed_loop_hand_made() -> None:
    policy = policy_from_text(CHASE)
    xs = [0.0, 2.0, 0.5, -1.0, 0.5]
    prev, nxt = ["A", "A", "B", "B", "B"], ["A", "B", "B", "B", "A"]
    ex = build_examples(policy.domain, [{"x": x} for x in xs], prev, nxt)
    loc = localize(policy, ex)
    # open loop: step 3 (B, x=-1) goes to A, step 4 (B, x=0.5) stays B: both wrong
    assert loc.satisfaction == pytest.approx(3 / 5)
    # closed loop: A, B, B, A (wrong: the demonstrator stayed in B), then A (right: its next is A)
    assert closed_loop_actions(policy, ex, rule_values(policy, ex)).tolist() == [0, 1, 1, 0, 0]
    assert loc.closed_loop == pytest.approx(4 / 5)


def test_closed_loop_starts_each_episode_from_its_first_prev() -> None:
    policy = policy_from_text(CHASE)
    # two interleaved episodes, listed out of time order; episode 1 starts in B
    xs = [0.5, 0.5, 2.0, 0.5]
    ex = build_examples(policy.domain, [{"x": x} for x in xs], ["A", "B", "A", "B"], ["A", "B", "B", "B"],
                        episode=[0, 1, 0, 1], t=[1.0, 0.0, 0.0, 1.0])
    # episode 0 in time order: x=2 (A → B), then x=0.5 (stays B); episode 1: B, B
    assert closed_loop_actions(policy, ex, rule_values(policy, ex)).tolist() == [1, 1, 1, 1]
    eo = episode_order(ex)
    assert eo.order.tolist() == [2, 0, 1, 3] and eo.step.tolist() == [0, 1, 0, 1]
    assert eo.start.tolist() == [0, 0, 2, 2]


THREE = policy_from_text("""domain d; action A, B, C; input x: num[m]; input y: num[m];
from A { to B when x > 1 m; to C when y > 1 m; }
from B { to C when x < 0 m && y > 0 m; to A when y < -1 m; }
from C { to A when x + y > 1.5 m; }
""")


def replay(policy: ir.Policy, ex, picks: list[int]) -> None:  # type: ignore[no-untyped-def]
    """The obvious one-example-at-a-time replay, to check the doubling scan against."""
    acts = policy.domain.actions
    eo = episode_order(ex)
    current = ""
    for i, s in zip(eo.order.tolist(), eo.step.tolist(), strict=True):
        if s == 0:
            current = acts[int(ex.prev[i])]
        current = interp.step(policy, current, ex.state(i))
        picks[i] = acts.index(current)


@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_closed_loop_scan_equals_step_by_step(data: st.DataObject) -> None:
    policy = THREE
    n = data.draw(st.integers(0, 40))
    num = st.floats(-3, 3)
    xs = data.draw(st.lists(st.tuples(num, num), min_size=n, max_size=n))
    acts = st.sampled_from(policy.domain.actions)
    prev = data.draw(st.lists(acts, min_size=n, max_size=n))
    episode = data.draw(st.lists(st.integers(0, 3), min_size=n, max_size=n))
    t = data.draw(st.lists(st.floats(0, 100), min_size=n, max_size=n))
    ex = build_examples(policy.domain, [{"x": a, "y": b} for a, b in xs], prev, prev, episode=episode, t=t)
    want = [0] * n
    replay(policy, ex, want)
    values = rule_values(policy, ex)
    for method in ("auto", "step", "doubling"):
        assert closed_loop_actions(policy, ex, values, method=method).tolist() == want  # type: ignore[arg-type]


def switch_episode(policy: ir.Policy, fire_at: int, episodes: int = 1):  # type: ignore[no-untyped-def]
    """Ten steps per episode, the demonstrator switches A → B at step 5; x > 1 only at `fire_at`."""
    states, prev, nxt, ep = [], [], [], []
    for e in range(episodes):
        for s in range(10):
            states.append({"x": 2.0 if (s == fire_at and e == 0) else 0.0})
            prev.append("A" if s <= 5 else "B")
            nxt.append("A" if s < 5 else "B")
            ep.append(e)
    return build_examples(policy.domain, states, prev, nxt, episode=ep)


def test_recall_and_precision_with_tolerance() -> None:
    policy = policy_from_text(CHASE)
    ex = switch_episode(policy, fire_at=3)  # the policy switches two steps early
    near = localize(policy, ex, tolerance=3)
    assert (near.transition_recall, near.transition_precision) == (1.0, 1.0)
    assert (near.demonstrated_switches, near.caught_switches, near.policy_switches) == (1, 1, 1)
    far = localize(policy, ex, tolerance=1)
    assert (far.transition_recall, far.transition_precision) == (0.0, 0.0)
    exact = localize(policy, switch_episode(policy, fire_at=5), tolerance=0)
    assert (exact.transition_recall, exact.transition_precision) == (1.0, 1.0)


def test_switches_match_only_within_their_episode() -> None:
    policy = policy_from_text(CHASE)
    ex = switch_episode(policy, fire_at=5, episodes=2)  # the policy switches only in episode 0
    loc = localize(policy, ex)
    assert loc.demonstrated_switches == 2 and loc.caught_switches == 1
    assert loc.transition_recall == 0.5 and loc.transition_precision == 1.0


def test_a_switch_to_another_target_does_not_match() -> None:
    policy = policy_from_text("""domain d; action A, B, C; input x: num[m];
from A { to C when x > 1 m; }
""")
    ex = switch_episode(policy, fire_at=5)  # demonstrated A → B; the policy goes A → C at the same step
    loc = localize(policy, ex)
    assert (loc.transition_recall, loc.transition_precision) == (0.0, 0.0)
    assert [(m.source, m.target, m.count) for m in loc.missing] == [("A", "B", 1)]
    assert loc.unexplained == 1


def test_policy_that_never_switches() -> None:
    policy = policy_from_text("domain d; action A, B; input x: num[m];\n")
    ex = switch_episode(policy, fire_at=-1)
    loc = localize(policy, ex)
    assert loc.transitions == () and loc.transition_recall == 0.0 and loc.transition_precision == 1.0
    assert loc.satisfaction == loc.baseline_stay == 0.9
    assert np.isclose(loc.closed_loop, 0.5)  # stays A all along; the demonstration is B from step 5


def test_leniency_forgives_switching_a_few_steps_before_the_demonstrator() -> None:
    policy = policy_from_text(CHASE)
    ex = switch_episode(policy, fire_at=3)  # the policy switches two steps before the demonstrated switch
    strict = localize(policy, ex)
    (line,) = [t for t in strict.transitions if (t.source, t.target) == ("A", "B")]
    assert line.false_positives == 1 and line.false_negatives == 1
    assert strict.lenient_satisfaction == strict.satisfaction  # leniency 0: the plain measure
    lenient = localize(policy, ex, leniency=3)
    (line,) = [t for t in lenient.transitions if (t.source, t.target) == ("A", "B")]
    assert line.false_positives == 0 and line.false_negatives == 1  # the switch at step 5 is still missed
    assert lenient.satisfaction == strict.satisfaction  # satisfaction is always the paper's
    assert lenient.lenient_satisfaction == strict.satisfaction + 0.1  # the early switch now agrees
    too_early = localize(policy, switch_episode(policy, fire_at=1), leniency=3)  # four steps early
    assert too_early.lenient_satisfaction == too_early.satisfaction


def test_a_line_that_fires_wrongly_more_often_than_rightly_is_faulty() -> None:
    policy = policy_from_text("""domain d; action A, B; input x: num[m];
from A { to B when x > 1 m; }
""")
    # 100 stays, 2 switches; the line catches one switch and fires on 3 stays: score 0.98 but misfiring
    xs = [2.0] * 3 + [0.0] * 97 + [2.0, 0.0]
    nxt = ["A"] * 100 + ["B", "B"]
    ex = build_examples(policy.domain, [{"x": x} for x in xs], ["A"] * 102, nxt,
                        episode=list(range(102)))
    (line,) = localize(policy, ex, min_score=0.9).transitions
    assert line.score > 0.9 and line.false_positives == 3 and line.faulty
    # fewer misfires than right switches: judged by the score alone
    ex2 = build_examples(policy.domain, [{"x": x} for x in [2.0] + [0.0] * 99 + [2.0, 2.0]], ["A"] * 102,
                         nxt, episode=list(range(102)))
    (line2,) = localize(policy, ex2, min_score=0.9).transitions
    assert line2.false_positives == 1 and not line2.faulty


def test_a_line_that_misses_more_switches_than_it_makes_is_faulty() -> None:
    policy = policy_from_text("""domain d; action A, B; input x: num[m];
from A { to B when x > 1 m; }
""")
    # 96 stays, 4 switches; the line makes one switch and misses three: score 0.97, but mostly blind
    xs = [0.0] * 96 + [2.0, 0.0, 0.0, 0.0]
    nxt = ["A"] * 96 + ["B"] * 4
    ex = build_examples(policy.domain, [{"x": x} for x in xs], ["A"] * 100, nxt, episode=list(range(100)))
    (line,) = localize(policy, ex, min_score=0.9).transitions
    assert line.score > 0.9 and line.false_negatives == 3 and line.faulty
    # as many switches made as missed: judged by the score alone
    xs2 = [0.0] * 96 + [2.0, 2.0, 0.0, 0.0]
    ex2 = build_examples(policy.domain, [{"x": x} for x in xs2], ["A"] * 100, nxt, episode=list(range(100)))
    (line2,) = localize(policy, ex2, min_score=0.9).transitions
    assert line2.false_negatives == 2 and not line2.faulty
