"""docs/TEACH.md's walk-through, clicked by a script: examples/nice.asp becomes a door-waiting policy.

The scripted user does what the page lets a person do, looking at the map as a person would (the door's
place in the hallway, not the robot-frame inputs): while the robot drives towards the closed door it
presses Halt about 2.5 m before it (or accepts the robot's own halt from 4 m on), presses Halt again
whenever it drives on before the door has opened (rewinding the step it left Halt), presses GoAlone once
the door has opened and hands back to the policy. Three trials, Repair, then two more rounds of three
trials with the repaired policy driving, each followed by Repair (the paper's iterate step; TEACH.md
step 8).
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from conftest import NICE

from idipsc.domain import SOCNAV
from idipsc.pipeline import compile_file
from idipsc.sim.runner import run_trials
from idipsc.sim.state import observe
from idipsc.teach.journal import DemoStore
from idipsc.teach.session import Config, Session, compile_policy

TRIALS_PER_ROUND = 3
ROUNDS = 3


def _teach_trial(s: Session, trial: int) -> None:
    s.restart(trial)
    stage = "drive"
    while not s.finished:
        door_x = s.world.door_x
        assert door_x is not None
        ahead = door_x - float(s.world.robot_pos[0])
        closed = not observe(s.world).state["door_open"]
        if stage == "drive" and closed and 0.3 < ahead < 2.6:
            if s.action != "Halt":
                s.label("Halt")
            stage = "wait"
            continue
        if stage == "drive" and closed and 0.3 < ahead < 4.0 and s.action == "Halt":
            stage = "wait"  # it stopped for the door by itself, a little before the user would have
        if stage == "wait" and closed and s.action != "Halt":
            # it drove on before the door opened: take back the step that left Halt, and hold Halt
            s.rewind(len(s.history) - 1)
            s.label("Halt")
            continue
        if stage == "wait" and not closed:
            s.label("GoAlone")
            s.release()
            stage = "done"
            continue
        s.advance(1)


def _repair(s: Session) -> None:
    s.start_repair()
    deadline = time.monotonic() + 120
    while s.job.state == "running" and time.monotonic() < deadline:
        time.sleep(0.2)
    assert s.job.state == "done", s.job.message


@pytest.mark.slow
def test_clicking_through_teach_md_makes_nice_wait_at_the_door(tmp_path: Path) -> None:
    # as `idipsc teach examples/nice.asp --scenario door` starts it: every option at its default
    base = compile_policy(str(NICE), NICE.read_text(encoding="utf-8"), NICE.name)
    store = DemoStore(tmp_path / "d.mcap", SOCNAV)
    s = Session(Config(str(NICE), "door", 0, 0, None, tmp_path / "out.asp"), store, base)
    try:
        for r in range(ROUNDS):
            for trial in range(r * TRIALS_PER_ROUND, (r + 1) * TRIALS_PER_ROUND):
                _teach_trial(s, trial)
            _repair(s)
    finally:
        store.close()
    text = s.policy.text
    assert text != base.text
    taught = tmp_path / "nice-door.asp"
    taught.write_text(text, encoding="utf-8")
    assert compile_file(str(taught)).ok  # the saved policy passes `idipsc check`
    # Trials the user never saw (another series), without pedestrians so that only the door decides:
    # nice.asp drives into the closed door every time, the taught policy waits and goes through.
    def success(policy: str) -> float:
        done = run_trials(policy, kind="door", seed=7, trials=10, humans=0, jobs=1)
        return sum(t.result.success for t in done) / len(done)

    assert success(str(taught)) >= 0.9
    assert success(str(NICE)) == 0.0
    # With pedestrians too, it seldom touches the closed door, where nice.asp mostly does.
    def door_hits(policy: str) -> int:
        return sum(t.result.door_collisions > 0 for t in run_trials(policy, kind="door", seed=7, trials=10, jobs=1))

    taught_hits, nice_hits = door_hits(str(taught)), door_hits(str(NICE))
    print(f"door collisions in 10 crowded trials: nice.asp {nice_hits}, taught {taught_hits}")
    assert taught_hits <= 2 < nice_hits
