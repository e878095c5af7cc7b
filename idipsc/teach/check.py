"""Does the repair generalize? A policy's success on trials the session never shows, run in the background.

A repair is fitted to the few trials the user taught; only trials it never saw say whether it learnt the
situation (a closed door ahead) or the accidents of those trials (where the robot happened to be).
"""

from __future__ import annotations

import contextlib
import queue
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from idipsc.sim.runner import PolicyError, run_trial
from idipsc.sim.scenarios import Kind, trial_scenario

# The page and --trial only reach trials 0..999999 of the series, so these are never shown. A stride of 3
# spreads ten of them over every human count and every lane pair (40 configurations, 8 lane pairs).
HELDOUT_FIRST = 1_000_000
HELDOUT_STRIDE = 3
MAX_SHOWN_TRIAL = HELDOUT_FIRST - 1

StepFn = Callable[[str, Mapping[str, object]], str]
Record = Callable[[str, Mapping[str, object]], None]


def heldout_trials(n: int) -> list[int]:
    return [HELDOUT_FIRST + HELDOUT_STRIDE * k for k in range(n)]


@dataclass
class CheckRun:
    """One policy's check: how far it got and what it found."""

    total: int
    state: str = "queued"  # queued | running | done | failed
    done: int = 0
    successes: int = 0
    reached: int = 0
    door_collisions: int = 0
    message: str = ""

    def view(self) -> dict[str, object]:
        return {"state": self.state, "total": self.total, "done": self.done, "successes": self.successes,
                "reached": self.reached, "door_collisions": self.door_collisions, "message": self.message}


class Checker:
    """Runs checks one policy at a time in a daemon thread, so requests of the page are never held up by one.

    Results are kept by policy text (and persisted through `record`), so the policy before a repair, which
    is usually the one after the previous repair, runs once.
    """

    def __init__(self, kind: Kind, seed: int, humans: int | None, n: int, record: Record | None = None,
                 known: Mapping[str, Mapping[str, object]] | None = None) -> None:
        self.kind, self.seed, self.humans, self.n = kind, seed, humans, n
        self._record = record
        self._runs: dict[str, CheckRun] = {}
        self._lock = threading.Lock()
        self._queue: queue.Queue[tuple[str, StepFn]] = queue.Queue()
        self._thread: threading.Thread | None = None
        for key, rec in (known or {}).items():
            run = _from_record(rec)
            if run is not None:
                self._runs[key] = run

    def key(self, policy_id: str) -> str:
        """What a result depends on: the policy and the held-out trials."""
        return f"{policy_id}:{self.kind}:{self.seed}:{self.humans}:{self.n}"

    def request(self, policy_id: str, step: StepFn) -> str:
        """Queue a check of this policy unless one exists; its key."""
        key = self.key(policy_id)
        with self._lock:
            if self.n <= 0 or key in self._runs:
                return key
            self._runs[key] = CheckRun(self.n)
            if self._thread is None:
                self._thread = threading.Thread(target=self._work, daemon=True, name="idipsc-teach-check")
                self._thread.start()
        self._queue.put((key, step))
        return key

    def view(self, key: str | None) -> dict[str, object] | None:
        with self._lock:
            run = self._runs.get(key) if key else None
            return None if run is None else run.view()

    def _work(self) -> None:
        while True:
            key, step = self._queue.get()
            self._run(key, step)

    def _run(self, key: str, step: StepFn) -> None:
        run = self._runs[key]
        with self._lock:
            run.state = "running"
        try:
            for trial in heldout_trials(self.n):
                scenario = trial_scenario(self.kind, self.seed, trial, self.humans)
                res = run_trial(step, scenario, trial=trial, seed=self.seed).result
                with self._lock:
                    run.done += 1
                    run.successes += res.success
                    run.reached += res.reached
                    run.door_collisions += res.door_collisions > 0
        except (PolicyError, ValueError) as exc:
            with self._lock:
                run.state, run.message = "failed", str(exc)
            return
        except Exception as exc:  # a bug here must not kill the thread every later check waits on
            with self._lock:
                run.state, run.message = "failed", f"internal error: {type(exc).__name__}: {exc}"
            return
        with self._lock:
            run.state = "done"
            result = run.view()
        if self._record is not None:
            with contextlib.suppress(OSError):  # the result is still shown; a restart would run it again
                self._record(key, result)


def _from_record(rec: Mapping[str, object]) -> CheckRun | None:
    """A finished check from its journal line (None if the line is not one)."""
    try:
        fields = {k: int(rec[k]) for k in ("total", "done", "successes", "reached", "door_collisions")}  # type: ignore[call-overload]
    except (KeyError, TypeError, ValueError):
        return None
    return CheckRun(state="done", **fields)
