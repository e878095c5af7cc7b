"""The teaching session's demonstrations: an fsynced JSONL journal, turned into a finished MCAP file."""

from __future__ import annotations

import json
import os
import threading
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import IO

from idipsc.demos.examples import Examples, concat
from idipsc.demos.mcap_format import read_mcap, write_mcap
from idipsc.demos.validate import collect
from idipsc.domain import Domain

# The journal is a log of operations, not of examples: rewinding takes back steps the user had let run,
# so "cut" lines remove what "add" lines put in. Replaying the log gives exactly the examples shown.
JOURNAL_FORMAT = "idips.teach-journal/1"

Body = dict[str, object]


def journal_path(demos: Path) -> Path:
    """Where the journal of demonstrations bound for `demos` lives: beside it, a hidden file."""
    return demos.with_name(f".{demos.name}.journal")


def _parse_lines(path: Path) -> list[dict[str, object]]:
    """The journal's records; a last line torn by a kill mid-write is dropped (it was never fsynced)."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except FileNotFoundError:
        return []
    out: list[dict[str, object]] = []
    lines = text.split("\n")
    for no, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except ValueError:
            if no >= len(lines) - 2:  # the torn tail: the only place a crash can leave half a line
                break
            raise ValueError(f"{path}: line {no + 1} of the journal is not JSON") from None
        if isinstance(rec, dict):
            out.append(rec)
    return out


def replay(path: Path) -> list[Body]:
    """The example bodies a journal holds after its cuts, in the order they were given."""
    kept: dict[tuple[int, int], Body] = {}
    for rec in _parse_lines(path):
        op = rec.get("op")
        episode, step = rec.get("episode"), rec.get("step")
        if not isinstance(episode, int) or not isinstance(step, int):
            continue
        if op == "add" and isinstance(rec.get("body"), dict):
            body = rec["body"]
            assert isinstance(body, dict)
            kept[(episode, step)] = body
        elif op == "cut":
            for key in [k for k in kept if k[0] == episode and k[1] >= step]:
                del kept[key]
    return list(kept.values())


def examples_of(bodies: Iterable[Body], domain: Domain, origin: str) -> Examples | None:
    """Example bodies (DEMOS.md messages) as Examples, through the project's record checks."""
    records = [(k + 1, body, 0.0) for k, body in enumerate(bodies)]
    if not records:
        return None
    return collect(records, domain, origin, "journal entry", salvage=False, notes=None)


class DemoStore:
    """All demonstrations of a teaching server: those already in the demos file, and the session's.

    Invariant: the demos file plus the journal always hold everything shown; Save writes the union to
    the demos file and starts an empty journal.
    """

    def __init__(self, demos: Path, domain: Domain) -> None:
        self.demos = demos
        self.domain = domain
        self.journal = journal_path(demos)
        # A journal left by a server that was killed: its examples join the demos file before anything else.
        self.recovered = recover(demos, domain)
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
    def _write(self, records: list[dict[str, object]]) -> None:
        if self._file is None:
            self._file = open(self.journal, "a", encoding="utf-8")  # noqa: SIM115 - kept open for the session
            if self._file.tell() == 0:
                self._file.write(json.dumps({"format": JOURNAL_FORMAT, "domain": self.domain.name}) + "\n")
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

    # -- reading ------------------------------------------------------------------------------------------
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
        """Write every demonstration to the demos file (atomically) and start an empty journal."""
        ex = self.examples()
        if ex is None:
            return 0
        write_mcap(self.demos, ex)
        with self._lock:
            self.prior = ex
            self._session.clear()
            if self._file is not None:
                self._file.close()
                self._file = None
            self.journal.unlink(missing_ok=True)
        return len(ex)

    def close(self) -> None:
        with self._lock:
            if self._file is not None:
                self._file.close()
                self._file = None


def recover(demos: Path, domain: Domain) -> int:
    """Fold a journal left by a killed server into the demos file; the number of examples it held.

    The demos file is rewritten as its own examples plus the journal's (atomically), and only then is
    the journal removed, so a crash during recovery loses nothing either.
    """
    journal = journal_path(demos)
    if not journal.exists():
        return 0
    bodies = replay(journal)
    mine = examples_of(bodies, domain, str(journal))
    if mine is not None:
        prior = read_mcap(demos, domain) if demos.exists() else None
        write_mcap(demos, mine if prior is None or not len(prior) else concat([prior, mine]))
    journal.unlink()
    return 0 if mine is None else len(mine)


def example_body(
    episode: int, t: float, prev: str, nxt: str, state: Mapping[str, object], source: str, weight: float = 1.0
) -> Body:
    """One DEMOS.md message body."""
    body: Body = {"episode": episode, "t": t, "prev": prev, "next": nxt, "state": dict(state), "source": source}
    if weight != 1.0:
        body["weight"] = weight
    return body
