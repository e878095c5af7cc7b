"""Demonstrations in MCAP (DEMOS.md): channel `/idips/demo`, JSON messages, a schema made from the domain."""

from __future__ import annotations

import heapq
import io
import json
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap.decoder import DecoderFactory as McapDecoderFactory
from mcap.records import Channel, Schema
from mcap.writer import CompressionType, Writer

from idipsc.demos import fixed
from idipsc.demos.examples import Examples
from idipsc.demos.mcap_scan import MAGIC, Damage, Scan, Segment, iter_scan
from idipsc.demos.schema import (
    FORMAT,
    METADATA_NAME,
    SCHEMA_NAME,
    TOPIC,
    SchemaError,
    domain_from_schema,
    schema_bytes,
)
from idipsc.demos.validate import (
    Collector,
    Columns,
    Problem,
    concat_columns,
    conform,
    finish,
    input_error,
    where_of,
)
from idipsc.diagnostics import Diagnostic, InputFileError, Severity
from idipsc.domain import Domain
from idipsc.fileio import write_atomic

LAYOUT_KEY = "idips.layout"
LAYOUT = "fixed/1"
_BATCH = 2048  # rows decoded per numpy pass: small enough that the temporaries stay in cache
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


@dataclass(frozen=True)
class ExtraChannel:
    """Another channel to store beside the demonstrations (e.g. the simulator's foxglove `/idips/scene`)."""

    topic: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes
    message_encoding: str
    messages: Sequence[tuple[int, bytes]]  # (log_time_ns, payload)


def check_writable(examples: Examples) -> None:
    """Refuse what no reader would accept: non-finite values, weights <= 0, bad action indices."""
    n_act = len(examples.domain.actions)
    for spec in examples.domain.inputs:
        a = examples.inputs[spec.name]
        if a.shape != (len(examples), *spec.shape):
            want = (len(examples), *spec.shape)
            raise ValueError(f"input {spec.name} has shape {a.shape}, expected {want}")
        if spec.kind != "bool" and not np.isfinite(a).all():
            raise ValueError(f"input {spec.name} has non-finite values; demonstrations cannot store them")
    w = examples.weight
    if not (np.isfinite(examples.t).all() and np.isfinite(w).all() and (w > 0).all()):
        raise ValueError("t must be finite and weights finite and positive")
    for arr in (examples.prev, examples.next):
        if len(arr) and (arr.min() < 0 or arr.max() >= n_act):
            raise ValueError("action index out of range")


def log_times(t: np.ndarray) -> list[int]:
    """The example time as MCAP log time: ns since the start of the file (negative times clamp to 0)."""
    out: list[int] = np.clip(np.round(t * 1e9), 0, 2**63 - 1).astype(np.int64).tolist()
    return out


def mcap_bytes(examples: Examples, *, extra_channels: Sequence[ExtraChannel] = (),
               compression: str = "zstd") -> bytes:
    """The file's bytes: the same examples always give the same bytes (no wall-clock time anywhere)."""
    if compression not in _COMPRESSION:
        raise ValueError(f"compression must be one of {', '.join(_COMPRESSION)}, not {compression!r}")
    check_writable(examples)
    domain = examples.domain
    aw, sw = fixed.widths(examples)
    layout = fixed.make_layout(domain, aw, sw)
    buf = io.BytesIO()
    w = Writer(buf, compression=_COMPRESSION[compression])
    w.start(profile="", library="idipsc")
    w.add_metadata(METADATA_NAME, {"format": FORMAT, "domain": domain.name})
    sid = w.register_schema(SCHEMA_NAME, "jsonschema", schema_bytes(domain))
    cid = w.register_channel(TOPIC, "json", sid, {LAYOUT_KEY: LAYOUT, "idips.action_width": str(aw),
                                                  "idips.source_width": str(sw)})
    demo = zip(log_times(examples.t), fixed.iter_encode(examples, layout), strict=True)
    # Merged by log time (ties: demonstrations first, then each channel's order) for players like Foxglove.
    streams: list[Iterator[tuple[int, int, int, int, bytes]]] = [
        ((lt, 0, i, cid, p) for i, (lt, p) in enumerate(demo))
    ]
    for k, ch in enumerate(extra_channels):
        if ch.topic == TOPIC:
            raise ValueError(f"an extra channel cannot use the demonstration topic {TOPIC}")
        esid = 0
        if ch.schema_encoding:
            esid = w.register_schema(ch.schema_name, ch.schema_encoding, ch.schema_data)
        ecid = w.register_channel(ch.topic, ch.message_encoding, esid)
        streams.append(((lt, k + 1, i, ecid, p) for i, (lt, p) in enumerate(ch.messages)))
    seq: dict[int, int] = {}
    for lt, _k, _i, ch_id, payload in heapq.merge(*streams):
        seq[ch_id] = seq.get(ch_id, -1) + 1
        w.add_message(ch_id, log_time=lt, data=payload, publish_time=lt, sequence=seq[ch_id])
    w.finish()  # type: ignore[no-untyped-call]
    return buf.getvalue()


def write_mcap(path: str | Path, examples: Examples, *, extra_channels: Sequence[ExtraChannel] = (),
               compression: str = "zstd") -> None:
    """Write demonstrations as an MCAP file, atomically (the file is complete or absent)."""
    write_atomic(path, mcap_bytes(examples, extra_channels=extra_channels, compression=compression))


# ---- reading --------------------------------------------------------------------------------------

def _damage_error(file: str, d: Damage, read: int) -> InputFileError:
    return input_error(file, f"{d.message} (at byte {d.offset}, after {read} demonstration messages)",
                       unit="message", number=read + 1,
                       hint="re-record or re-convert the file; --salvage keeps the examples before "
                            "the damage")


def _header(file: str, sc: Scan, domain: Domain | None,
            ) -> tuple[Domain, Domain | None, fixed.Layout | None, set[int]]:
    """The file's checks before any message: metadata, format version, channel, schema, domain."""
    meta = sc.metadata.get(METADATA_NAME)
    if meta is None:
        if sc.damage is not None:
            raise _damage_error(file, sc.damage, 0)
        raise input_error(file, f"the file has no {METADATA_NAME!r} metadata record: it is not an idips "
                                "demonstration file",
                          hint='a ROS 2 bag is read with --mapping FILE.toml (see "ROS 2 bags" in docs/DEMOS.md)')
    version = meta.get("format")
    if version != FORMAT:
        raise input_error(file, f"unsupported demonstration format {version!r}; this idipsc reads {FORMAT!r}",
                          hint="convert the file with the idipsc version that wrote it")
    demo = [c for c in sc.channels.values() if c.topic == TOPIC]
    if not demo:
        if sc.damage is not None:
            raise _damage_error(file, sc.damage, 0)
        topics = ", ".join(sorted({c.topic for c in sc.channels.values()})) or "none"
        raise input_error(file, f"the file has no {TOPIC} channel (its topics: {topics})",
                          hint="demonstrations are written by idipsc (`demos convert`) or the simulator")
    ch = demo[0]
    schema = sc.schemas.get(ch.schema_id)
    if ch.message_encoding != "json" or schema is None or schema.encoding != "jsonschema" \
            or schema.name != SCHEMA_NAME:
        got = f"{ch.message_encoding} messages, " + (
            f"{schema.encoding} schema {schema.name!r}" if schema else "no schema")
        raise input_error(file, f"channel {TOPIC} should carry json messages with the jsonschema "
                                f"{SCHEMA_NAME!r}, got {got}")
    file_domain: Domain | None
    try:
        file_domain = domain_from_schema(schema.data, meta.get("domain"))
    except SchemaError as exc:
        if domain is None:
            raise input_error(file, f"cannot rebuild the domain from the file's schema: {exc}",
                              hint="give the policy the demonstrations belong to") from None
        file_domain = None
    _same_domain(file, sc, demo, schema)
    parse_domain = file_domain if file_domain is not None else domain
    assert parse_domain is not None
    layout = None
    if file_domain is not None and ch.metadata.get(LAYOUT_KEY) == LAYOUT:
        try:
            aw, sw = int(ch.metadata["idips.action_width"]), int(ch.metadata["idips.source_width"])
            if 0 < aw < 4096 and 0 < sw < 1 << 20:
                layout = fixed.make_layout(file_domain, aw, sw)
        except (KeyError, ValueError):
            layout = None  # only a speed hint: without it every message takes the general path
    return parse_domain, file_domain, layout, {c.id for c in demo}


def _schema_domain(data: bytes) -> Domain | None:
    try:
        return domain_from_schema(data, "")
    except SchemaError:
        return None


def _same_domain(file: str, sc: Scan, demo: Sequence[Channel], first: Schema) -> None:
    """Several /idips/demo channels (recordings merged into one file) must be of one domain."""
    for ch in demo[1:]:
        schema = sc.schemas.get(ch.schema_id)
        if schema is not None and ch.message_encoding == "json" and _schema_domain(schema.data) == \
                _schema_domain(first.data):
            continue
        what = "another domain" if schema is not None and schema.name == SCHEMA_NAME else "another schema"
        raise input_error(file, f"the file holds {len(demo)} {TOPIC} channels, and channel {ch.id} is of {what} "
                                f"than channel {demo[0].id}: it joins recordings of different domains",
                          hint="keep each recording in its own file")


def _slow(rows: Sequence[tuple[int, bytes, float]], domain: Domain) -> tuple[Columns, int, Problem | None]:
    """Rows through `json.loads`: their columns, how many were good, and the first problem."""
    col = Collector(domain)
    for good, (_num, payload, default_t) in enumerate(rows):
        try:
            rec = json.loads(payload)
        except (ValueError, RecursionError) as exc:  # RecursionError: arrays nested thousands deep
            return col.columns(), good, Problem(f"the message is not valid JSON: {exc}",
                                                "each message body is one JSON object (DEMOS.md)")
        try:
            col.add(rec, default_t)
        except Problem as p:
            return col.columns(), good, p
    return col.columns(), len(rows), None


def _merge(fast: Columns, idx: np.ndarray, slow: Columns) -> None:
    """Write the slow rows' values into the fast columns at positions `idx` (in place)."""
    for name, arr in slow.inputs.items():
        fast.inputs[name][idx] = arr
    fast.prev[idx], fast.next[idx], fast.episode[idx] = slow.prev, slow.next, slow.episode
    fast.t[idx], fast.weight[idx] = slow.t, slow.weight
    for j, i in enumerate(idx.tolist()):
        fast.source[i] = slow.source[j]
    if slow.extra is not None:
        if fast.extra is None:
            fast.extra = [{} for _ in range(len(fast))]
        for j, i in enumerate(idx.tolist()):
            fast.extra[i] = slow.extra[j]


def _decode_batch(seg: Segment, lo: int, hi: int, first: int, domain: Domain, layout: fixed.Layout | None,
                  ) -> tuple[Columns, tuple[int, Problem, bytes] | None]:
    """Messages lo:hi of a segment (numbered from `first`): the columns of the good prefix, and its end."""
    times = seg.log_time[lo:hi].astype(np.float64) / 1e9
    matrix = None
    if layout is not None:
        if seg.rows is not None and seg.rows.shape[1] == layout.length:
            matrix = np.ascontiguousarray(seg.rows[lo:hi])
        elif seg.payloads is not None and all(len(p) == layout.length for p in seg.payloads[lo:hi]):
            matrix = np.frombuffer(b"".join(seg.payloads[lo:hi]), dtype=np.uint8).reshape(hi - lo, -1)
    if matrix is None:
        rows = [(first + k, seg.payload(lo + k), float(times[k])) for k in range(hi - lo)]
        slow, good, problem = _slow(rows, domain)
        return slow, None if problem is None else (first + good, problem, rows[good][1])
    cols, ok = fixed.decode(layout, matrix)  # type: ignore[arg-type]
    redo = np.flatnonzero(~ok)
    if len(redo) == 0:
        return cols, None
    rows = [(first + int(k), seg.payload(lo + int(k)), float(times[k])) for k in redo]
    slow, good, problem = _slow(rows, domain)
    _merge(cols, redo[:good], slow)
    if problem is None:
        return cols, None
    cut = int(redo[good])
    return cols.head(cut), (first + cut, problem, rows[good][1])


def read_mcap(path: str | Path, domain: Domain | None = None, *, salvage: bool = False,
              notes: list[Diagnostic] | None = None) -> Examples:
    """Read an idips demonstration file; with `domain`, check and return the examples over that domain.

    Bad input raises one InputFileError. With `salvage`, the examples before the first bad record are
    returned and a warning saying how many were kept is appended to `notes`.
    """
    file = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise input_error(file, f"cannot read the file: {exc.strerror or exc}") from None
    if data[:8] != MAGIC:
        raise input_error(file, "not an MCAP file (its first bytes are not the MCAP magic)",
                          hint="demonstrations are .mcap, .jsonl or pips .json files")
    sc = Scan()
    reader = _Decoder(file, domain)
    waiting: list[Segment] = []  # segments read before the header records (only in files not ours)
    for seg in iter_scan(data, lambda ch: ch.topic == TOPIC, sc):
        if reader.header is None:
            if not _ready(sc):
                waiting.append(seg)
                continue
            reader.start(sc)
            for early in waiting:
                reader.feed(early)
            waiting = []
        if not reader.feed(seg):
            break  # the first bad message: nothing after it counts
    if reader.header is None:
        reader.start(sc)  # raises what is missing (metadata, channel), or the damage that hid it
        for early in waiting:
            reader.feed(early)
    if reader.pending is None and sc.damage is not None:
        reader.pending = _damage_error(file, sc.damage, reader.read)
    parse_domain = reader.domain
    cols, times = _recordings_apart(file, reader, notes)
    cols, numbers = _in_log_time_order(cols, [times])
    examples = finish(parse_domain, cols, file, "message", salvage=salvage, notes=notes,
                      pending=reader.pending, numbers=numbers)
    if domain is not None:
        return conform(examples, domain, file, salvage=salvage, notes=notes)
    return examples


def _first_repeat(channels: np.ndarray, seqs: np.ndarray) -> tuple[int, int] | None:
    """The first message (in file order) whose sequence number an earlier message of its channel has, and
    that earlier one; None if there is none, or if the writer gives every message the same number."""
    found: tuple[int, int] | None = None
    for c in np.unique(channels).tolist():
        rows = np.flatnonzero(channels == c)
        s = seqs[rows]
        if len(s) < 2 or bool((s == s[0]).all()):
            continue  # numbered alike: the writer does not count its messages
        _, first = np.unique(s, return_index=True)
        if len(first) == len(s):
            continue
        repeated = np.ones(len(s), dtype=bool)
        repeated[first] = False
        k = int(np.argmax(repeated))
        j = int(np.flatnonzero(s[:k] == s[k])[0])
        if found is None or rows[k] < found[0]:
            found = (int(rows[k]), int(rows[j]))
    return found


def _recordings_apart(file: str, reader: _Decoder, notes: list[Diagnostic] | None) -> tuple[Columns, np.ndarray]:
    """The columns of all good messages, in file order, with their log times, such that two recordings
    joined into one file (`mcap merge`, `mcap concat`) never mix their episodes.

    Each /idips/demo channel is one recording: with several, the episodes of each after the first are
    renumbered to follow those before (a warning says so). Within one channel, a writer that numbers its
    messages never repeats a sequence number; a repeat means recordings were joined into the channel, where
    nothing tells their messages apart: that is an error at the repeating message (exit 3; --salvage keeps
    the messages before it).
    """
    cols = concat_columns(reader.domain, reader.parts)
    reader.parts = []
    times = np.concatenate(reader.times) if reader.times else np.zeros(0, dtype=np.uint64)
    channels = np.concatenate(reader.channels) if reader.channels else np.zeros(0, dtype=np.int64)
    seqs = np.concatenate(reader.sequences) if reader.sequences else np.zeros(0, dtype=np.uint32)
    repeat = _first_repeat(channels, seqs)
    if repeat is not None:
        k, j = repeat
        reader.pending = input_error(
            file, f"sequence number {int(seqs[k])} on {TOPIC} again, as in message {j + 1}: "
                  "the file joins recordings (as `mcap merge` or `mcap concat` do), whose episode numbers "
                  "collide", unit="message", number=k + 1, episode=int(cols.episode[k]),
            t=float(cols.t[k]),
            hint="read each recording from its own file: `idipsc check POLICY a.mcap b.mcap` keeps their "
                 "episodes apart; --salvage keeps the messages before this one")
        cols, times, channels = cols.head(k), times[:k], channels[:k]
    _renumber_channels(file, cols, channels, notes)
    return cols, times


def _renumber_channels(file: str, cols: Columns, channels: np.ndarray, notes: list[Diagnostic] | None) -> None:
    """Episodes of each demo channel after the first moved past the ones before (in place)."""
    ids = np.unique(channels).tolist()
    if len(ids) < 2:
        return
    highest = int(cols.episode[channels == ids[0]].max())
    for c in ids[1:]:
        mask = channels == c
        lo, hi = int(cols.episode[mask].min()), int(cols.episode[mask].max())
        shift = highest + 1 - lo
        if highest + 1 + (hi - lo) >= 2**63:
            raise input_error(file, f"the file holds {len(ids)} recordings ({TOPIC} channels) whose episode "
                                    "numbers cannot be renumbered apart: they run past the largest integer",
                              hint="keep each recording in its own file")
        cols.episode[mask] += shift
        highest = highest + 1 + (hi - lo)
    if notes is not None:
        notes.append(Diagnostic("bad-demos", f"the file holds {len(ids)} recordings ({len(ids)} {TOPIC} "
                                             "channels, as `mcap merge` writes them); the episodes of each "
                                             "after the first are renumbered to follow the ones before",
                                None, severity=Severity.WARNING, location=file))


def _in_log_time_order(cols: Columns, times: Sequence[np.ndarray]) -> tuple[Columns, list[int] | None]:
    """The examples in log-time order, and each one's message number in the file (None: unchanged).

    MCAP lets a writer store messages in any order (log time is what orders them), and readers such as
    mcap's own present them by log time; ties keep the file's order.
    """
    lt = np.concatenate(times) if times else np.zeros(0, dtype=np.uint64)
    if len(lt) < 2 or bool((lt[1:] >= lt[:-1]).all()):
        return cols, None
    order = np.argsort(lt, kind="stable")
    idx = order.tolist()
    moved = Columns({n: a[order] for n, a in cols.inputs.items()}, cols.prev[order], cols.next[order],
                    cols.episode[order], cols.t[order], cols.weight[order], [cols.source[i] for i in idx],
                    None if cols.extra is None else [cols.extra[i] for i in idx])
    return moved, [i + 1 for i in idx]


def _ready(sc: Scan) -> bool:
    """Whether the records that say how to read the messages (metadata, channel, schema) are all in."""
    return METADATA_NAME in sc.metadata and any(
        c.topic == TOPIC and c.schema_id in sc.schemas for c in sc.channels.values())


class _Decoder:
    """Decodes segments as they come, keeping the columns of the good messages and the first problem."""

    def __init__(self, file: str, domain: Domain | None) -> None:
        self.file, self.want = file, domain
        self.header: tuple[Domain, Domain | None, fixed.Layout | None, set[int]] | None = None
        self.parts: list[Columns] = []
        self.times: list[np.ndarray] = []  # each part's log times
        self.channels: list[np.ndarray] = []  # each part's channel id, per message
        self.sequences: list[np.ndarray] = []  # each part's sequence numbers
        self.pending: InputFileError | None = None
        self.read = 0

    @property
    def domain(self) -> Domain:
        assert self.header is not None
        return self.header[0]

    def start(self, sc: Scan) -> None:
        self.header = _header(self.file, sc, self.want)

    def feed(self, seg: Segment) -> bool:
        """Decode one segment; False once a bad message was met."""
        assert self.header is not None
        parse_domain, _file_domain, layout, ids = self.header
        if self.pending is not None:
            return False
        if seg.channel not in ids:
            return True
        for lo in range(0, len(seg), _BATCH):
            hi = min(len(seg), lo + _BATCH)
            cols, bad = _decode_batch(seg, lo, hi, self.read + 1, parse_domain, layout)
            self.parts.append(cols)
            self.times.append(seg.log_time[lo:lo + len(cols)])
            self.channels.append(np.full(len(cols), seg.channel, dtype=np.int64))
            seqs = seg.sequence[lo:lo + len(cols)] if seg.sequence is not None else np.zeros(len(cols), np.uint32)
            self.sequences.append(seqs)
            if bad is not None:
                number, problem, payload = bad
                ep, t = _where(payload)
                self.pending = input_error(self.file, problem.message, unit="message", number=number,
                                           episode=ep, t=t, hint=problem.hint)
                return False
            self.read += hi - lo
        return True


def _where(payload: bytes) -> tuple[int | None, float | None]:
    """Episode and time of a bad message, where they can still be read from it."""
    try:
        rec = json.loads(payload)
    except (ValueError, UnicodeDecodeError, RecursionError):
        return None, None
    return where_of(rec)


# ---- decoding with the mcap library ---------------------------------------------------------------

def _json_message(data: bytes) -> object:
    return json.loads(data)


class DecoderFactory(McapDecoderFactory):
    """Decodes the JSON channels idipsc writes (`/idips/demo`, `/idips/scene`, any other `json` channel)
    for mcap's readers: `make_reader(f, decoder_factories=[DecoderFactory()])`, then each message of
    `iter_decoded_messages()` comes with its body as Python objects (dicts, lists, numbers, text)."""

    def decoder_for(self, message_encoding: str, schema: Schema | None) -> Callable[[bytes], object] | None:
        if message_encoding != "json":
            return None
        if schema is not None and schema.encoding not in ("jsonschema", ""):
            return None  # JSON messages described by some other schema language: not ours to claim
        return _json_message
