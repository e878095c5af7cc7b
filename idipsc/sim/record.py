"""Recording demonstrations the paper's way: a fixed action runs; the demonstrator interrupts and rewinds."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from idipsc.demos.examples import Examples
from idipsc.domain import SOCNAV, Domain
from idipsc.parallel import Progress, Workers
from idipsc.sim import controllers
from idipsc.sim.oracles import Oracle, make_oracle
from idipsc.sim.runner import Policy, Step, checked_action
from idipsc.sim.scenarios import TIME_LIMIT, Kind, Scenario, trial_rng, trial_scenario
from idipsc.sim.state import Observation, observe
from idipsc.sim.world import DT_PHYSICS, Snapshot, World

# A demonstrator that noticed late rewinds to where it should have acted about this often.
REWIND_PROBABILITY = 0.5
# Episodes follow each other in the file with this much time between them.
EPISODE_GAP = 1.0


@dataclass(frozen=True, slots=True)
class Episode:
    """The kept timeline of one recorded episode (rewound-over steps are gone) and its scenario."""

    scenario: Scenario
    steps: tuple[Step, ...]
    rewinds: int
    transitions: int


@dataclass(frozen=True, slots=True)
class Recording:
    """Recorded episodes of one demonstrator and their examples (episode times laid end to end)."""

    oracle: str
    episodes: tuple[Episode, ...]
    examples: Examples
    offsets: tuple[float, ...]  # each episode's start time in the file (s)


def record_episode(
    oracle: Oracle,
    scenario: Scenario,
    rng: np.random.Generator,
    *,
    max_time: float | None = None,
    policy: Policy | None = None,
) -> Episode:
    """One episode of interrupt-and-rewind recording with `oracle` (reset with `rng` first).

    The robot executes its current action a. Every control step the demonstrator looks at the state it
    perceived `delay_steps` ago; when it wants a' ≠ a it interrupts, rewinds n steps (n up to its delay,
    never before its previous transition), labels ⟨a, s_{t−n}, a'⟩ and the run continues from there with
    a'. Every kept step is an example: ⟨a, s, a⟩ while nobody interrupts.

    With `policy`, the policy drives instead of a fixed action (the paper's iterate step: deploy the
    repaired policy, correct it where it goes wrong): each step the policy proposes its next action, the
    demonstrator lets it run when it agrees (the example is ⟨a, s, proposed⟩) and interrupts as above
    when it wants something else, so the examples gather exactly where the policy fails.
    """
    oracle.reset(rng)
    world = World(scenario)
    limit = round((max_time if max_time is not None else scenario.time_limit) / DT_PHYSICS)
    action = SOCNAV.actions[0]
    mem = controllers.Memory()
    history: list[tuple[Snapshot, Observation, controllers.Memory]] = []
    steps: list[Step] = []
    last_switch = 0
    rewinds = transitions = 0
    while world.ticks < limit and not world.reached:
        i = len(history)
        obs = observe(world)
        history.append((world.snapshot(), obs, mem.copy()))
        seen = history[max(i - oracle.delay_steps, last_switch)][1]
        wanted = oracle(action, seen.state)
        proposed = action if policy is None else checked_action(policy(action, obs.state))
        if wanted != proposed:  # the demonstrator interrupts; otherwise what runs is what it wants anyway
            n = 0
            # A late demonstrator rewinds to where it should have switched; vetoing the policy's switch
            # ("stay") happens before anything went wrong and needs no rewind.
            if wanted != action and i > last_switch and float(rng.random()) < REWIND_PROBABILITY:
                n = min(oracle.delay_steps, i - last_switch)
            if n:
                rewinds += 1
                snap, obs, mem = history[i - n]
                world.restore(snap)
                del history[i - n + 1 :]
                del steps[i - n :]
            transitions += 1
        steps.append(Step(round(world.t, 6), action, wanted, obs.state, world.frame(wanted)))
        if wanted != action:
            mem = controllers.switch(wanted, world, obs)
            action = wanted
            last_switch = len(history)
        world.step(controllers.command(action, world, obs, mem))
    return Episode(scenario, tuple(steps), rewinds, transitions)


def record(
    oracle_name: str,
    episodes: int | Sequence[int],
    seed: int,
    *,
    kind: Kind | None = None,
    humans: int | None = None,
    time_limit: float = TIME_LIMIT,
    noisy: bool = True,
    policy: Policy | None = None,
    workers: Workers | None = None,
    progress: Progress | None = None,
) -> Recording:
    """Recorded episodes of a demonstrator: `episodes` of them (trials 0, 1, …) or exactly these trial
    indices; the episode of trial k uses trial k's scenario of series `seed` and its own generator.
    With `policy`, the demonstrator corrects that policy as it drives (see `record_episode`). Episodes
    are independent tasks: `workers` (and `policy`, which then travels to them) give the same recording.

    The door demonstrators default to the door scenario, the others to the hallway.
    """
    if kind is None:
        kind = "door" if oracle_name.endswith("door") else "hallway"
    trials = range(episodes) if isinstance(episodes, int) else episodes
    tasks = [_EpisodeTask(oracle_name, noisy, kind, seed, k, humans, time_limit, policy) for k in trials]
    eps = (workers or Workers()).map(_record_task, tasks, progress)
    examples, offsets = examples_from_episodes(
        [e.steps for e in eps], source=f"oracle:{oracle_name}", domain=SOCNAV
    )
    return Recording(oracle_name, tuple(eps), examples, offsets)


@dataclass(frozen=True, slots=True)
class _EpisodeTask:
    """One episode to record: everything it depends on (its trial's scenario and generator, the oracle)."""

    oracle: str
    noisy: bool
    kind: Kind
    seed: int
    trial: int
    humans: int | None
    time_limit: float
    policy: Policy | None


def _record_task(task: _EpisodeTask) -> Episode:
    """Module-level so worker processes can run it. A fresh oracle each episode: its flaws come from the
    episode's own generator, so one oracle for every episode would record the same."""
    scenario = trial_scenario(task.kind, task.seed, task.trial, task.humans, time_limit=task.time_limit)
    return record_episode(make_oracle(task.oracle, noisy=task.noisy), scenario, trial_rng(task.seed, task.trial, 2),
                          policy=task.policy)


def record_examples(
    oracle_name: str,
    *,
    trials: Sequence[int],
    seed: int = 0,
    kind: Kind | None = None,
    humans: int | None = None,
    time_limit: float = TIME_LIMIT,
    noisy: bool = True,
    policy: Policy | None = None,
) -> Examples:
    """Just the examples of `record` for these trial indices (what the experiments need)."""
    return record(
        oracle_name, trials, seed, kind=kind, humans=humans, time_limit=time_limit, noisy=noisy, policy=policy
    ).examples


def examples_from_episodes(
    episodes: Sequence[Sequence[Step]], *, source: str, domain: Domain = SOCNAV
) -> tuple[Examples, tuple[float, ...]]:
    """Examples of recorded steps, episodes numbered in order and laid end to end in time.

    DEMOS.md's log time is time since the start of the file, so episode k starts EPISODE_GAP after the
    last step of episode k − 1; `t` is that file time. Returns the examples and each episode's offset.
    """
    index = {a: i for i, a in enumerate(domain.actions)}
    rows = [(k, s) for k, ep in enumerate(episodes) for s in ep]
    offsets: list[float] = []
    start = 0.0
    for ep in episodes:
        offsets.append(start)
        if ep:
            start = round(start + ep[-1].t + EPISODE_GAP, 6)
    inputs: dict[str, npt.NDArray[np.float64] | npt.NDArray[np.bool_]] = {}
    for spec in domain.inputs:
        dtype = np.bool_ if spec.kind == "bool" else np.float64
        values = [s.state[spec.name] for _, s in rows]
        inputs[spec.name] = np.array(values, dtype=dtype).reshape(len(rows), *spec.shape)
    return (
        Examples(
            domain=domain,
            inputs=inputs,
            prev=np.array([index[s.prev] for _, s in rows], dtype=np.int64),
            next=np.array([index[s.next] for _, s in rows], dtype=np.int64),
            episode=np.array([k for k, _ in rows], dtype=np.int64),
            t=np.array([round(offsets[k] + s.t, 6) for k, s in rows], dtype=np.float64),
            weight=np.ones(len(rows)),
            source=tuple(source for _ in rows),
        ),
        tuple(offsets),
    )


def scene_messages(episodes: Sequence[Sequence[Step]], offsets: Sequence[float]) -> list[tuple[int, bytes]]:
    """The foxglove `/idips/scene` messages for recorded steps, at the same log times as the examples."""
    from idipsc.sim.foxglove import scene_update_bytes

    out: list[tuple[int, bytes]] = []
    for ep, off in zip(episodes, offsets, strict=True):
        for s in ep:
            t = round(off + s.t, 6)
            out.append((round(t * 1e9), scene_update_bytes(s.frame, t)))
    return out


def write_recording(
    path: str | Path,
    examples: Examples,
    episodes: Sequence[Sequence[Step]],
    offsets: Sequence[float],
    *,
    scene: bool = True,
) -> None:
    """The demonstration MCAP, with the foxglove scene channel beside the demo channel (unless `scene` is
    off). Written atomically by the demos writer."""
    from idipsc.demos.mcap_format import write_mcap
    from idipsc.sim.foxglove import scene_channel

    extra = [scene_channel(scene_messages(episodes, offsets))] if scene else []
    write_mcap(path, examples, extra_channels=extra)
