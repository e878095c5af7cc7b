"""Which score a repair holds a line to: MIN_SCORE on demonstrations, ROUND_MIN_SCORE in the iterate step's
rounds (demonstrations and corrections together), CORRECTIONS_MIN_SCORE on corrections alone."""

from __future__ import annotations

import inspect
from pathlib import Path

import pytest
from repair_helpers import label, random_states

from idipsc.analysis.localize import CORRECTIONS_MIN_SCORE, MIN_SCORE, ROUND_MIN_SCORE, localize
from idipsc.eval import learn
from idipsc.pipeline import compile_file

DOOR = Path(__file__).resolve().parents[2] / "examples" / "door.asp"
ACTIONS = ["GoAlone", "Halt", "Follow", "Pass"]


@pytest.mark.parametrize(("door_stop", "min_score", "weaker"), [
    ("2.0 m", ROUND_MIN_SCORE, MIN_SCORE),  # scores 0.936
    ("1.7 m", CORRECTIONS_MIN_SCORE, ROUND_MIN_SCORE),  # scores 0.965
])
def test_a_line_right_on_most_stays_is_repaired_only_at_the_stricter_score(
    door_stop: str, min_score: float, weaker: float
) -> None:
    """Halting too early is wrong on a few percent of the many GoAlone steps: above the weaker score, so a
    repair held to it leaves the line, but below the stricter one, so a repair held to that (where more of
    the steps agree with the policy by construction) moves the threshold back."""
    truth = compile_file(DOOR).policy
    assert truth is not None
    demos = label(truth, random_states(1500, 11), ACTIONS)
    early = DOOR.read_text(encoding="utf-8").replace("door_stop: m = 1.5 m", f"door_stop: m = {door_stop}")
    policy = compile_file(DOOR, text=early).policy
    assert policy is not None
    (halt, *_) = localize(policy, demos, min_score=weaker).transitions
    assert halt.target == "Halt" and halt.false_positives > 0 and weaker < halt.score < min_score
    assert learn.repair_text(early, demos, min_score=weaker, path=str(DOOR)) == early
    fixed = learn.repair_text(early, demos, min_score=min_score, path=str(DOOR))
    assert f"door_stop: m = {door_stop}" not in fixed
    repaired = compile_file(DOOR, text=fixed).policy
    assert repaired is not None
    (after, *_) = localize(repaired, demos, min_score=min_score).transitions
    assert after.false_positives < halt.false_positives and after.score >= min_score


def test_the_iterate_rounds_are_held_to_the_round_score() -> None:
    """The experiments' iterate step repairs its rounds at ROUND_MIN_SCORE unless told otherwise."""
    default = inspect.signature(learn.iterate).parameters["round_min_score"].default
    assert default == ROUND_MIN_SCORE and MIN_SCORE < ROUND_MIN_SCORE < CORRECTIONS_MIN_SCORE
