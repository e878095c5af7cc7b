"""ROS 2 bags (MCAP with CDR messages) read as demonstrations through a small TOML mapping file."""

from __future__ import annotations

import re
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap.records import Channel, Schema
from mcap_ros2.decoder import DecoderFactory

from idipsc.demos.examples import Examples
from idipsc.demos.mcap_scan import MAGIC, Scan, scan
from idipsc.demos.validate import Array, Columns, Problem, check_value, finish, input_error
from idipsc.diagnostics import Diagnostic, InputFileError, Severity
from idipsc.domain import SOCNAV, Domain, InputSpec

# ```toml
# domain = "socnav"                 # optional: the built-in domain, when no policy is given
# [label]                           # one example per message of the label topic
# topic = "/idips/action"           # e.g. std_msgs/msg/String
# field = "data"                    # the action name (default "data")
# [label.actions]                   # optional: the field holds codes, not names (an int, a bool, text)
# 0 = "GoAlone"                     # the code as text -> the action name
# 1 = "Halt"
# [inputs]
# robot_vel = { topic = "/odom", field = "twist.twist.linear" }        # an object with x, y -> [x, y]
# human_pos = { topic = "/humans", fields = ["poses[0].position", "poses[1].position", "poses[2].position"] }
# door_open = { value = true }      # a constant
# ```
#
# Each label message gives one example at its log time; every input takes the latest message of its topic
# at or before that time (labels before an input's first message are dropped, with a warning). `prev` is
# the label before (the first label's own action: no made-up switch at the start). The bag is one episode;
# `t` counts seconds from the bag's first message. Messages are decoded with `mcap_ros2`'s DecoderFactory,
# so no ROS install is needed. docs/DEMOS.md has the user's version, with a worked example.
BUILTIN_DOMAINS = {"socnav": SOCNAV}
_STEP = re.compile(r"([A-Za-z_]\w*)((?:\[\d+\])*)")


class _NotYet(Exception):
    """An input topic has no message yet at a label's time."""


@dataclass(frozen=True)
class Source:
    """Where one input (or the label) comes from: a topic and field paths, or a constant value."""

    topic: str | None
    fields: tuple[str, ...]
    value: object = None


@dataclass(frozen=True)
class Mapping_:
    domain: str | None
    label: Source
    inputs: dict[str, Source]
    label_actions: dict[str, str] | None = None  # [label.actions]: the label field's code -> action name


DOC = 'the mapping file is described under "ROS 2 bags" in docs/DEMOS.md'
_SOURCE_KEYS = frozenset({"topic", "field", "fields", "value"})
_LABEL_KEYS = frozenset({"topic", "field", "actions"})
_TOP_KEYS = frozenset({"domain", "label", "inputs"})


def _hint(advice: str | None = None) -> str:
    """Every hint about the mapping ends by pointing at its documentation."""
    return DOC if advice is None else f"{advice}; {DOC}"


def _bad_map(file: str, message: str, advice: str | None = None) -> InputFileError:
    return input_error(file, message, hint=_hint(advice))


def _unknown_keys(file: str, where: str, raw: dict[str, object], known: frozenset[str]) -> None:
    extra = sorted(k for k in raw if k not in known)
    if extra:
        raise _bad_map(file, f"{where} has unknown key(s) {', '.join(extra)}; it takes {', '.join(sorted(known))}")


def _is_path(f: object) -> bool:
    """A field path: names with `[i]` indices, joined by dots; empty for the whole message."""
    return isinstance(f, str) and (f == "" or all(_STEP.fullmatch(p) for p in f.split(".")))


def _source(file: str, where: str, raw: object, default_field: str | None) -> Source:
    if not isinstance(raw, dict):
        raise _bad_map(file, f"{where} should be a table with `topic` and `field`, or `value`")
    _unknown_keys(file, where, raw, _SOURCE_KEYS)
    if "value" in raw:
        if len(raw) > 1:
            raise _bad_map(file, f"{where} has both a constant `value` and {', '.join(k for k in raw if k != 'value')}"
                           "; give one or the other")
        return Source(None, (), raw["value"])
    topic = raw.get("topic")
    fields = raw.get("fields", [raw.get("field", default_field)])
    if "field" in raw and "fields" in raw:
        raise _bad_map(file, f"{where} has both `field` and `fields`; give one or the other")
    if not isinstance(topic, str) or not topic or not isinstance(fields, list) or not fields or \
            not all(_is_path(f) for f in fields):
        raise _bad_map(file, f"{where} needs `topic` (text) and `field` (a path like twist.twist.linear, or \"\" "
                             "for the whole message) or `fields` (a list of paths)")
    return Source(topic, tuple(fields))


def _label_source(file: str, raw: object) -> Source:
    """[label]: a topic whose every message is one example, and the field naming the action."""
    if not isinstance(raw, dict):
        raise _bad_map(file, "[label] should be a table with `topic` and `field`")
    _unknown_keys(file, "[label]", raw, _LABEL_KEYS | {"value", "fields"})
    if "value" in raw or "topic" not in raw:
        raise _bad_map(file, "[label] needs `topic`: each message on it is one example, whose action its `field` "
                             "names (a constant label would make no examples)")
    if "fields" in raw:
        raise _bad_map(file, "[label] takes one `field` (the action's name or code), not `fields`")
    return _source(file, "[label]", {k: v for k, v in raw.items() if k != "actions"}, "data")


def read_mapping(path: str | Path) -> Mapping_:
    """Parse a mapping file; bad files give one InputFileError naming it."""
    file = str(path)
    try:
        raw = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError) as exc:
        raise _bad_map(file, f"cannot read the mapping file: {exc}") from None
    _unknown_keys(file, "the mapping", raw, _TOP_KEYS)
    domain = raw.get("domain")
    if domain is not None and not isinstance(domain, str):
        raise _bad_map(file, "`domain` should be a domain name")
    if "label" not in raw:
        raise _bad_map(file, "the mapping has no [label] table (the topic of the action labels)")
    inputs = raw.get("inputs", {})
    if not isinstance(inputs, dict):
        raise _bad_map(file, "[inputs] should be a table of input name -> source")
    return Mapping_(domain, _label_source(file, raw["label"]),
                    {k: _source(file, f"inputs.{k}", v, None) for k, v in inputs.items()},
                    _label_actions(file, raw["label"]))


def _label_actions(file: str, label: object) -> dict[str, str] | None:
    table = label.get("actions") if isinstance(label, dict) else None
    if table is None:
        return None
    if not isinstance(table, dict) or not table or not all(isinstance(v, str) for v in table.values()):
        raise _bad_map(file, "[label.actions] should map each code of the label field to an action name, "
                             'like 0 = "GoAlone"')
    return dict(table)


def _shown(v: object) -> str:
    """A decoded value in a message: its repr, cut short (a whole message can be long)."""
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _code(v: object) -> str | None:
    """A label field's value as the text a [label.actions] key holds (ints, bools, text)."""
    if isinstance(v, str):
        return v
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return None


def _label(mp: Mapping_, msg: object, mfile: str, d: Domain) -> str:
    """The action a label message names, directly or through [label.actions]."""
    try:
        raw = _get(msg, mp.label.fields[0])
    except (AttributeError, IndexError, TypeError, KeyError):
        raise Problem(f"the label message has no field {mp.label.fields[0] or '(the whole message)'}",
                      _hint(f"check [label] in {mfile}")) from None
    if mp.label_actions is None:
        if not isinstance(raw, str) or raw not in d.actions:
            raise Problem(f"label {_shown(raw)} is not an action of domain {d.name!r}",
                          _hint(f"its actions are {', '.join(d.actions)}; a field of codes needs [label.actions]"))
        return raw
    code = _code(raw)
    if code is None or code not in mp.label_actions:
        raise Problem(f"label {_shown(raw)} has no entry in [label.actions]",
                      _hint(f"its entries: {', '.join(sorted(mp.label_actions))} (in {mfile})"))
    return mp.label_actions[code]


def _get(msg: object, path: str) -> object:
    """The value at a field path (`poses[1].position`) of a decoded message."""
    cur = msg
    for part in path.split(".") if path else ():  # "": the whole message
        m = _STEP.fullmatch(part)
        assert m is not None
        cur = getattr(cur, m.group(1))
        for idx in re.findall(r"\[(\d+)\]", m.group(2)):
            cur = cur[int(idx)]
    return cur


def _plain(v: object, kind: str) -> object:
    """A decoded field as the JSON-shaped value `check_value` expects (Vector3/Point -> [x, y])."""
    if kind == "vec" and hasattr(v, "x") and hasattr(v, "y"):
        return [v.x, v.y]
    if isinstance(v, (list, tuple)) or type(v).__name__ == "ndarray":
        return [_plain(x, kind) for x in v]  # type: ignore[attr-defined]
    if isinstance(v, np.generic):  # numpy scalars (floats, ints, bools) as Python's
        return v.item()
    return v


def _domain(mp: Mapping_, domain: Domain | None, file: str) -> Domain:
    if domain is not None:
        return domain
    if mp.domain in BUILTIN_DOMAINS:
        return BUILTIN_DOMAINS[mp.domain]
    raise _bad_map(file, f"unknown domain {mp.domain!r}; give the policy, or domain = \"socnav\""
                   if mp.domain else "the mapping names no domain; give the policy the bag is for")


def _value(spec: InputSpec, src: Source, msg: object, where: str) -> object:
    if src.topic is None:
        return check_value(spec, src.value)
    try:
        parts = [_plain(_get(msg, f), spec.kind) for f in src.fields]
    except (AttributeError, IndexError, TypeError, KeyError):
        raise Problem(f"the message has no field {' / '.join(f or '(the whole message)' for f in src.fields)} "
                      f"for input {spec.name}", _hint(f"check the field path in the mapping ({where})")) from None
    return check_value(spec, parts if len(src.fields) > 1 else parts[0])


def _check_fit(mp: Mapping_, d: Domain, mfile: str) -> None:
    """Every input of the domain has a source, and every name the mapping uses is the domain's."""
    missing = [s.name for s in d.inputs if s.name not in mp.inputs]
    unknown = [k for k in mp.inputs if d.input(k) is None]
    actions = sorted({a for a in (mp.label_actions or {}).values() if a not in d.actions})
    if missing or unknown or actions:
        raise _bad_map(mfile, "the mapping does not fit domain " + repr(d.name) + ": " + "; ".join(
            ([f"no source for {', '.join(missing)}"] if missing else [])
            + ([f"{', '.join(unknown)} not in the domain"] if unknown else [])
            + ([f"[label.actions] names {', '.join(actions)}, not actions of the domain"] if actions else [])))
    for spec in d.inputs:  # constants are checked once, here, rather than at every label
        src = mp.inputs[spec.name]
        if src.topic is None:
            try:
                check_value(spec, src.value)
            except Problem as p:
                raise _bad_map(mfile, f"the constant value of inputs.{spec.name} does not fit: {p.message}") from None


def read_ros2(path: str | Path, mapping: str | Path, domain: Domain | None = None, *, salvage: bool = False,
              notes: list[Diagnostic] | None = None) -> Examples:
    """Demonstrations from a ROS 2 bag, through the mapping file `mapping`."""
    file, mfile = str(path), str(mapping)
    mp = read_mapping(mapping)
    d = _domain(mp, domain, mfile)
    _check_fit(mp, d, mfile)
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise input_error(file, f"cannot read the file: {exc.strerror or exc}") from None
    if data[:len(MAGIC)] != MAGIC:
        raise input_error(file, "not an MCAP file (its first bytes are not the MCAP magic)")
    topics = {s.topic for s in (mp.label, *mp.inputs.values()) if s.topic is not None}
    sc = scan(data, lambda ch: ch.topic in topics)
    damage = None if sc.damage is None else input_error(
        file, f"{sc.damage.message} (at byte {sc.damage.offset})", hint=_hint("--salvage keeps what comes before"))
    if damage is not None and not salvage:
        raise damage
    present = {c.topic for c in sc.channels.values()}
    absent = sorted(topics - present)
    if absent:
        raise input_error(file, f"the bag has no topic {', '.join(absent)} (its topics: "
                                f"{', '.join(sorted(present)) or 'none'})", hint=_hint(f"fix the mapping {mfile}"))
    factory = DecoderFactory()
    decoded = {topic: _decode_topic(file, sc, topic, factory) for topic in sorted(topics)}
    return _align(file, mfile, mp, d, decoded, salvage, notes, damage)


# A ROS 2 service is recorded (rosbag2, since Iron) as events on the topic `NAME/_service_event`, whose
# schema is the service's `.srv` text (request, `---`, response) under the name `pkg/srv/Name_Event`. The
# messages are of the generated type `Name_Event`: the event's `info`, and a request and a response list of
# at most one element each (a request event carries the request, a response event the response). mcap_ros2
# parses the .srv text as a message definition and fails on `---`, so the event type is spelled out here.
_SEPARATOR = "=" * 80 + "\n"
_EVENT_INFO = ("MSG: service_msgs/ServiceEventInfo\nuint8 event_type\nbuiltin_interfaces/Time stamp\n"
               "uint8[16] client_gid\nint64 sequence_number\n")
_TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
_SERVICE_PARTS = ("request", "response")


def service_event_schema(schema: Schema) -> Schema | None:
    """The message definition of a service event topic's messages, or None for any other schema."""
    name = schema.name
    if schema.encoding != "ros2msg" or not re.fullmatch(r"\w+/srv/\w+_Event", name):
        return None
    try:
        text = schema.data.decode("utf-8")
    except UnicodeDecodeError:
        return None
    main, *deps = text.split(_SEPARATOR)
    lines = main.splitlines()
    cut = next((i for i, line in enumerate(lines) if line.strip() == "---"), None)
    if cut is None:
        return None
    pkg, base = name.split("/")[0], name.split("/")[-1][: -len("_Event")].replace("_", "")
    request, response = "\n".join(lines[:cut]) + "\n", "\n".join(lines[cut + 1:]) + "\n"
    # rosidl names may not hold `_`: the generated types get names of their own (they are never shown)
    head = (f"service_msgs/ServiceEventInfo info\n{pkg}/{base}Request[<=1] request\n"
            f"{pkg}/{base}Response[<=1] response\n")
    text = _SEPARATOR.join([head, _EVENT_INFO, _TIME, f"MSG: {pkg}/{base}Request\n{request}",
                            f"MSG: {pkg}/{base}Response\n{response}", *deps])
    return Schema(id=schema.id, name=f"{pkg}/{base}Event", encoding="ros2msg", data=text.encode("utf-8"))


def _decoder(file: str, factory: DecoderFactory, ch: Channel, schema: Schema | None) -> Callable[[bytes], object]:
    """mcap_ros2's decoder for a channel; a schema it cannot read is the bag's problem (exit 3), not ours."""
    if schema is not None:
        schema = service_event_schema(schema) or schema
    try:
        decoder = factory.decoder_for(ch.message_encoding, schema)
    except Exception as exc:  # mcap_ros2 raises its parser's many exception types on a bad definition
        what = f"{schema.name!r}" if schema is not None else "(none)"
        raise input_error(file, f"topic {ch.topic}: its message definition {what} cannot be read: {exc}",
                          hint=_hint("idipsc decodes ROS 2 messages (.msg) and service events (.srv)")) from None
    if decoder is None:
        raise input_error(file, f"topic {ch.topic} is not CDR with a ros2msg schema ({ch.message_encoding}); "
                                "idipsc decodes ROS 2 messages only", hint=_hint())
    return decoder


def _decode_topic(file: str, sc: Scan, topic: str, factory: DecoderFactory) -> tuple[np.ndarray, list[object]]:
    """One topic's messages decoded, and their log times, in log-time order."""
    times: list[int] = []
    msgs: list[object] = []
    for seg in sc.segments:
        ch = sc.channels[seg.channel]
        if ch.topic != topic:
            continue
        decoder = _decoder(file, factory, ch, sc.schemas.get(ch.schema_id))
        for k in range(len(seg)):
            try:
                msgs.append(decoder(seg.payload(k)))
            except Exception as exc:  # a damaged CDR payload: mcap_ros2 raises many kinds
                raise input_error(file, f"message {len(msgs) + 1} on {topic} does not decode: {exc}",
                                  hint=_hint("the bag is damaged")) from None
            times.append(int(seg.log_time[k]))
    stamps = np.array(times, dtype=np.uint64)  # log times are unsigned 64-bit nanoseconds
    order = np.argsort(stamps, kind="stable")
    return stamps[order], [msgs[i] for i in order.tolist()]


def _service_part(src: Source) -> str | None:
    """`request` or `response` when every field path of `src` starts in that list of a service event."""
    for part in _SERVICE_PARTS:
        if src.fields and all(f.startswith(f"{part}[") for f in src.fields):
            return part
    return None


def _messages_for(src: Source, decoded: dict[str, tuple[np.ndarray, list[object]]]) -> tuple[np.ndarray, list[object]]:
    """The messages a source reads: on a service event topic, a path into the request (or response) reads
    only the events that carry one."""
    assert src.topic is not None
    ts, ms = decoded[src.topic]
    part = _service_part(src)
    if part is None or not ms or not all(isinstance(getattr(m, part, None), list | tuple) for m in ms):
        return ts, ms
    keep = [i for i, m in enumerate(ms) if len(getattr(m, part))]
    return ts[keep], [ms[i] for i in keep]


def _align(file: str, mfile: str, mp: Mapping_, d: Domain,
           decoded: dict[str, tuple[np.ndarray, list[object]]], salvage: bool,
           notes: list[Diagnostic] | None, damage: InputFileError | None) -> Examples:
    assert mp.label.topic is not None
    ltimes, lmsgs = _messages_for(mp.label, decoded)
    sources = {name: _messages_for(src, decoded) for name, src in mp.inputs.items() if src.topic is not None}
    t0 = min((int(ts[0]) for ts, _ in decoded.values() if len(ts)), default=0)
    index = {a: i for i, a in enumerate(d.actions)}
    rows: list[tuple[int, int, dict[str, object]]] = []
    dropped = 0
    pending = damage
    for k, (tl, msg) in enumerate(zip(ltimes.tolist(), lmsgs, strict=True)):
        try:
            name = _label(mp, msg, mfile, d)
            state: dict[str, object] = {}
            for spec in d.inputs:
                src = mp.inputs[spec.name]
                msg_in = None
                if src.topic is not None:
                    ts, ms = sources[spec.name]
                    j = int(np.searchsorted(ts, tl, side="right")) - 1
                    if j < 0:
                        raise _NotYet
                    msg_in = ms[j]
                state[spec.name] = _value(spec, src, msg_in, mfile)
        except _NotYet:
            dropped += 1
            continue
        except Problem as p:
            pending = input_error(file, p.message, unit=f"label message on {mp.label.topic},", number=k + 1,
                                  t=(tl - t0) / 1e9, hint=p.hint)
            break
        rows.append((tl, index[name], state))
    if dropped and notes is not None:
        notes.append(Diagnostic("bad-demos", f"dropped {dropped} labels that come before the first message "
                                             "of some input topic", None, severity=Severity.WARNING,
                                location=file))
    n = len(rows)
    inputs: dict[str, Array] = {}
    for spec in d.inputs:
        dtype = np.bool_ if spec.kind == "bool" else np.float64
        inputs[spec.name] = np.array([r[2][spec.name] for r in rows], dtype=dtype).reshape(n, *spec.shape)
    nxt = np.array([r[1] for r in rows], dtype=np.int64)
    prev = np.concatenate([nxt[:1], nxt[:-1]]) if n else nxt.copy()
    t = (np.array([r[0] for r in rows], dtype=np.float64) - t0) / 1e9
    cols = Columns(inputs, prev, nxt, np.zeros(n, dtype=np.int64), t, np.ones(n),
                   [f"ros2:{Path(file).stem}"] * n, None)
    return finish(d, cols, file, "label", salvage=salvage, notes=notes, pending=pending)


def mapping_domains() -> Mapping[str, Domain]:
    """The domains a mapping file can name without a policy."""
    return BUILTIN_DOMAINS
