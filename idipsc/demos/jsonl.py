"""Demonstrations as JSON lines: one DEMOS.md message body per line, for hand-written tests and edits."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

import numpy as np

from idipsc.demos.examples import Examples
from idipsc.demos.mcap_format import check_writable
from idipsc.demos.schema import FORMAT, SchemaError, demo_schema, domain_from_schema
from idipsc.demos.validate import (
    DEFAULT_DT,
    Collector,
    ColumnBuffer,
    NewActions,
    Problem,
    conform,
    describe_value,
    empty_columns,
    finish,
    input_error,
    where_of,
)
from idipsc.diagnostics import Diagnostic, InputFileError, Severity
from idipsc.domain import Domain, InputKind, InputSpec
from idipsc.fileio import open_atomic

# A file written by idipsc starts with one header line, `{"idips": {"format": ..., "domain": ..., "schema":
# ...}}`, so that it can be read back without a policy; hand-written files may leave it out, and are then
# read with the policy's domain, or (without one) with a domain inferred from the first record: inputs in
# its key order, kinds from the JSON shapes, no units.
HEADER_KEY = "idips"
_BATCH = 2048  # lines parsed, checked and turned into columns at a time


def _header_line(d: Domain) -> str:
    return json.dumps({HEADER_KEY: {"format": FORMAT, "domain": d.name, "schema": demo_schema(d)}},
                      separators=(",", ":"))


def _record_lines(examples: Examples) -> Iterator[str]:
    d = examples.domain
    for i in range(len(examples)):
        body: dict[str, object] = {"episode": int(examples.episode[i]), "t": float(examples.t[i]),
                                   "prev": d.actions[examples.prev[i]], "next": d.actions[examples.next[i]],
                                   "state": examples.state(i)}
        if examples.weight[i] != 1.0:
            body["weight"] = float(examples.weight[i])
        if examples.source[i]:
            body["source"] = examples.source[i]
        if examples.extra and examples.extra[i]:
            body.update({k: v for k, v in examples.extra[i].items() if k not in body})
        yield json.dumps(body, separators=(",", ":"), allow_nan=False)


def jsonl_text(examples: Examples) -> str:
    """The file's text: the header line, then one compact JSON object per example."""
    check_writable(examples)
    return "\n".join([_header_line(examples.domain), *_record_lines(examples)]) + "\n"


def write_jsonl(path: str | Path, examples: Examples) -> None:
    """Write demonstrations as JSON lines, atomically, a batch of lines at a time (a million examples are
    half a gigabyte of text, which need not be in memory at once)."""
    check_writable(examples)
    with open_atomic(path) as f:
        f.write((_header_line(examples.domain) + "\n").encode("utf-8"))
        batch: list[str] = []
        for line in _record_lines(examples):
            batch.append(line)
            if len(batch) == _BATCH:
                f.write(("\n".join(batch) + "\n").encode("utf-8"))
                batch = []
        if batch:
            f.write(("\n".join(batch) + "\n").encode("utf-8"))


def _kind_of(value: object) -> tuple[InputKind, int | None] | None:
    def scalar(v: object) -> InputKind | None:
        if isinstance(v, bool):
            return "bool"
        if isinstance(v, (int, float)):
            return "num"
        if isinstance(v, list) and len(v) == 2 and all(scalar(x) == "num" for x in v):
            return "vec"
        return None

    k = scalar(value)
    if k is not None:
        return k, None
    if isinstance(value, list) and value:
        kinds = {scalar(v) for v in value}
        if len(kinds) == 1 and None not in kinds:
            return kinds.pop(), len(value)  # type: ignore[return-value]
    return None


def infer_inputs(no: int, first: object, file: str) -> tuple[InputSpec, ...]:
    """The inputs of a header-less file read without a policy: from the first record's state."""
    state = first.get("state") if isinstance(first, dict) else None
    if not isinstance(state, dict):
        raise input_error(file, "the first record has no 'state' object", unit="line", number=no,
                          hint="each line is one message body of DEMOS.md")
    inputs = []
    for name, value in state.items():
        kind = _kind_of(value)
        if kind is None:
            raise input_error(file, f"cannot tell the kind of input {name} from its value {describe_value(value)}",
                              unit="line", number=no, hint="give the policy the demonstrations are for")
        inputs.append(InputSpec(name, kind[0], size=kind[1]))
    return tuple(inputs)


def _header_domain(file: str, no: int, head: dict[str, object]) -> Domain:
    info = head[HEADER_KEY]
    version = info.get("format") if isinstance(info, dict) else None
    if version != FORMAT:
        raise input_error(file, f"unsupported demonstration format {describe_value(version)}; this idipsc reads "
                                f"{FORMAT!r}", unit="line", number=no)
    assert isinstance(info, dict)
    try:
        return domain_from_schema(json.dumps(info.get("schema")), info.get("domain"))
    except SchemaError as exc:
        raise input_error(file, f"bad header schema: {exc}", unit="line", number=no) from None


def _is_header(rec: object) -> bool:
    return isinstance(rec, dict) and HEADER_KEY in rec


class _Recordings:
    """The recordings of one file: a header line after records starts another (`cat a.jsonl b.jsonl`).
    Their episode numbers would collide, so each later recording's episodes are renumbered after the
    highest so far, in the order they first appear."""

    def __init__(self) -> None:
        self.header_lines: list[int] = []
        self.highest: int | None = None
        self._map: dict[int, int] | None = None  # the current recording's renumbering (None: the first)
        self._base = 0

    def start(self, no: int) -> None:
        self.header_lines.append(no)
        if self.highest is not None:  # records came before: another recording
            self._map, self._base = {}, self.highest + 1

    def episode(self, e: int) -> int:
        if self._map is not None:
            e = self._map.setdefault(e, self._base + len(self._map))
            if e >= 2**63:
                raise Problem("the episodes of the file's recordings cannot be renumbered apart: their numbers "
                              "run past the largest integer", "keep each recording in its own file")
        self.highest = e if self.highest is None else max(self.highest, e)
        return e

    def note(self, file: str) -> Diagnostic | None:
        if len(self.header_lines) < 2 or self._map is None:
            return None
        lines = ", ".join(str(n) for n in self.header_lines)
        return Diagnostic("bad-demos", f"the file joins {len(self.header_lines)} recordings (header lines at "
                                       f"lines {lines}); the episodes of each after the first are renumbered "
                                       "to follow the ones before, so that they stay apart", None,
                          severity=Severity.WARNING, location=file)


class _Reader:
    """Reads a JSON-lines file a batch of lines at a time: only the columns of the examples are kept, never
    the parsed records of the whole file (a million records as Python objects take gigabytes)."""

    def __init__(self, file: str, domain: Domain | None) -> None:
        self.file, self.want = file, domain
        self.domain: Domain | None = None  # the domain the records are checked against, once known
        self.actions: dict[str, int] | None = None  # grows while reading when the domain is inferred
        self.recordings = _Recordings()
        self.buffer: ColumnBuffer | None = None
        self.numbers: list[np.ndarray] = []
        self.capacity = 0  # an upper bound on the records: the file's line count
        self.strings: dict[str, str] = {}
        self.count = 0  # records read (headers excluded): the default time is count * DEFAULT_DT
        self.pending: InputFileError | None = None
        self._col: Collector | None = None
        self._nos: list[int] = []

    def _start(self, no: int, rec: object) -> None:
        """The first record: a header, or (without one) the domain to read the records with."""
        if _is_header(rec):
            assert isinstance(rec, dict)
            self.domain = _header_domain(self.file, no, rec)
            self.recordings.start(no)
        elif self.want is not None:
            self.domain = self.want
        else:
            self.domain = Domain("jsonl", (), infer_inputs(no, rec, self.file))
            self.actions = NewActions()

    def _header(self, no: int, rec: dict[str, object]) -> None:
        """A header line after the first record: another recording, which must be of the same domain."""
        d = _header_domain(self.file, no, rec)
        assert self.domain is not None
        if (d.name, d.inputs) != (self.domain.name, self.domain.inputs) or \
                (self.actions is None and d.actions != self.domain.actions):
            raise input_error(self.file, f"a second header line, of domain {d.name!r}, in a file of domain "
                                         f"{self.domain.name!r}: the file joins recordings of different domains",
                              unit="line", number=no, hint="keep each recording in its own file")
        self._flush()
        self.recordings.start(no)

    def add(self, no: int, rec: object) -> None:
        if self.domain is None:
            self._start(no, rec)
            if _is_header(rec):
                return
        elif _is_header(rec):
            assert isinstance(rec, dict)
            self._header(no, rec)
            return
        assert self.domain is not None
        if self._col is None:
            self._col = Collector(self.domain, self.actions, self.recordings.episode, self.strings)
        try:
            self._col.add(rec, self.count * DEFAULT_DT)
        except Problem as p:
            ep, t = where_of(rec)
            self.pending = input_error(self.file, p.message, unit="line", number=no, episode=ep, t=t,
                                       hint=p.hint)
            return
        self.count += 1
        self._nos.append(no)
        if len(self._col) == _BATCH:
            self._flush()

    def _flush(self) -> None:
        if self._col is not None and len(self._col):
            if self.buffer is None:
                self.buffer = ColumnBuffer(self._col.domain, self.capacity)
            self.buffer.append(self._col.columns())
            self.numbers.append(np.array(self._nos, dtype=np.int64))
        self._col, self._nos = None, []

    def finish(self, salvage: bool, notes: list[Diagnostic] | None) -> Examples:
        self._flush()
        if self.pending is not None and self.domain is None:
            raise self.pending
        domain = self.domain or self.want
        if domain is None:
            raise input_error(self.file, "the file holds no records", hint="give the policy, or write a header line")
        if self.actions is not None:  # inferred: its actions are those the records named
            domain = Domain(domain.name, tuple(self.actions), domain.inputs)
        note = self.recordings.note(self.file)
        if note is not None and notes is not None:
            notes.append(note)
        numbers = np.concatenate(self.numbers) if self.numbers else np.zeros(0, dtype=np.int64)
        cols = self.buffer.columns() if self.buffer is not None else empty_columns(domain)
        self.buffer = None
        return finish(domain, cols, self.file, "line", salvage=salvage, notes=notes, pending=self.pending,
                      numbers=numbers)


def _line_count(f: BinaryIO) -> int:
    """How many lines the file has (a bound on its records), the file then rewound to its start."""
    count = 1
    while chunk := f.read(1 << 20):
        count += chunk.count(b"\n")
    f.seek(0)
    return count


def _records(file: str, f: BinaryIO) -> Iterator[tuple[int, object]]:
    """(line number, parsed JSON) of each non-blank line; a line that is not UTF-8 or not JSON raises."""
    for no, raw in enumerate(f, start=1):
        if not raw.strip():
            continue
        try:
            text = raw.decode("utf-8-sig" if no == 1 else "utf-8")  # a byte-order mark may open the file
        except UnicodeDecodeError as exc:
            raise input_error(file, f"cannot read the file as UTF-8 text: {exc}", unit="line", number=no,
                              hint="JSON lines are UTF-8 text") from None
        try:
            yield no, json.loads(text)
        except (ValueError, RecursionError) as exc:  # RecursionError: arrays nested thousands deep
            raise input_error(file, f"the line is not valid JSON: {exc}", unit="line", number=no,
                              hint="each line is one JSON object (a DEMOS.md message body)") from None


def read_jsonl(path: str | Path, domain: Domain | None = None, *, salvage: bool = False,
               notes: list[Diagnostic] | None = None) -> Examples:
    """Read JSON lines; bad input raises one InputFileError naming the line (see `read_mcap` for salvage).

    Without a header and without `domain`, the domain is inferred: inputs from the first record, actions
    in the order the records name them. A header line after records starts another recording (module
    `_Recordings`).
    """
    file = str(path)
    reader = _Reader(file, domain)
    try:
        with Path(path).open("rb") as f:
            reader.capacity = _line_count(f) if f.seekable() else 0
            for no, rec in _records(file, f):
                reader.add(no, rec)
                if reader.pending is not None:
                    break
    except OSError as exc:
        raise input_error(file, f"cannot read the file: {exc.strerror or exc}") from None
    except InputFileError as exc:
        if reader.domain is None:
            raise
        reader.pending = exc
    ex = reader.finish(salvage, notes)
    return ex if domain is None else conform(ex, domain, file, "line", salvage=salvage, notes=notes)
