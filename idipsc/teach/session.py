"""The teaching session: its world, playback, rewind, labels, repair in the background, undo, save, and
the check of each repair on trials the user never saw."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from idipsc import ir
from idipsc.analysis.localize import CORRECTIONS_MIN_SCORE
from idipsc.backend.python import emit_python, load_module
from idipsc.diagnostics import IdipscError
from idipsc.domain import SOCNAV
from idipsc.fileio import write_atomic
from idipsc.pipeline import compile_file
from idipsc.sim import controllers
from idipsc.sim.scenarios import LENGTH, WIDTH, Kind, trial_scenario
from idipsc.sim.state import observe
from idipsc.sim.world import DT_CONTROL, DT_PHYSICS, Snapshot, World
from idipsc.synth.enumerate import FeatureSpec
from idipsc.teach.check import HELDOUT_FIRST, HELDOUT_STRIDE, Checker
from idipsc.teach.journal import Body, DemoStore, example_body, text_id

ACTIONS: tuple[str, ...] = SOCNAV.actions
# Rewinding reaches back 10 s: 100 control steps at 10 Hz (the world keeps one snapshot per step).
REWIND_STEPS = round(10.0 / DT_CONTROL)
SPEEDS: tuple[float, ...] = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0)
MAX_STEPS_PER_REQUEST = 100
# A label is one deliberate decision of the user against hundreds of "stay" steps it let run: it counts
# as this many of them, so that a line of the policy that misses it scores below --min-score and repair
# changes it, instead of treating the label as noise.
LABEL_WEIGHT = 10.0
SOURCE_POLICY, SOURCE_HOLD, SOURCE_LABEL = "teach:policy", "teach:hold", "teach:label"
CHECK_TRIALS = 10  # held-out trials per policy after a repair: about 10 s of simulation on one core
# What a repair goes through, as the page lists it. The repair engine (synth/idips.py) reports no progress
# of its own, so "repair" is one stage covering localization, SRTR and predicate repair.
STAGES: tuple[tuple[str, str], ...] = (
    ("collect", "gathering your demonstrations"),
    ("repair", "finding the faulty lines and repairing them (localization, SRTR, predicate repair)"),
    ("compile", "checking and compiling the repaired policy"),
)

StepFn = Callable[[str, Mapping[str, object]], str]


class TeachError(Exception):
    """A request the session cannot honour now: its HTTP status and a message for the user."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


@dataclass(frozen=True)
class PolicyVersion:
    """A policy the session can run: its text, checked IR and compiled step function."""

    text: str
    policy: ir.Policy
    step: StepFn
    origin: str

    @property
    def id(self) -> str:
        return text_id(self.text)


def compile_policy(path: str, text: str, origin: str) -> PolicyVersion:
    """Check `text` (standing for `path`, so `use` resolves beside it) and compile it to Python."""
    comp = compile_file(path, text=text)
    if not comp.ok or comp.policy is None:
        errors = "; ".join(d.message for d in comp.diagnostics if d.is_error) or "no program"
        raise TeachError(422, f"the policy does not check: {errors}")
    stem = Path(path).stem
    module = load_module(emit_python(comp.policy, name=stem), stem)
    fn = module.step

    def step(current: str, state: Mapping[str, object]) -> str:
        return str(fn(current, state).value)

    return PolicyVersion(text, comp.policy, step, origin)


@dataclass(frozen=True)
class Config:
    """What `idipsc teach` was started with; shared by every session of the server."""

    policy_path: str
    kind: Kind
    seed: int
    trial: int
    humans: int | None
    policy_out: Path
    min_score: float = CORRECTIONS_MIN_SCORE
    repair_timeout: float = 60.0
    features: FeatureSpec | None = None  # what repair may build new conditions from (`--features`)
    check_trials: int = CHECK_TRIALS  # held-out trials run before and after each repair (0: none)


@dataclass
class _Rec:
    """One control step of the episode: the world before it (for rewinding) and the example it made."""

    snap: Snapshot
    mem: controllers.Memory
    hold: str | None
    prev: str
    next: str
    state: dict[str, object]
    source: str
    t: float


@dataclass
class RepairJob:
    state: str = "idle"  # idle | running | done | failed
    stage: str = ""  # one of STAGES while running
    started: float = 0.0
    finished: float = 0.0
    examples: int = 0
    summary: dict[str, Any] = field(default_factory=dict)
    message: str = ""


def _loc(loc: Any) -> dict[str, float]:
    return {k: round(float(getattr(loc, k)), 4) for k in
            ("satisfaction", "baseline_stay", "transition_recall", "transition_precision", "closed_loop")}


class Session:
    """The server's one world: the loaded policy drives the robot until the user labels an action, which is
    then held (the paper's procedure) until the next label or until the user hands back to the policy.

    It starts with the last repaired version of the policy that the journal holds, if any."""

    def __init__(self, config: Config, store: DemoStore, base: PolicyVersion) -> None:
        self.config = config
        self.store = store
        self.lock = threading.RLock()
        self.base_id = base.id
        self.versions: list[PolicyVersion] = [base]
        self.playing = False
        self.speed = 1.0
        self._credit = 0.0  # fractional steps owed at speeds below 1
        self.job = RepairJob()
        self.notice = ""
        self.problems: list[str] = []  # what could not be resumed, for the command line to print
        self.checker = Checker(config.kind, config.seed, config.humans, config.check_trials, store.add_trials,
                               store.trials)
        self._resume(store.repaired(self.base_id))
        self.restart(config.trial)

    def _resume(self, records: list[Body]) -> None:
        """Rebuild the journalled repairs of this starting policy; the last one drives."""
        for rec in records:
            try:
                self.versions.append(compile_policy(self.config.policy_path, str(rec["text"]), str(rec["origin"])))
            except (TeachError, IdipscError) as exc:
                self.problems.append(f"the journalled policy of {rec['origin']} no longer checks "
                                     f"({getattr(exc, 'message', exc)}); resuming from the version before it")
                break
        if len(self.versions) > 1:
            last = records[len(self.versions) - 2]
            summary = last.get("summary")
            self.job = RepairJob("done", summary=dict(summary) if isinstance(summary, dict) else {},
                                 message=f"resumed: the policy of {self.policy.origin} (kept in the journal) drives")

    # -- the episode --------------------------------------------------------------------------------------
    @property
    def policy(self) -> PolicyVersion:
        return self.versions[-1]

    def restart(self, trial: int | None = None) -> None:
        """A fresh episode of trial `trial` (default: the current one), paused at its start."""
        with self.lock:
            if trial is not None:
                self.trial = trial
            c = self.config
            self.scenario = trial_scenario(c.kind, c.seed, self.trial, c.humans)
            self.world = World(self.scenario)
            self.episode = self.store.new_episode()
            self.action = ACTIONS[0]
            self.mem = controllers.Memory()
            self.hold: str | None = None
            self.history: list[_Rec] = []
            self.playing = False
            self._credit = 0.0

    @property
    def finished(self) -> str:
        w = self.world
        if w.reached:
            return "goal"
        if w.ticks >= round(self.scenario.time_limit / DT_PHYSICS):
            return "time"
        return ""

    def _step(self, label: str | None = None) -> tuple[int, dict[str, object]] | None:
        """One control step; the example it makes (step index, body), or None once the episode is over."""
        if self.finished:
            return None
        w = self.world
        obs = observe(w)
        if label is not None:
            nxt, source = label, SOURCE_LABEL
        elif self.hold is not None:
            nxt, source = self.hold, SOURCE_HOLD
        else:
            nxt, source = self.policy.step(self.action, obs.state), SOURCE_POLICY
        k = len(self.history)
        t = round(w.t, 6)
        self.history.append(_Rec(w.snapshot(), self.mem.copy(), self.hold, self.action, nxt, obs.state, source, t))
        body = example_body(self.episode, t, self.action, nxt, obs.state, source,
                            LABEL_WEIGHT if source == SOURCE_LABEL else 1.0)
        if label is not None:
            self.hold = label
        if nxt != self.action:
            self.mem = controllers.switch(nxt, w, obs)
            self.action = nxt
        before = w.collision_count
        w.step(controllers.command(self.action, w, obs, self.mem))
        if w.collision_count > before:
            # Stop at the moment it went wrong, so the user can rewind and show what to do instead.
            self.playing = False
            self.notice = f"collision at t={w.t:.1f} s: rewind and show what the robot should have done"
        return k, body

    def advance(self, n: int) -> int:
        """Run up to n steps; every one is journalled (as a policy or held-action example)."""
        if not 1 <= n <= MAX_STEPS_PER_REQUEST:
            raise TeachError(400, f"steps must be between 1 and {MAX_STEPS_PER_REQUEST}, not {n}")
        with self.lock:
            made: list[tuple[int, dict[str, object]]] = []
            for _ in range(n):
                before = self.world.collision_count
                ex = self._step()
                if ex is None:
                    self.playing = False
                    break
                made.append(ex)
                if self.world.collision_count > before:
                    break  # the rest of the request would run past the moment the user wants to see
            self.store.add(self.episode, made)
            return len(made)

    def tick(self) -> int:
        """One 0.1 s tick of the browser's clock: `speed` steps while playing (fractions accumulate)."""
        with self.lock:
            if not self.playing:
                return 0
            self._credit += self.speed
            n = int(self._credit)
            self._credit -= n
            return self.advance(n) if n else 0

    def set_playing(self, playing: bool) -> None:
        with self.lock:
            if playing and self.finished:
                raise TeachError(409, "the episode is over: restart it or take the next trial")
            if playing:
                self.notice = ""
            self.playing = playing

    def set_speed(self, speed: float) -> None:
        if speed not in SPEEDS:
            raise TeachError(400, f"speed must be one of {', '.join(f'{s:g}' for s in SPEEDS)}, not {speed:g}")
        with self.lock:
            self.speed = speed

    def window(self) -> tuple[int, int]:
        n = len(self.history)
        return max(0, n - REWIND_STEPS), n

    def rewind(self, step: int) -> None:
        """Back to the moment before step `step` (within the last 10 s); later examples are taken back."""
        with self.lock:
            lo, hi = self.window()
            if not lo <= step <= hi:
                raise TeachError(400, f"step {step} is outside the rewind window {lo}..{hi} (the last 10 s)")
            self.playing = False
            self.notice = ""
            if step == hi:
                return
            rec = self.history[step]
            self.world.restore(rec.snap)
            self.mem = rec.mem.copy()
            self.action = rec.prev
            self.hold = rec.hold
            del self.history[step:]
            self.store.cut(self.episode, step)

    def label(self, action: str) -> None:
        """"From here the robot should have done `action`": the example ⟨current, state now, action⟩, and
        the world goes on with `action` held."""
        if action not in ACTIONS:
            raise TeachError(400, f"unknown action {action!r}; the actions are {', '.join(ACTIONS)}")
        with self.lock:
            if self.playing:
                raise TeachError(409, "pause first: a label belongs to the moment on screen")
            ex = self._step(label=action)
            if ex is None:
                raise TeachError(409, "the episode is over: rewind or restart to label")
            self.store.add(self.episode, [ex])

    def release(self) -> None:
        """Hand the robot back to the policy (steps are then the policy's choices)."""
        with self.lock:
            self.hold = None

    # -- repair -------------------------------------------------------------------------------------------
    def start_repair(self) -> None:
        with self.lock:
            if self.job.state == "running":
                raise TeachError(409, "a repair is already running")
            examples = self.store.examples()
            if examples is None:
                raise TeachError(409, "no demonstrations yet: let the robot run or label an action first")
            self.playing = False
            self.job = RepairJob("running", "repair", time.monotonic(), examples=len(examples))
            base = self.policy
        job = self.job
        thread = threading.Thread(target=self._repair, args=(job, base, examples), daemon=True,
                                  name="idipsc-teach-repair")
        thread.start()

    def _repair(self, job: RepairJob, base: PolicyVersion, examples: Any) -> None:
        from idipsc.synth.idips import Options, repair  # z3 and the synthesizer only when repairing

        c = self.config
        try:
            # the session's first policy is what the repairs started from: later repairs may drop what earlier
            # ones added, never what the user brought (Options.origin)
            res = repair(c.policy_path, base.text, examples, None,
                         Options(min_score=c.min_score, timeout=c.repair_timeout, features=c.features,
                                 origin=self.versions[0].text))
            summary: dict[str, Any] = {
                "diff": res.diff,
                "before": _loc(res.before),
                "after": _loc(res.after),
                "reached": res.reached,
                "timed_out": res.timed_out,
                "changes": [f"{ch.kind} {ch.source} → {ch.target}: {ch.before:.3f} → {ch.after:.3f} {ch.detail}"
                            for ch in res.changes],
                "notes": list(res.notes),
            }
            changed = res.text != base.text
            job.stage = "compile"
            new = compile_policy(c.policy_path, res.text, f"repair {len(self.versions)}") if changed else None
        except (IdipscError, TeachError, ValueError) as exc:
            self._fail(job, getattr(exc, "message", None) or str(exc))
            return
        except Exception as exc:  # a bug in repair must not leave the page waiting forever
            self._fail(job, f"internal error in repair ({type(exc).__name__}: {exc}); the policy is unchanged")
            return
        summary["check_before"] = self.checker.request(base.id, base.step)
        if new is not None:
            summary["check_after"] = self.checker.request(new.id, new.step)
        with self.lock:
            job.summary = summary
            job.finished = time.monotonic()
            if new is None:
                job.message = "the policy already agrees with the demonstrations: nothing to change"
            else:
                try:
                    self.store.add_policy(self.base_id, new.origin, new.text, summary)
                except OSError as exc:  # the repair still drives; only a restart would lose it
                    self.notice = f"could not journal the repair ({exc}): Save it before stopping the server"
                self.versions.append(new)
                job.message = "repaired: the new policy drives the same trial from the start"
                self.restart()
            job.state = "done"

    def _fail(self, job: RepairJob, message: str) -> None:
        with self.lock:
            job.state, job.finished, job.message = "failed", time.monotonic(), message

    def undo(self) -> None:
        with self.lock:
            if self.job.state == "running":
                raise TeachError(409, "a repair is running; undo once it is done")
            if len(self.versions) < 2:
                raise TeachError(409, "nothing to undo: this is the policy the server started with")
            self.store.undo_policy(self.base_id)
            self.versions.pop()
            self.job = RepairJob("idle", message="repair undone: the previous policy drives again")
            self.restart()

    def save(self) -> dict[str, object]:
        """Write the current policy to the output file and every demonstration to the demos file."""
        with self.lock:
            write_atomic(self.config.policy_out, self.policy.text)
            n = self.store.save()
            return {"policy": str(self.config.policy_out), "demos": str(self.store.demos), "examples": n}

    # -- what the page shows ------------------------------------------------------------------------------
    def _labels(self) -> list[dict[str, object]]:
        out: list[dict[str, object]] = []
        for b in self.store.labelled(SOURCE_LABEL):
            prev, state = str(b["prev"]), b["state"]
            assert isinstance(state, dict)
            out.append({"episode": b["episode"], "t": b["t"], "prev": prev, "next": b["next"],
                        "now": self.policy.step(prev, state)})
        return out

    def _timeline(self) -> list[list[object]]:
        """The episode's steps as runs of one action and source: [action, first, end, source]."""
        runs: list[list[object]] = []
        for k, rec in enumerate(self.history):
            if runs and runs[-1][0] == rec.next and runs[-1][3] == rec.source != SOURCE_LABEL:
                runs[-1][2] = k + 1
            else:
                runs.append([rec.next, k, k + 1, rec.source])
        return runs

    def frame(self, step: int) -> dict[str, object]:
        """What the world looked like just before step `step` (within the rewind window): a preview."""
        with self.lock:
            lo, hi = self.window()
            if not lo <= step <= hi:
                raise TeachError(400, f"step {step} is outside the rewind window {lo}..{hi} (the last 10 s)")
            if step == hi:
                return {"step": step, **_frame(self.world.snapshot(), self.world.door_x), "action": self.action,
                        "hold": self.hold}
            rec = self.history[step]
            return {"step": step, **_frame(rec.snap, self.world.door_x), "action": rec.prev, "hold": rec.hold}

    def _repair_view(self) -> dict[str, object]:
        job = self.job
        elapsed = (job.finished or time.monotonic()) - job.started if job.started else 0.0
        checks = {k: self.checker.view(str(job.summary.get(k, ""))) for k in ("check_before", "check_after")}
        return {"state": job.state, "stage": job.stage, "stages": [list(s) for s in STAGES],
                "elapsed": round(elapsed, 1), "timeout": self.config.repair_timeout, "examples": job.examples,
                "message": job.message, **job.summary, **checks, "check_trials": self.config.check_trials,
                "check_first": HELDOUT_FIRST, "check_stride": HELDOUT_STRIDE}

    def view(self) -> dict[str, object]:
        with self.lock:
            w = self.world
            lo, hi = self.window()
            return {
                "step": hi, "window": [lo, hi], "episode": self.episode,
                "trial": self.trial, "seed": self.config.seed, "kind": self.config.kind,
                "scenario": self.scenario.describe(), "action": self.action, "hold": self.hold,
                "playing": self.playing, "speed": self.speed, "speeds": list(SPEEDS), "finished": self.finished,
                "notice": self.notice, "collisions": w.collision_count, "actions": list(ACTIONS),
                "hall": {"length": LENGTH, "width": WIDTH},
                **_frame(w.snapshot(), w.door_x),
                "goal": [float(x) for x in w.goal],
                "timeline": self._timeline(), "time_limit": self.scenario.time_limit,
                "demos": self.store.count(), "labels": self._labels(),
                "policy": {"origin": self.policy.origin, "versions": len(self.versions), "text": self.policy.text,
                           "id": self.policy.id},
                "repair": self._repair_view(),
            }


def _frame(snap: Snapshot, door_x: float | None) -> dict[str, object]:
    """The drawing of one moment: time, robot, humans (position and velocity) and the door."""
    humans = [[*map(float, p), *map(float, v)] for p, v in
              zip(snap.human_pos.tolist(), snap.human_vel.tolist(), strict=True)]
    pos = [float(x) for x in snap.robot_pos]
    robot = {"pos": pos, "vel": [float(x) for x in snap.robot_vel], "heading": snap.heading}
    door = None
    if door_x is not None:
        door = {"x": door_x, "closed": snap.door_closed, "dist": round(abs(float(door_x) - pos[0]), 3)}
    return {"t": round(snap.ticks * DT_PHYSICS, 3), "robot": robot, "humans": humans, "door": door}
