"""ROS 2 bags (MCAP with CDR messages) read as demonstrations through a small TOML mapping file."""

from __future__ import annotations

import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap_ros2.decoder import DecoderFactory

from idipsc.demos.examples import Examples
from idipsc.demos.mcap_scan import MAGIC, scan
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


def _bad_map(file: str, message: str) -> InputFileError:
    return input_error(file, message, hint="see \"ROS 2 bags\" in docs/DEMOS.md for the mapping file")


def _source(file: str, where: str, raw: object, default_field: str | None) -> Source:
    if not isinstance(raw, dict):
        raise _bad_map(file, f"{where} should be a table with `topic` and `field`, or `value`")
    if "value" in raw:
        return Source(None, (), raw["value"])
    topic = raw.get("topic")
    fields = raw.get("fields", [raw.get("field", default_field)])
    if not isinstance(topic, str) or not isinstance(fields, list) or not fields or \
            not all(isinstance(f, str) and all(_STEP.fullmatch(p) for p in f.split(".")) for f in fields):
        raise _bad_map(file, f"{where} needs `topic` (text) and `field` (a path like twist.twist.linear) "
                             "or `fields` (a list of paths)")
    return Source(topic, tuple(fields))


def read_mapping(path: str | Path) -> Mapping_:
    """Parse a mapping file; bad files give one InputFileError naming it."""
    file = str(path)
    try:
        raw = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError) as exc:
        raise _bad_map(file, f"cannot read the mapping file: {exc}") from None
    domain = raw.get("domain")
    if domain is not None and not isinstance(domain, str):
        raise _bad_map(file, "`domain` should be a domain name")
    if "label" not in raw:
        raise _bad_map(file, "the mapping has no [label] table (the topic of the action labels)")
    inputs = raw.get("inputs", {})
    if not isinstance(inputs, dict):
        raise _bad_map(file, "[inputs] should be a table of input name -> source")
    return Mapping_(domain, _source(file, "[label]", raw["label"], "data"),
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
    except (AttributeError, IndexError, TypeError):
        raise Problem(f"the label message has no field {mp.label.fields[0]}",
                      f"check [label] in {mfile}") from None
    if mp.label_actions is None:
        if not isinstance(raw, str) or raw not in d.actions:
            raise Problem(f"label {raw!r} is not an action of domain {d.name!r}",
                          f"its actions are {', '.join(d.actions)}; a field of codes needs [label.actions]")
        return raw
    code = _code(raw)
    if code is None or code not in mp.label_actions:
        raise Problem(f"label {raw!r} has no entry in [label.actions]",
                      f"its entries: {', '.join(sorted(mp.label_actions))} (in {mfile})")
    return mp.label_actions[code]


def _get(msg: object, path: str) -> object:
    """The value at a field path (`poses[1].position`) of a decoded message."""
    cur = msg
    for part in path.split("."):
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
    if isinstance(v, (np.floating, np.integer)):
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
    except (AttributeError, IndexError, TypeError):
        raise Problem(f"the message has no field {' / '.join(src.fields)} for input {spec.name}",
                      f"check the field path in the mapping ({where})") from None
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
        file, f"{sc.damage.message} (at byte {sc.damage.offset})", hint="--salvage keeps what comes before")
    if damage is not None and not salvage:
        raise damage
    present = {c.topic for c in sc.channels.values()}
    absent = sorted(topics - present)
    if absent:
        raise input_error(file, f"the bag has no topic {', '.join(absent)} (its topics: "
                                f"{', '.join(sorted(present)) or 'none'})", hint=f"fix the mapping {mfile}")
    factory = DecoderFactory()
    decoded: dict[str, tuple[np.ndarray, list[object]]] = {}
    for topic in sorted(topics):
        times: list[int] = []
        msgs: list[object] = []
        for seg in sc.segments:
            ch = sc.channels[seg.channel]
            if ch.topic != topic:
                continue
            decoder = factory.decoder_for(ch.message_encoding, sc.schemas.get(ch.schema_id))
            if decoder is None:
                raise input_error(file, f"topic {topic} is not CDR with a ros2msg schema "
                                        f"({ch.message_encoding}); idipsc decodes ROS 2 messages only")
            for k in range(len(seg)):
                try:
                    msgs.append(decoder(seg.payload(k)))
                except Exception as exc:  # a damaged CDR payload: mcap_ros2 raises many kinds
                    raise input_error(file, f"message {len(msgs) + 1} on {topic} does not decode: {exc}",
                                      hint="the bag is damaged") from None
                times.append(int(seg.log_time[k]))
        order = np.argsort(np.array(times, dtype=np.int64), kind="stable")
        decoded[topic] = (np.array(times, dtype=np.int64)[order], [msgs[i] for i in order.tolist()])
    return _align(file, mfile, mp, d, decoded, salvage, notes, damage)


def _align(file: str, mfile: str, mp: Mapping_, d: Domain,
           decoded: dict[str, tuple[np.ndarray, list[object]]], salvage: bool,
           notes: list[Diagnostic] | None, damage: InputFileError | None) -> Examples:
    assert mp.label.topic is not None
    ltimes, lmsgs = decoded[mp.label.topic]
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
                    ts, ms = decoded[src.topic]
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
