"""Which score a repair holds a line to: MIN_SCORE on demonstrations, CORRECTIONS_MIN_SCORE on corrections."""

from __future__ import annotations

from pathlib import Path

from repair_helpers import label, random_states

from idipsc.analysis.localize import CORRECTIONS_MIN_SCORE, MIN_SCORE, localize
from idipsc.eval import learn
from idipsc.pipeline import compile_file

DOOR = Path(__file__).resolve().parents[2] / "examples" / "door.asp"
ACTIONS = ["GoAlone", "Halt", "Follow", "Pass"]


def test_a_line_right_on_most_stays_is_repaired_only_at_the_corrections_score() -> None:
    """Halting 0.5 m too early is wrong on a few percent of the many GoAlone steps: above MIN_SCORE, so a
    repair of demonstrations leaves it, but below CORRECTIONS_MIN_SCORE, so a repair of corrections (where
    most steps agree with the policy by construction) moves the threshold back."""
    truth = compile_file(DOOR).policy
    assert truth is not None
    demos = label(truth, random_states(1500, 11), ACTIONS)
    early = DOOR.read_text(encoding="utf-8").replace("door_stop: m = 1.5 m", "door_stop: m = 2.0 m")
    policy = compile_file(DOOR, text=early).policy
    assert policy is not None
    (halt, *_) = localize(policy, demos, min_score=MIN_SCORE).transitions
    assert halt.target == "Halt" and halt.false_positives > 0 and MIN_SCORE < halt.score < CORRECTIONS_MIN_SCORE
    assert learn.repair_text(early, demos, path=str(DOOR)) == early
    fixed = learn.repair_text(early, demos, min_score=CORRECTIONS_MIN_SCORE, path=str(DOOR))
    assert "door_stop: m = 2.0 m" not in fixed
    repaired = compile_file(DOOR, text=fixed).policy
    assert repaired is not None
    (after, *_) = localize(repaired, demos, min_score=CORRECTIONS_MIN_SCORE).transitions
    assert after.false_positives < halt.false_positives and after.score >= CORRECTIONS_MIN_SCORE
