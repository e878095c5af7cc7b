"""Raw per-example records checked against a domain and collected column-wise into Examples."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from idipsc.demos.examples import Examples, FloatArray, InputArray, IntArray, concat_input
from idipsc.demos.schema import KNOWN_KEYS, describe_spec
from idipsc.diagnostics import Diagnostic, InputFileError, Severity
from idipsc.domain import Domain, InputSpec

DEFAULT_DT = 0.1  # seconds between examples when a format stores no time (pips, hand-written JSONL)

Array = InputArray


class Problem(Exception):
    """What is wrong with one record, and how to fix it; the reader adds the file and position."""

    def __init__(self, message: str, hint: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.hint = hint


def location(file: str, unit: str | None = None, number: int | None = None,
             episode: int | None = None, t: float | None = None) -> str:
    """`FILE: message 17 (episode 2, t=3.1)`: numbers count from 1, as line numbers do."""
    out = file
    if unit is not None and number is not None:
        out += f": {unit} {number}"
    known = ([f"episode {episode}"] if episode is not None else []) + (
        [f"t={t:g}"] if t is not None and math.isfinite(t) else [])
    return out + (f" ({', '.join(known)})" if known else "")


def input_error(file: str, message: str, *, code: str = "bad-demos", unit: str | None = None,
                number: int | None = None, episode: int | None = None, t: float | None = None,
                hint: str | None = None) -> InputFileError:
    """The one diagnostic a bad demonstration file gives (exit 3)."""
    notes = (hint,) if hint else ()
    where = location(file, unit, number, episode, t)
    return InputFileError(Diagnostic(code, message, None, notes, location=where))


def salvage_note(file: str, kept: int, problem: InputFileError) -> Diagnostic:
    """The warning `--salvage` gives: how many examples were kept and where reading stopped."""
    first = problem.diagnostics[0]
    return Diagnostic(
        "bad-demos",
        f"kept {kept} examples of {file}; stopped at the first bad record: {first.message}",
        None,
        first.notes,
        Severity.WARNING,
        location=first.location,
    )


def kept_count(note: Diagnostic) -> int | None:
    """The number of examples a salvage warning says were kept (for callers that want it as data)."""
    words = note.message.split()
    return int(words[1]) if note.message.startswith("kept ") and words[1].isdigit() else None


# ---- one record -----------------------------------------------------------------------------------

def _is_number(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def where_of(rec: object) -> tuple[int | None, float | None]:
    """Episode and time of a (maybe bad) record, where they can be read from it, for a diagnostic."""
    if not isinstance(rec, dict):
        return None, None
    ep, t = rec.get("episode"), rec.get("t")
    try:
        tf = float(t) if _is_number(t) else None  # type: ignore[arg-type]
    except OverflowError:
        tf = None
    return (ep if isinstance(ep, int) and not isinstance(ep, bool) else None), tf


def _shape_text(spec: InputSpec) -> str:
    inner = {"num": "a number", "vec": "an [x, y] pair of numbers", "bool": "true or false"}[spec.kind]
    if spec.size is None:
        return inner
    plural = {"num": "numbers", "vec": "[x, y] pairs", "bool": "booleans"}[spec.kind]
    return f"a list of {spec.size} {plural}"


def _got(v: object) -> str:
    text = repr(v) if not isinstance(v, (dict, list)) else ("a list" if isinstance(v, list) else "an object")
    if isinstance(v, list):
        text += f" of {len(v)}"
    if len(text) > 60:
        text = text[:57] + "..."
    return {"True": "true", "False": "false", "None": "null"}.get(text, text)


def describe_value(v: object) -> str:
    """A value as a diagnostic quotes it: short, in JSON's words (true, null, a list of 3)."""
    return _got(v)


def _scalar(spec: InputSpec, v: object) -> object:
    if spec.kind == "bool":
        if not isinstance(v, bool):
            raise ValueError
        return v
    if spec.kind == "num":
        if not _is_number(v):
            raise ValueError
        return float(v)  # type: ignore[arg-type]
    if not (isinstance(v, list) and len(v) == 2 and _is_number(v[0]) and _is_number(v[1])):
        raise ValueError
    return [float(v[0]), float(v[1])]


def _is_vec(v: object) -> bool:
    return type(v) is list and len(v) == 2 and type(v[0]) is float and type(v[1]) is float


def _is_float(v: object) -> bool:
    return type(v) is float


def _is_bool(v: object) -> bool:
    return type(v) is bool


_PLAIN: dict[str, Callable[[object], bool]] = {"num": _is_float, "vec": _is_vec, "bool": _is_bool}


@functools.cache
def _plain_test(kind: str, size: int | None) -> Callable[[object], bool]:
    """Whether a value is already in the form `check_value` returns: floats (not ints, which may be too large
    for one), [x, y] lists of floats, bools. Most values are, and testing `type(...) is` is several times
    faster than checking and converting them (a million JSON lines are 10 million values)."""
    inner = _PLAIN[kind]
    if size is None:
        return inner

    def test(v: object) -> bool:
        return type(v) is list and len(v) == size and all(inner(x) for x in v)

    return test


def check_value(spec: InputSpec, v: object) -> object:
    """The value of one input in plain Python form (floats, [x, y] lists, bools); Problem if misshapen."""
    if _plain_test(spec.kind, spec.size)(v):  # by kind and size: hashing a spec (its Dim) is slow
        return v
    try:
        if spec.size is None:
            return _scalar(spec, v)
        if not isinstance(v, list) or len(v) != spec.size:
            raise ValueError
        return [_scalar(spec, x) for x in v]
    except (ValueError, OverflowError):
        raise Problem(
            f"input {spec.name} should be {_shape_text(spec)} ({describe_spec(spec)}), got {_got(v)}",
            "each state value must have the shape the domain declares for it",
        ) from None


def _action(rec: Mapping[str, object], key: str, actions: Mapping[str, int], domain: Domain) -> int:
    name = rec.get(key)
    if name is None:
        raise Problem(f"the record has no {key!r} action", 'every example needs "prev" and "next" actions')
    if not isinstance(name, str):
        raise Problem(f"{key!r} should be an action name, got {_got(name)}")
    idx = actions.get(name)
    if idx is None:
        raise Problem(f"unknown action {name!r} in {key!r}",
                      f"the actions of domain {domain.name!r} are {', '.join(domain.actions)}")
    return idx


@dataclass(frozen=True, slots=True)
class Record:
    """One record's checked values; `t` is None where the record gives no time."""

    episode: int
    t: float | None
    prev: int
    next: int
    weight: float
    source: str
    state: dict[str, object]
    extra: dict[str, object]


def parse_record(rec: object, domain: Domain, actions: Mapping[str, int]) -> Record:
    """Check one message body (DEMOS.md) against a domain; Problem names the first thing wrong."""
    if not isinstance(rec, dict):
        raise Problem(f"a record should be a JSON object, got {_got(rec)}")
    episode = rec.get("episode", 0)
    if not isinstance(episode, int) or isinstance(episode, bool) or abs(episode) >= 2**63:
        raise Problem(f"'episode' should be an integer, got {_got(episode)}")
    t = rec.get("t")
    if t is not None and not _is_number(t):
        raise Problem(f"'t' should be a number of seconds, got {_got(t)}")
    prev = _action(rec, "prev", actions, domain)
    nxt = _action(rec, "next", actions, domain)
    weight = rec.get("weight", 1.0)
    if not _is_number(weight):
        raise Problem(f"'weight' should be a positive number, got {_got(weight)}")
    source = rec.get("source", "")
    if not isinstance(source, str):
        raise Problem(f"'source' should be text, got {_got(source)}")
    state = rec.get("state")
    if not isinstance(state, dict):
        raise Problem("the record has no 'state' object", "the state holds one key per declared input")
    values: dict[str, object] = {}
    for spec in domain.inputs:
        if spec.name not in state:
            raise Problem(f"input {spec.name} is missing from the state",
                          f"domain {domain.name!r} declares it as {describe_spec(spec)}")
        values[spec.name] = check_value(spec, state[spec.name])
    try:
        tf = None if t is None else float(t)
        wf = float(weight)
    except OverflowError:
        raise Problem("'t' or 'weight' is too large for a float") from None
    extra = {k: v for k, v in rec.items() if k not in KNOWN_KEYS}
    return Record(episode, tf, prev, nxt, wf, source, values, extra)


# ---- columns --------------------------------------------------------------------------------------

@dataclass
class Columns:
    """Examples under construction: the Examples fields as plain arrays and lists, without a domain check."""

    inputs: dict[str, Array]
    prev: IntArray
    next: IntArray
    episode: IntArray
    t: FloatArray
    weight: FloatArray
    source: list[str]
    extra: list[dict[str, object]] | None

    def __len__(self) -> int:
        return int(self.prev.shape[0])

    def head(self, k: int) -> Columns:
        return Columns({n: a[:k] for n, a in self.inputs.items()}, self.prev[:k], self.next[:k],
                       self.episode[:k], self.t[:k], self.weight[:k], self.source[:k],
                       None if self.extra is None else self.extra[:k])


def empty_columns(domain: Domain) -> Columns:
    inputs: dict[str, Array] = {
        s.name: np.zeros((0, *s.shape), dtype=np.bool_ if s.kind == "bool" else np.float64)
        for s in domain.inputs
    }
    z = np.zeros(0, dtype=np.int64)
    return Columns(inputs, z, z.copy(), z.copy(), np.zeros(0), np.zeros(0), [], None)


def concat_columns(domain: Domain, parts: Sequence[Columns]) -> Columns:
    """The parts end to end. The parts are emptied as they are joined, input by input, so that the peak
    is the result plus one input's parts, not twice the whole (1 M socnav examples are 200 MB)."""
    parts = [p for p in parts if len(p)]
    if not parts:
        return empty_columns(domain)
    if len(parts) == 1:
        return parts[0]
    extra: list[dict[str, object]] | None = None
    if any(p.extra is not None for p in parts):
        extra = [e for p in parts for e in (p.extra if p.extra is not None else [{}] * len(p))]
    inputs: dict[str, Array] = {}
    for s in domain.inputs:
        inputs[s.name] = concat_input([p.inputs.pop(s.name) for p in parts])
    source = [s for p in parts for s in p.source]
    return Columns(inputs, np.concatenate([p.prev for p in parts]), np.concatenate([p.next for p in parts]),
                   np.concatenate([p.episode for p in parts]), np.concatenate([p.t for p in parts]),
                   np.concatenate([p.weight for p in parts]), source, extra)


_RESERVE = 1 << 31  # bytes of address space a ColumnBuffer reserves at first


class ColumnBuffer:
    """Columns filled batch by batch into arrays made once for `capacity` rows (more rows double them).

    np.empty reserves the memory without touching it, so rows never written cost nothing; a reader that
    knows an upper bound (the line count of a JSON-lines file) then holds each example once, where joining
    batches at the end (`concat_columns`) holds them twice for a while.
    """

    def __init__(self, domain: Domain, capacity: int) -> None:
        self.domain = domain
        self.n = 0
        row = sum(8 * math.prod(s.shape) for s in domain.inputs) + 40
        cap = max(1, min(capacity, _RESERVE // row))  # a bound that is only a guess never reserves much more
        self.inputs: dict[str, Array] = {
            s.name: np.empty((cap, *s.shape), dtype=np.bool_ if s.kind == "bool" else np.float64)
            for s in domain.inputs}
        self.ints = {k: np.empty(cap, dtype=np.int64) for k in ("prev", "next", "episode")}
        self.floats = {k: np.empty(cap, dtype=np.float64) for k in ("t", "weight")}
        self.source: list[str] = []
        self.extra: list[dict[str, object]] | None = None

    def _grow(self, need: int) -> None:
        cap = len(self.ints["prev"])
        if need <= cap:
            return
        cap = max(need, 2 * cap)
        for table in (self.inputs, self.ints, self.floats):
            for k, a in table.items():
                b = np.empty((cap, *a.shape[1:]), dtype=a.dtype)
                b[: self.n] = a[: self.n]
                table[k] = b  # type: ignore[assignment]

    def append(self, part: Columns) -> None:
        k = len(part)
        self._grow(self.n + k)
        lo, hi = self.n, self.n + k
        for name, a in part.inputs.items():
            self.inputs[name][lo:hi] = a
        for key, arr in (("prev", part.prev), ("next", part.next), ("episode", part.episode)):
            self.ints[key][lo:hi] = arr
        self.floats["t"][lo:hi], self.floats["weight"][lo:hi] = part.t, part.weight
        self.source.extend(part.source)
        if part.extra is not None and self.extra is None:
            self.extra = [{} for _ in range(lo)]
        if self.extra is not None:
            self.extra.extend(part.extra if part.extra is not None else [{} for _ in range(k)])
        self.n = hi

    def columns(self) -> Columns:
        n = self.n
        return Columns({k: a[:n] for k, a in self.inputs.items()}, self.ints["prev"][:n], self.ints["next"][:n],
                       self.ints["episode"][:n], self.floats["t"][:n], self.floats["weight"][:n], self.source,
                       self.extra)


class NewActions(dict[str, int]):
    """Action indices that grow: each name not seen before gets the next index. For a domain inferred while
    reading (JSON lines without a header), whose actions are those the records name, in order."""

    def get(self, name: str, default: int | None = None) -> int | None:  # type: ignore[override]
        return self.setdefault(name, len(self))


class Collector:
    """Accumulates checked records (the slow, general path: one Python dict per record).

    `actions` maps action names to indices (default: the domain's); `episode_map`, when given, renumbers
    each record's episode (two recordings joined in one file keep their episodes apart).
    """

    def __init__(self, domain: Domain, actions: Mapping[str, int] | None = None,
                 episode_map: Callable[[int], int] | None = None,
                 strings: dict[str, str] | None = None) -> None:
        self.domain = domain
        self.actions = actions if actions is not None else {a: i for i, a in enumerate(domain.actions)}
        self.episode_map = episode_map
        self._values: dict[str, list[object]] = {s.name: [] for s in domain.inputs}
        self._meta: list[tuple[int, float, int, int, float]] = []
        self._source: list[str] = []
        self._extra: list[dict[str, object]] = []
        # One object per distinct source text: a million examples labelled "user" hold one string, not a
        # million copies (60 MB). Shared between the collectors of one file.
        self._strings = strings if strings is not None else {}

    def __len__(self) -> int:
        return len(self._meta)

    def add(self, rec: object, default_t: float) -> Record:
        """Check and append one record (nothing is appended if it is bad)."""
        r = parse_record(rec, self.domain, self.actions)
        for name, v in r.state.items():
            self._values[name].append(v)
        episode = r.episode if self.episode_map is None else self.episode_map(r.episode)
        self._meta.append((episode, default_t if r.t is None else r.t, r.prev, r.next, r.weight))
        self._source.append(self._strings.setdefault(r.source, r.source))
        self._extra.append(r.extra)
        return r

    def columns(self) -> Columns:
        if not self._meta:
            return empty_columns(self.domain)
        inputs: dict[str, Array] = {}
        for s in self.domain.inputs:
            dtype = np.bool_ if s.kind == "bool" else np.float64
            inputs[s.name] = np.array(self._values[s.name], dtype=dtype).reshape(len(self._meta), *s.shape)
        ep, t, prev, nxt, w = zip(*self._meta, strict=True)
        extra = self._extra if any(self._extra) else None
        return Columns(inputs, np.array(prev, dtype=np.int64), np.array(nxt, dtype=np.int64),
                       np.array(ep, dtype=np.int64), np.array(t, dtype=np.float64),
                       np.array(w, dtype=np.float64), list(self._source), extra)


def first_bad_row(domain: Domain, cols: Columns) -> tuple[int, str, str] | None:
    """The first row breaking a whole-column rule (finite values, weight > 0, time order): index, what, fix"""
    n = len(cols)
    if n == 0:
        return None
    found: list[tuple[int, str, str]] = []
    for s in domain.inputs:
        a = cols.inputs[s.name]
        if s.kind == "bool":
            continue
        bad = ~np.isfinite(a.reshape(n, -1)).all(axis=1)
        if bad.any():
            i = int(np.argmax(bad))
            found.append((i, f"input {s.name} is not finite: {a[i].tolist()}",
                          "values must be finite numbers in SI units; an absent human is placed far "
                          "away (100 m ahead), never NaN or infinity"))
    bad_t = ~np.isfinite(cols.t)
    if bad_t.any():
        i = int(np.argmax(bad_t))
        found.append((i, f"'t' is not finite: {cols.t[i]}", "t is the example's time in seconds"))
    bad_w = ~(np.isfinite(cols.weight) & (cols.weight > 0))
    if bad_w.any():
        i = int(np.argmax(bad_w))
        found.append((i, f"'weight' should be a positive number, got {cols.weight[i]}",
                      "weight says how much an example counts; leave it out for 1"))
    order = np.argsort(cols.episode, kind="stable")
    e, tt = cols.episode[order], cols.t[order]
    back = (e[1:] == e[:-1]) & ~(tt[1:] > tt[:-1]) & np.isfinite(tt[1:]) & np.isfinite(tt[:-1])
    if back.any():
        rows = order[1:][back]
        i = int(rows.min())
        j = int(order[int(np.flatnonzero(order == i)[0]) - 1])
        found.append((i, f"t={cols.t[i]:g} is not after t={cols.t[j]:g} of the example before it "
                         f"in episode {cols.episode[i]}",
                      "times must increase strictly within an episode"))
    return min(found) if found else None


def to_examples(domain: Domain, cols: Columns) -> Examples:
    return Examples(domain=domain, inputs=dict(cols.inputs), prev=cols.prev, next=cols.next,
                    episode=cols.episode, t=cols.t, weight=cols.weight, source=tuple(cols.source),
                    extra=tuple(cols.extra) if cols.extra is not None else ())


def finish(domain: Domain, cols: Columns, file: str, unit: str, *, salvage: bool,
           notes: list[Diagnostic] | None, pending: InputFileError | None = None,
           numbers: Sequence[int] | npt.NDArray[np.int64] | None = None) -> Examples:
    """Apply the whole-column checks; stop at the first bad row (error, or kept with `salvage`).

    `pending` is a record-level error found after the last good row; `numbers[i]` is row i's message
    or line number for the diagnostic (default i + 1).
    """
    bad = first_bad_row(domain, cols)
    err = pending
    if bad is not None:
        i, what, hint = bad
        num = int(numbers[i]) if numbers is not None else i + 1
        err = input_error(file, what, unit=unit, number=num, episode=int(cols.episode[i]),
                          t=float(cols.t[i]), hint=hint)
        cols = cols.head(i)
    if err is not None:
        if not salvage or len(cols) == 0:
            raise err
        if notes is not None:
            notes.append(salvage_note(file, len(cols), err))
    return to_examples(domain, cols)


def collect(records: Iterable[tuple[int, object, float]], domain: Domain, file: str, unit: str, *,
            salvage: bool, notes: list[Diagnostic] | None, pending: InputFileError | None = None) -> Examples:
    """Examples from (number, raw record, default time) triples, through the general path.

    `pending` is a problem found just after the last record (e.g. a line that is not JSON).
    """
    col = Collector(domain)
    numbers: list[int] = []
    for number, rec, default_t in records:
        try:
            col.add(rec, default_t)
        except Problem as p:
            ep, t = where_of(rec)
            pending = input_error(file, p.message, unit=unit, number=number, episode=ep, t=t, hint=p.hint)
            break
        numbers.append(number)
    return finish(domain, col.columns(), file, unit, salvage=salvage, notes=notes, pending=pending,
                  numbers=numbers)


# ---- fitting examples of one domain to another ----------------------------------------------------

def fit_problems(have: Domain, want: Domain) -> list[str]:
    """Why examples of domain `have` cannot be read as domain `want` (empty if they can)."""
    out: list[str] = []
    for spec in want.inputs:
        got = have.input(spec.name)
        if got is None:
            out.append(f"input {spec.name} ({describe_spec(spec)}) is not in the file")
        elif (got.kind, got.size, got.dim) != (spec.kind, spec.size, spec.dim):
            out.append(f"input {spec.name} is {describe_spec(got)} in the file but {describe_spec(spec)} "
                       f"in domain {want.name!r}")
    return out


def conform(ex: Examples, want: Domain, file: str, unit: str = "message", *, salvage: bool = False,
            notes: list[Diagnostic] | None = None) -> Examples:
    """The same examples over domain `want`: inputs picked by name, actions renumbered by name.

    An action `want` lacks is a bad record: an error, or with `salvage` the end of what is kept.
    """
    if ex.domain == want:
        return ex
    problems = fit_problems(ex.domain, want)
    if problems:
        raise input_error(file, f"the demonstrations do not fit domain {want.name!r}: " + "; ".join(problems),
                          code="domain-mismatch",
                          hint="read them with the policy they were recorded for, or map the inputs "
                               "with --varmap")
    index = {a: i for i, a in enumerate(want.actions)}
    table = np.array([index.get(a, -1) for a in ex.domain.actions], dtype=np.int64)
    prev, nxt = table[ex.prev], table[ex.next]
    missing = (prev < 0) | (nxt < 0)
    if missing.any():
        i = int(np.argmax(missing))
        name = ex.domain.actions[ex.prev[i] if prev[i] < 0 else ex.next[i]]
        err = input_error(file, f"action {name!r} is not an action of domain {want.name!r}",
                          code="domain-mismatch", unit=unit, number=i + 1, episode=int(ex.episode[i]),
                          t=float(ex.t[i]), hint=f"its actions are {', '.join(want.actions)}")
        if not salvage or i == 0:
            raise err
        if notes is not None:
            notes.append(salvage_note(file, i, err))
        ex, prev, nxt = ex.subset(np.arange(i)), prev[:i], nxt[:i]
    return Examples(domain=want, inputs={s.name: ex.inputs[s.name] for s in want.inputs}, prev=prev,
                    next=nxt, episode=ex.episode, t=ex.t, weight=ex.weight, source=ex.source,
                    extra=ex.extra)
