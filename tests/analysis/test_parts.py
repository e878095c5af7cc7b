"""What each part of a `||` line decides alone, on hand-made examples whose every count is known."""

from __future__ import annotations

from analysis_support import build_examples, policy_from_text

from idipsc.analysis.localize import localize
from idipsc.analysis.parts import part_scores

TWO_PARTS = """domain d; action A, B; input x: num[m]; input y: num[m];
from A { to B when x > 1 m || y > 1 m; }
"""


def _examples(states: list[dict[str, float]], nxt: list[str]):  # type: ignore[no-untyped-def]
    policy = policy_from_text(TWO_PARTS)
    ex = build_examples(policy.domain, states, ["A"] * len(states), nxt, episode=list(range(len(states))))
    return policy, ex


def test_a_part_that_only_misfires_is_harmful_though_its_line_scores_well() -> None:
    # 200 stays, 10 switches: `x > 1 m` makes every switch, `y > 1 m` alone fires on 4 stays; both on one stay
    states = ([{"x": 0.0, "y": 2.0}] * 4 + [{"x": 2.0, "y": 2.0}] + [{"x": 0.0, "y": 0.0}] * 195
              + [{"x": 2.0, "y": 0.0}] * 10)
    policy, ex = _examples(states, ["A"] * 200 + ["B"] * 10)
    loc = localize(policy, ex, min_score=0.9)
    (line,) = loc.transitions
    assert line.score > 0.9 and line.false_positives == 5 and not line.faulty
    first, second = part_scores(policy, ex, loc)
    assert (first.part, first.parts, first.alone_right, first.alone_wrong, first.harmful) == (0, 2, 10, 0, False)
    assert (second.part, second.alone_right, second.alone_wrong, second.harmful) == (1, 0, 4, True)


def test_a_part_that_switches_rightly_as_often_as_it_misfires_is_not_harmful() -> None:
    states = [{"x": 0.0, "y": 2.0}] * 4 + [{"x": 0.0, "y": 0.0}] * 196 + [{"x": 0.0, "y": 2.0}] * 4
    policy, ex = _examples(states, ["A"] * 200 + ["B"] * 4)
    (_, second) = part_scores(policy, ex, localize(policy, ex))
    assert (second.alone_right, second.alone_wrong, second.harmful) == (4, 4, False)


def test_lines_without_or_have_no_parts_and_earlier_lines_take_their_examples() -> None:
    policy = policy_from_text("""domain d; action A, B, C; input x: num[m]; input y: num[m];
from A { to C when x > 5 m; to B when x > 1 m || y > 1 m; }
""")
    # the first line takes the x > 5 m stays, so they are nobody's misfires of the second line's part
    states = [{"x": 6.0, "y": 2.0}] * 5 + [{"x": 0.0, "y": 2.0}] * 3 + [{"x": 0.0, "y": 0.0}] * 10
    ex = build_examples(policy.domain, states, ["A"] * 18, ["C"] * 5 + ["A"] * 13, episode=list(range(18)))
    parts = part_scores(policy, ex, localize(policy, ex))
    assert [(p.rule_index, p.part, p.alone_right, p.alone_wrong, p.harmful) for p in parts] == [
        (1, 0, 0, 0, False), (1, 1, 0, 3, True)]
