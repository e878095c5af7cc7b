"""Recording: interrupt-and-rewind, the examples it makes, and the MCAP that the project's reader reads."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import cast

import jsonschema
import numpy as np
from mcap.reader import make_reader

from idipsc.demos.mcap_format import mcap_bytes, read_mcap
from idipsc.demos.schema import TOPIC, schema_bytes
from idipsc.domain import SOCNAV
from idipsc.sim.foxglove import TOPIC as SCENE_TOPIC
from idipsc.sim.foxglove import scene_channel, scene_schema
from idipsc.sim.oracles import Oracle, make_oracle
from idipsc.sim.record import record, record_episode, scene_messages, write_recording
from idipsc.sim.runner import go_alone
from idipsc.sim.scenarios import staged, trial_rng
from idipsc.sim.world import ROBOT_RADIUS

HALT = SOCNAV.actions.index("Halt")


def test_every_kept_step_is_an_example_and_actions_chain() -> None:
    rec = record("greedy", 3, seed=5)
    ex = rec.examples
    assert len(ex) == sum(len(e.steps) for e in rec.episodes)
    assert set(ex.source) == {"oracle:greedy"}
    assert ex.episode.tolist() == sorted(ex.episode.tolist()) and set(ex.episode.tolist()) == {0, 1, 2}
    assert np.all(np.diff(ex.t) > 0)  # file time: strictly increasing, episodes end to end
    for k in range(3):
        sel = ex.episode == k
        prev, nxt = ex.prev[sel], ex.next[sel]
        assert prev[0] == 0  # every episode starts with GoAlone, the first action
        assert np.array_equal(prev[1:], nxt[:-1])  # the action chosen is the one the next step runs
    switches = int((ex.prev != ex.next).sum())
    assert switches == sum(e.transitions for e in rec.episodes) > 0
    assert float((ex.prev == ex.next).mean()) > 0.8  # mostly "stay", as real demonstrations are


class LateHalter(Oracle):
    """Wants Halt once the robot is at 1 m/s, perceiving the world 3 steps late."""

    name = "late"

    def reset(self, rng: np.random.Generator | None) -> None:
        super().reset(rng)
        self.delay_steps = 3

    def decide(self, prev: str, state: Mapping[str, object]) -> str:
        v = cast(Sequence[float], state["robot_vel"])
        return "Halt" if v[0] >= 1.0 - 1e-9 else prev


def test_the_demonstrator_interrupts_late_and_sometimes_rewinds_to_when_it_should_have() -> None:
    # The robot accelerates at 1 m/s², so it reaches 1 m/s at step 10; seen 3 steps late, the
    # demonstrator interrupts at step 13 and either labels that step or rewinds the 3 steps to step 10.
    where: set[int] = set()
    for seed in range(8):
        ep = record_episode(LateHalter(noisy=True), staged(time_limit=4.0), trial_rng(seed, 0))
        switch = [i for i, s in enumerate(ep.steps) if s.prev != s.next]
        assert len(switch) == 1 and ep.steps[switch[0]].next == "Halt"
        where.add(switch[0])
        assert ep.rewinds == (1 if switch[0] == 10 else 0)
        assert all(s.next == "Halt" for s in ep.steps[switch[0] :])
        ts = [s.t for s in ep.steps]
        assert ts == sorted(ts) and len(set(ts)) == len(ts)  # the rewound-over steps are gone
        assert abs(cast(Sequence[float], ep.steps[switch[0]].state["robot_vel"])[0] - switch[0] / 10) < 1e-9
    assert where == {10, 13}


def test_recorded_demos_read_back_through_the_project_reader_and_validate(tmp_path: Path) -> None:
    rec = record("nice", 2, seed=3, humans=5)
    path = tmp_path / "nice.mcap"
    episodes = [e.steps for e in rec.episodes]
    write_recording(path, rec.examples, episodes, rec.offsets)
    back = read_mcap(path, SOCNAV)
    assert back.equals(rec.examples)

    # One validator each: jsonschema.validate would re-check the schema itself for every message.
    demo_check = jsonschema.validators.validator_for(json.loads(schema_bytes(SOCNAV)))
    demo_validator = demo_check(json.loads(schema_bytes(SOCNAV)))
    scene_validator = jsonschema.Draft202012Validator(scene_schema())
    demo_times: list[int] = []
    scene_times: list[int] = []
    with path.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            body = json.loads(message.data)
            if channel.topic == TOPIC:
                demo_validator.validate(body)
                demo_times.append(message.log_time)
            else:
                assert channel.topic == SCENE_TOPIC and schema is not None
                assert schema.name == "foxglove.SceneUpdate" and schema.encoding == "jsonschema"
                assert channel.message_encoding == "json"
                if len(scene_times) % 5 == 0:  # every fifth: they are all made by the same code
                    scene_validator.validate(body)
                scene_times.append(message.log_time)
    assert len(demo_times) == len(rec.examples)
    assert scene_times == demo_times  # one scene per example, at the same time


def test_the_door_demonstrator_waits_for_the_door() -> None:
    rec = record("door", 2, seed=1, humans=1, noisy=False)
    for ep in rec.episodes:
        assert ep.scenario.door_x is not None
        door_x = ep.scenario.door_x
        closed_near = [s for s in ep.steps if s.frame.door_closed and 0 < door_x - s.frame.robot[0] < 2.5]
        # It waits there …
        assert closed_near and sum(s.next == "Halt" for s in closed_near) > 0.8 * len(closed_near)
        # … never touches the door, and goes through once it is open.
        assert min(door_x - s.frame.robot[0] for s in ep.steps if s.frame.door_closed) > ROBOT_RADIUS + 0.1
        assert ep.steps[-1].frame.door_closed is False and ep.steps[-1].frame.robot[0] > door_x
    assert int((rec.examples.next == HALT).sum()) > 20


def test_same_seed_same_bytes_other_seed_other_bytes() -> None:
    def file_bytes(seed: int) -> bytes:
        rec = record("greedy", 2, seed=seed, humans=5)
        episodes = [e.steps for e in rec.episodes]
        chan = scene_channel(scene_messages(episodes, rec.offsets))
        return mcap_bytes(rec.examples, extra_channels=[chan])

    a = file_bytes(11)
    assert a == file_bytes(11)
    assert a != file_bytes(12)


def test_episodes_recorded_by_worker_processes_are_the_same_episodes(tmp_path: Path) -> None:
    """Each episode is a task of its own (its trial's scenario and generators): local processes record the
    same file, the policy being corrected travelling to them as its emitted Python."""
    from idipsc.backend.python import step_function_from_file
    from idipsc.parallel import Processes

    nice = step_function_from_file(Path(__file__).resolve().parents[2] / "examples" / "nice.asp")
    one = record("door", 3, seed=5, policy=nice)
    with Processes(2, method="fork") as workers:
        two = record("door", 3, seed=5, policy=nice, workers=workers)
    assert mcap_bytes(one.examples) == mcap_bytes(two.examples) and one.offsets == two.offsets


def test_correcting_a_policy_labels_where_it_goes_wrong_and_vetoes_its_bad_switches() -> None:
    """GoAlone everywhere, corrected by the door demonstrator: one interrupt to Halt before the door,
    then every step the policy wants to drive on while the door is closed is a vetoed switch, labelled
    ⟨Halt, s, Halt⟩ without a rewind (nothing had gone wrong yet); once the door opens the policy drives."""
    door = make_oracle("door", noisy=False)
    ep = record_episode(door, staged(door_x=8.0, door_delay=3.0), trial_rng(0, 0), policy=go_alone)
    assert ep.steps[-1].frame.robot[0] > 8.0  # through the door and on to the goal: the run ended
    halts = [i for i, s in enumerate(ep.steps) if s.prev == "GoAlone" and s.next == "Halt"]
    assert len(halts) == 1 and ep.rewinds == 0
    waiting = [s for s in ep.steps[halts[0] + 1 :] if s.frame.door_closed]
    assert waiting and all(s.prev == s.next == "Halt" for s in waiting)
    assert ep.transitions == 1 + len(waiting)  # the interrupt to Halt, then one veto per closed-door step
    assert min(8.0 - s.frame.robot[0] for s in ep.steps if s.frame.door_closed) > ROBOT_RADIUS + 0.1


def test_a_policy_the_demonstrator_agrees_with_is_never_interrupted() -> None:
    exact = make_oracle("door", noisy=False)
    ep = record_episode(make_oracle("door", noisy=False), staged(door_x=8.0, door_delay=3.0), trial_rng(0, 0),
                        policy=exact)
    assert ep.transitions == 0 and ep.rewinds == 0
    assert any(s.prev != s.next for s in ep.steps)  # the policy's own switches, kept as the examples
