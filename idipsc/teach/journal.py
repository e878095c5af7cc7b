"""The teaching session's journal: demonstrations, repairs and trial checks, fsynced as they happen.

The demonstrations in it become a finished MCAP file; the repaired policies stay in it, so that a
restarted server resumes with the last one.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import threading
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import numpy as np

from idipsc.demos.examples import Examples, concat
from idipsc.demos.mcap_format import read_mcap, write_mcap
from idipsc.demos.validate import Problem, collect, parse_record
from idipsc.diagnostics import InputFileError
from idipsc.domain import Domain
from idipsc.fileio import write_atomic

# The journal is a log of operations, not of examples: rewinding takes back steps the user had let run,
# so "cut" lines remove what "add" lines put in. Replaying the log gives exactly the examples shown.
# Version 2 adds "policy" (a repair's text), "undo" and "trials" (a generalization check) lines.
JOURNAL_FORMAT = "idips.teach-journal/2"
READABLE_FORMATS = frozenset({"idips.teach-journal/1", JOURNAL_FORMAT})

Body = dict[str, object]


def journal_path(demos: Path) -> Path:
    """Where the journal of demonstrations bound for `demos` lives: beside it, a hidden file."""
    return demos.with_name(f".{demos.name}.journal")


def text_id(text: str) -> str:
    """A policy text's identity in the journal (repairs are filed under the policy they started from)."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:20]


@dataclass
class Journal:
    """What a journal file holds once replayed, and what was wrong with it (one message per bad line)."""

    bodies: list[Body] = field(default_factory=list)
    policies: dict[str, list[Body]] = field(default_factory=dict)  # starting policy's id → repaired versions
    trials: dict[str, Body] = field(default_factory=dict)  # check key → a generalization check's result
    problems: list[str] = field(default_factory=list)


def _lines(path: Path) -> Iterable[tuple[int, object | None, str]]:
    """(line number, parsed value or None, why not) for every non-blank line of the file."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except FileNotFoundError:
        return
    lines = text.split("\n")
    for no, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            yield no, json.loads(line, parse_constant=_no_constant), ""
        except RecursionError:
            yield no, None, "nested too deeply"
        except ValueError as exc:
            # The only place a kill can leave half a line is the end: it was never fsynced, so nothing the
            # user was told is kept is lost with it.
            torn = no == len(lines) and not text.endswith("\n")
            yield no, None, "cut off by a kill in the middle of writing it" if torn else f"not JSON ({exc})"


def _no_constant(name: str) -> object:
    raise ValueError(f"{name} is not a number JSON allows")


def _body_problem(body: object, domain: Domain, actions: Mapping[str, int]) -> str | None:
    """Why an "add" line's example could not be used, or None (the checks `idipsc check` applies)."""
    try:
        parse_record(body, domain, actions)
        json.dumps(body, allow_nan=False)  # 1e999 parses as infinity: no example may hold one
    except Problem as p:
        return p.message
    except ValueError:
        return "a value in it is not a finite number"
    return None


class _Replay:
    """Applies one journal line after another to a `Journal`."""

    def __init__(self, domain: Domain) -> None:
        self.domain = domain
        self.actions = {a: i for i, a in enumerate(domain.actions)}
        self.kept: dict[tuple[int, int], Body] = {}
        self.out = Journal()

    def line(self, rec: dict[str, object]) -> str | None:
        """Apply one line; why it was skipped, or None."""
        if "format" in rec:
            fmt = rec["format"]
            return None if fmt in READABLE_FORMATS else f"unknown journal format {fmt!r}"
        op = rec.get("op")
        if op in ("add", "cut"):
            return self._example(op, rec)
        if op == "policy":
            base, text, origin = rec.get("base"), rec.get("text"), rec.get("origin")
            if not (isinstance(base, str) and isinstance(text, str) and isinstance(origin, str)):
                return "a policy line needs the strings 'base', 'text' and 'origin'"
            self.out.policies.setdefault(base, []).append(rec)
            return None
        if op == "undo":
            stack = self.out.policies.get(str(rec.get("base")))
            if not stack:
                return "an undo without a repair to undo"
            stack.pop()
            return None
        if op == "trials":
            key = rec.get("key")
            if not isinstance(key, str):
                return "a trials line needs the string 'key'"
            self.out.trials[key] = rec
            return None
        return f"unknown operation {op!r}"

    def _example(self, op: object, rec: dict[str, object]) -> str | None:
        episode, step = rec.get("episode"), rec.get("step")
        if not isinstance(episode, int) or not isinstance(step, int):
            return "'episode' and 'step' must be integers"
        if op == "cut":
            for key in [k for k in self.kept if k[0] == episode and k[1] >= step]:
                del self.kept[key]
            return None
        body = rec.get("body")
        why = _body_problem(body, self.domain, self.actions)
        if why is not None:
            return f"its example is unusable: {why}"
        assert isinstance(body, dict)
        self.kept[(episode, step)] = body
        return None


def read_journal(path: Path, domain: Domain) -> Journal:
    """Replay a journal; a bad line is skipped and reported with its number, never fatal."""
    rp = _Replay(domain)
    for no, rec, why in _lines(path):
        if rec is not None and not isinstance(rec, dict):
            why = "not a JSON object"
        elif isinstance(rec, dict):
            why = rp.line(rec) or ""
        if why:
            rp.out.problems.append(f"{path}: line {no} skipped: {why}")
    rp.out.bodies = list(rp.kept.values())
    return rp.out


def replay(path: Path, domain: Domain) -> list[Body]:
    """The example bodies a journal holds after its cuts, in the order they were given."""
    return read_journal(path, domain).bodies


def examples_of(bodies: Iterable[Body], domain: Domain, origin: str) -> Examples | None:
    """Example bodies (DEMOS.md messages) as Examples, through the project's record checks."""
    records = [(k + 1, body, 0.0) for k, body in enumerate(bodies)]
    if not records:
        return None
    return collect(records, domain, origin, "journal entry", salvage=False, notes=None)


def _header(domain: Domain) -> str:
    return json.dumps({"format": JOURNAL_FORMAT, "domain": domain.name}) + "\n"


def _rewrite(journal: Path, domain: Domain, policies: Mapping[str, list[Body]], trials: Mapping[str, Body]) -> None:
    """The journal once its demonstrations are in the demos file: only the repairs and checks (or nothing)."""
    records = [r for stack in policies.values() for r in stack] + list(trials.values())
    if not records:
        journal.unlink(missing_ok=True)
        return
    lines = [json.dumps(r, separators=(",", ":"), allow_nan=False) + "\n" for r in records]
    write_atomic(journal, _header(domain) + "".join(lines))


def _already_in(prior: Examples | None, mine: Examples) -> bool:
    """Whether the demos file already ends with the journal's examples: a server stopped between writing
    the demos file and rewriting its journal, which must not add them twice."""
    n = len(mine)
    if prior is None or len(prior) < n:
        return False
    tail = slice(len(prior) - n, len(prior))
    return all(np.array_equal(getattr(prior, a)[tail], getattr(mine, a)) for a in ("episode", "t", "prev", "next"))


@dataclass
class Recovery:
    examples: int = 0  # demonstrations folded into the demos file just now
    problems: list[str] = field(default_factory=list)


def recover(demos: Path, domain: Domain) -> Recovery:
    """Fold the demonstrations of a journal left by a stopped server into the demos file.

    The demos file is rewritten as its own examples plus the journal's (atomically), and only then is the
    journal rewritten to hold just its repairs, so a crash during recovery loses nothing either.
    """
    journal = journal_path(demos)
    if not journal.exists():
        return Recovery()
    j = read_journal(journal, domain)
    out = Recovery(problems=list(j.problems))
    try:
        mine = examples_of(j.bodies, domain, str(journal))
    except InputFileError as exc:
        aside = journal.with_name(f"{journal.name}.unreadable-{time.strftime('%Y%m%d-%H%M%S')}")
        shutil.copyfile(journal, aside)
        out.problems.append(f"{exc}; its demonstrations are not used (the journal is kept as {aside})")
        mine = None
    if mine is not None:
        prior = read_mcap(demos, domain) if demos.exists() else None
        if _already_in(prior, mine):
            out.problems.append(f"{journal}: its demonstrations are already in {demos}; not added twice")
        else:
            write_mcap(demos, mine if prior is None or not len(prior) else concat([prior, mine]))
            out.examples = len(mine)
    _rewrite(journal, domain, j.policies, j.trials)
    return out


class DemoStore:
    """All demonstrations of a teaching server (those already in the demos file, and the session's), and
    the journal of its repairs.

    Invariant: the demos file plus the journal always hold everything shown and every repair; Save writes
    the demonstrations to the demos file and leaves only the repairs in the journal.
    """

    def __init__(self, demos: Path, domain: Domain) -> None:
        self.demos = demos
        self.domain = domain
        self.journal = journal_path(demos)
        # A journal left by a server that was stopped: its examples join the demos file before anything else.
        rec = recover(demos, domain)
        self.recovered = rec.examples
        self.problems = rec.problems
        left = read_journal(self.journal, domain)  # only repairs and checks remain, all of them good
        self.policies = left.policies
        self.trials = left.trials
        self.prior: Examples | None = read_mcap(demos, domain) if demos.exists() else None
        self._lock = threading.Lock()
        self._session: dict[tuple[int, int], Body] = {}
        self._next_episode = 0 if self.prior is None or not len(self.prior) else int(self.prior.episode.max()) + 1
        self._file: IO[str] | None = None

    # -- episodes ------------------------------------------------------------------------------------------
    def new_episode(self) -> int:
        with self._lock:
            e = self._next_episode
            self._next_episode += 1
            return e

    # -- writing ------------------------------------------------------------------------------------------
    def _write(self, records: list[Body]) -> None:
        if self._file is None:
            self._file = open(self.journal, "a", encoding="utf-8")  # noqa: SIM115 - kept open for the session
            if self._file.tell() == 0:
                self._file.write(_header(self.domain))
        for rec in records:
            self._file.write(json.dumps(rec, separators=(",", ":"), allow_nan=False) + "\n")
        self._file.flush()
        # fsync per request, not per line: a request's steps are one decision of the user.
        os.fsync(self._file.fileno())

    def add(self, episode: int, steps: Iterable[tuple[int, Body]]) -> None:
        """Journal the examples of `episode` at these step indices (durable when this returns)."""
        items = list(steps)
        if not items:
            return
        with self._lock:
            self._write([{"op": "add", "episode": episode, "step": k, "body": b} for k, b in items])
            for k, b in items:
                self._session[(episode, k)] = b

    def cut(self, episode: int, step: int) -> None:
        """Take back the examples of `episode` from `step` on (a rewind)."""
        with self._lock:
            gone = [k for k in self._session if k[0] == episode and k[1] >= step]
            if not gone:
                return
            self._write([{"op": "cut", "episode": episode, "step": step}])
            for k in gone:
                del self._session[k]

    def add_policy(self, base: str, origin: str, text: str, summary: Mapping[str, object]) -> None:
        """Journal a repaired policy (durable when this returns), filed under its starting policy's id."""
        rec: Body = {"op": "policy", "base": base, "origin": origin, "text": text, "summary": dict(summary)}
        with self._lock:
            self._write([rec])
            self.policies.setdefault(base, []).append(rec)

    def undo_policy(self, base: str) -> None:
        with self._lock:
            self._write([{"op": "undo", "base": base}])
            stack = self.policies.get(base)
            if stack:
                stack.pop()

    def add_trials(self, key: str, result: Mapping[str, object]) -> None:
        rec: Body = {"op": "trials", "key": key, **result}
        with self._lock:
            self._write([rec])
            self.trials[key] = rec

    # -- reading ------------------------------------------------------------------------------------------
    def repaired(self, base: str) -> list[Body]:
        """The repaired versions of the policy with id `base`, oldest first."""
        with self._lock:
            return list(self.policies.get(base, ()))

    def session_count(self) -> int:
        with self._lock:
            return len(self._session)

    def bodies(self) -> list[Body]:
        with self._lock:
            return list(self._session.values())

    def examples(self) -> Examples | None:
        """Every demonstration so far: the demos file's, then the session's."""
        mine = examples_of(self.bodies(), self.domain, str(self.journal))
        parts = [p for p in (self.prior, mine) if p is not None and len(p)]
        if not parts:
            return None
        return parts[0] if len(parts) == 1 else concat(parts)

    def labelled(self, source: str) -> list[Body]:
        """The examples of one source (the user's labels), from the demos file and the session."""
        out: list[Body] = []
        prior = self.prior
        if prior is not None:
            acts = prior.domain.actions
            out += [example_body(int(prior.episode[i]), float(prior.t[i]), acts[prior.prev[i]], acts[prior.next[i]],
                                 prior.state(i), source) for i, s in enumerate(prior.source) if s == source]
        return out + [b for b in self.bodies() if b.get("source") == source]

    def count(self) -> int:
        return (len(self.prior) if self.prior is not None else 0) + self.session_count()

    # -- saving -------------------------------------------------------------------------------------------
    def save(self) -> int:
        """Write every demonstration to the demos file (atomically); the journal keeps only the repairs."""
        ex = self.examples()
        if ex is not None:
            write_mcap(self.demos, ex)
        with self._lock:
            if ex is not None:
                self.prior = ex
            self._session.clear()
            self._close()
            _rewrite(self.journal, self.domain, self.policies, self.trials)
        return 0 if ex is None else len(ex)

    def _close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def close(self) -> None:
        with self._lock:
            self._close()


def example_body(
    episode: int, t: float, prev: str, nxt: str, state: Mapping[str, object], source: str, weight: float = 1.0
) -> Body:
    """One DEMOS.md message body."""
    body: Body = {"episode": episode, "t": t, "prev": prev, "next": nxt, "state": dict(state), "source": source}
    if weight != 1.0:
        body["weight"] = weight
    return body
