"""Issue 20, classes 6 and 7: bad demonstration files never crash, hang or lose data.

Each class has a regression test through the real CLI, and each reader (pips JSON, JSON lines, MCAP, ROS 2
bags) a hypothesis fuzz test of the contract: exit 0 or 3, never 70, never a traceback, within 20 s, and
for a bad file one error naming the file. Damaged and merged files are written by the real `mcap` library.
"""

from __future__ import annotations

import copy
import io
import json
import math
import time
import tracemalloc
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_ros2.writer import Writer as Ros2Writer

from idipsc.cli import main
from idipsc.cli.import_pips import DEFAULT_OBSTACLES
from idipsc.demos.jsonl import jsonl_text, read_jsonl, write_jsonl
from idipsc.demos.load import load_demos
from idipsc.demos.mcap_format import mcap_bytes
from idipsc.demos.pips import write_pips
from idipsc.demos.ros2 import DOC, read_ros2
from idipsc.demos.schema import FORMAT, SCHEMA_NAME, TOPIC, demo_schema, schema_bytes
from idipsc.diagnostics import Diagnostic, InputFileError
from idipsc.domain import SOCNAV, Domain, InputSpec
from idipsc.pips_import import import_pips

from .support import PIPS, socnav_examples

ROS2 = Path(__file__).resolve().parents[1] / "data" / "ros2"
SERVICES = ROS2 / "only_services.mcap"
MERGED = PIPS / "experiments" / "nice_dipr" / "merged.json"
_STEPS: list[dict[str, Any]] = json.loads(MERGED.read_text())[:12]  # a real pips recording, cut short


def _cli(args: list[str]) -> tuple[int, str]:
    """Run idipsc; the contract of every bad input: no exit 70, no traceback, within 20 s."""
    began = time.monotonic()
    result = CliRunner().invoke(main, args)
    assert time.monotonic() - began < 20, args
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    assert result.exit_code != 70 and "Traceback" not in result.stderr, result.stderr
    assert "internal error" not in result.stderr, result.stderr
    return result.exit_code, result.stderr


def _bad(args: list[str], file: Path, *words: str) -> str:
    """`args` exits 3 with one error that names `file` and says `words`."""
    code, err = _cli(args)
    assert code == 3, err
    assert err.count("error[") == 1 and str(file) in err, err
    for w in words:
        assert w in err, err
    return err


@pytest.fixture(scope="module")
def pips_policy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A pips policy imported as idipsc reads it: its domain has the obstacle list `human_states[10]`."""
    out = tmp_path_factory.mktemp("pips") / "srtr.asp"
    text = import_pips(PIPS / "experiments" / "nice_srtr" / "srtr", obstacles=DEFAULT_OBSTACLES)
    out.write_text(text, encoding="utf-8")
    return out


# ---- class 6: demonstration files -----------------------------------------------------------------

def _set(steps: list[dict[str, Any]], i: int, var: str, key: str, value: object) -> list[dict[str, Any]]:
    out = copy.deepcopy(steps)
    if value is _DELETE:
        del out[i][var][key]
    else:
        out[i][var][key] = value
    return out


_DELETE = object()
PIPS_DAMAGE: dict[str, Any] = {
    # a string, NaN, infinity, an integer no float holds, a missing value, a list of three, a bool
    "string": lambda s: _set(s, 3, "front_p", "value", "abc"),
    "nan": lambda s: _set(s, 3, "front_p", "value", [math.nan, 1.0]),
    "infinity": lambda s: _set(s, 3, "goal", "value", [1.0, math.inf]),
    "huge int": lambda s: _set(s, 3, "door_state", "value", 10**400),
    "no value": lambda s: _set(s, 3, "target", "value", _DELETE),
    "three numbers": lambda s: _set(s, 3, "target", "value", [1.0, 2.0, 3.0]),
    "bool for num": lambda s: _set(s, 3, "door_state", "value", True),
    "string pose": lambda s: [*s[:3], {**s[3], "human_states": [{"pose": ["a", 1.0]}]}, *s[4:]],
    "nan pose": lambda s: [*s[:3], {**s[3], "human_states": [{"pose": [math.nan, 1.0]}]}, *s[4:]],
    "no pose": lambda s: [*s[:3], {**s[3], "human_states": [{"pos": [1.0, 1.0]}]}, *s[4:]],
}


@pytest.mark.parametrize("case", sorted(PIPS_DAMAGE))
def test_bad_pips_values_exit_3_in_every_reading(tmp_path: Path, pips_policy: Path, case: str) -> None:
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(PIPS_DAMAGE[case](_STEPS)))
    runs = [["demos", "info", str(path), *d] for d in ([], ["--domain", "socnav"])]
    codes = []
    for args in [*runs, ["check", str(pips_policy), str(path)]]:
        code, err = _cli(args)  # never a crash; a reading that uses the damaged variable names its place
        assert code in (0, 3), err
        assert code == 0 or (err.count("error[") == 1 and f"{path}: timestep 4" in err), err
        codes.append(code)
    assert 3 in codes


def test_a_nan_slot_is_refused_not_taken_for_an_absent_human(tmp_path: Path) -> None:
    path = tmp_path / "nan.json"
    path.write_text(json.dumps(PIPS_DAMAGE["nan"](_STEPS)))
    _bad(["demos", "info", str(path), "--domain", "socnav"], path, "front_p is not finite", "timestep 4")


def test_a_time_variable_that_is_not_a_number(tmp_path: Path) -> None:
    steps = [{**s, "t": {"name": "t", "type": "NUM", "dim": [0, 1, 0], "value": 0.1 * i}}
             for i, s in enumerate(_STEPS)]
    steps[5]["t"]["value"] = "later"
    path = tmp_path / "t.json"
    path.write_text(json.dumps(steps))
    for domain in ([], ["--domain", "socnav"]):
        _bad(["demos", "info", str(path), *domain], path, "timestep 6")


@pytest.mark.parametrize("varmap", [
    '{"DoorState": "door_open > 1.2.3"}', '{"DoorState": "door_open > e"}', '{"DoorState": "door_open > nan"}',
    '{"front_p": 1.5}', '{"front_p": "human_pos[0] >"}', "[1.5]",
])
def test_a_bad_variable_map_names_the_map(tmp_path: Path, varmap: str) -> None:
    vm = tmp_path / "vm.json"
    vm.write_text(varmap)
    _bad(["demos", "info", str(MERGED), "--domain", "socnav", "--varmap", str(vm)], vm)


@pytest.mark.parametrize("text", ["front_p = 1.5\n", "[varmap]\nfront_p = 1.5\n", 'DoorState = "door_open > 1e999"\n'])
def test_a_toml_variable_map_with_floats(tmp_path: Path, text: str) -> None:
    vm = tmp_path / "vm.toml"
    vm.write_text(text)
    _bad(["demos", "info", str(MERGED), "--domain", "socnav", "--varmap", str(vm)], vm)


def _huge_domain(size: int) -> Domain:
    return Domain("big", ("A", "B"), (InputSpec("x", "num", size=size),))


def test_a_schema_declaring_huge_sizes_allocates_nothing(tmp_path: Path) -> None:
    body = json.dumps({"prev": "A", "next": "A", "state": {"x": [1.0, 2.0]}}).encode()
    mcap = tmp_path / "huge.mcap"
    with mcap.open("wb") as f:
        w = Writer(f)
        w.start()
        w.add_metadata("idips", {"format": FORMAT, "domain": "big"})
        sid = w.register_schema(SCHEMA_NAME, "jsonschema", schema_bytes(_huge_domain(10**9)))
        # the layout hint is what made the reader lay out a billion fields
        cid = w.register_channel(TOPIC, "json", sid, {"idips.layout": "fixed/1", "idips.action_width": "1",
                                                      "idips.source_width": "1"})
        for i in range(3):
            w.add_message(cid, log_time=i, data=body, publish_time=i)
        w.finish()  # type: ignore[no-untyped-call]
    jsonl = tmp_path / "huge.jsonl"
    header = {"idips": {"format": FORMAT, "domain": "big", "schema": demo_schema(_huge_domain(10**9))}}
    jsonl.write_text(json.dumps(header) + "\n" + body.decode() + "\n")
    many = Domain("big", ("A",), tuple(InputSpec(f"x{i}", "vec", size=4000) for i in range(10)))
    header = {"idips": {"format": FORMAT, "domain": "big", "schema": demo_schema(many)}}
    (tmp_path / "many.jsonl").write_text(json.dumps(header) + "\n")
    tracemalloc.start()
    try:
        _bad(["demos", "info", str(mcap)], mcap, "declares 1000000000 values")
        _bad(["demos", "info", str(jsonl)], jsonl, "declares 1000000000 values")
        _bad(["demos", "info", str(tmp_path / "many.jsonl")], tmp_path / "many.jsonl", "80000 values")
        assert tracemalloc.get_traced_memory()[1] < 50 << 20
    finally:
        tracemalloc.stop()


def test_json_lines_are_streamed(tmp_path: Path) -> None:
    """The reader keeps the examples' columns, never the parsed records of the whole file: 12000 socnav
    lines (6.5 MB of text) read in a few MB more than their 2.6 MB of examples; reading the file whole took
    over 70 MB (6.2 GB for a million lines)."""
    ex = socnav_examples(12_000, seed=5)
    path = tmp_path / "many.jsonl"
    write_jsonl(path, ex)
    assert path.read_text() == jsonl_text(ex)  # written a batch at a time, the same text
    tracemalloc.start()
    try:
        back = read_jsonl(path, SOCNAV)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert back.equals(ex)
    assert peak < 12 << 20, f"{peak / 2**20:.0f} MB"


def test_a_pips_file_written_by_idipsc_reads_back_with_its_humans_and_door(tmp_path: Path) -> None:
    ex = socnav_examples(300, seed=4, episodes=1)
    ex.inputs["door_open"][:150] = False  # a door that opens half-way: written and read back
    path = tmp_path / "round.json"
    write_pips(path, ex)
    notes: list[Diagnostic] = []
    back = load_demos(path, SOCNAV, notes=notes)
    assert not notes  # nothing defaulted: the file has every input
    for spec in SOCNAV.inputs:
        assert np.array_equal(back.inputs[spec.name], ex.inputs[spec.name]), spec.name
    assert np.array_equal(back.prev, ex.prev) and np.array_equal(back.next, ex.next)
    code, _ = _cli(["demos", "convert", str(path), str(tmp_path / "again.json"), "--domain", "socnav"])
    again = load_demos(tmp_path / "again.json", SOCNAV)
    assert code == 0 and all(np.array_equal(again.inputs[k], back.inputs[k]) for k in back.inputs)


# ---- class 7: merged recordings -------------------------------------------------------------------

def _messages(data: bytes) -> list[tuple[int, int, bytes]]:
    reader = make_reader(io.BytesIO(data))
    return [(m.log_time, m.sequence, m.data) for _s, _c, m in reader.iter_messages()]


def _merged(path: Path, *, coalesce: bool, concat: bool = False, other: Domain | None = None) -> Path:
    """Two recordings in one file, as `mcap merge` (interleaved by log time) or `mcap concat` (the second
    after the first) write them: one channel each, or one shared channel (coalesced)."""
    a = _messages(mcap_bytes(socnav_examples(40, seed=1, episodes=2)))
    b = _messages(mcap_bytes(socnav_examples(30, seed=2, episodes=2)))
    if concat:
        b = [(t + a[-1][0] + 100_000_000, s, d) for t, s, d in b]
    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="", library="a merging tool")
        w.add_metadata("idips", {"format": FORMAT, "domain": "socnav"})
        sid = w.register_schema(SCHEMA_NAME, "jsonschema", schema_bytes(SOCNAV))
        c1 = w.register_channel(TOPIC, "json", sid)
        sid2 = sid if other is None else w.register_schema(SCHEMA_NAME, "jsonschema", schema_bytes(other))
        c2 = c1 if coalesce else w.register_channel(TOPIC, "json", sid2, {"from": "second"})
        for t, k, seq, data in sorted([(t, 0, s, d) for t, s, d in a] + [(t, 1, s, d) for t, s, d in b]):
            w.add_message(c2 if k else c1, log_time=t, data=data, publish_time=t, sequence=seq)
        w.finish()  # type: ignore[no-untyped-call]
    return path


@pytest.mark.parametrize("concat", [False, True])
def test_merged_recordings_with_a_channel_each_keep_their_episodes_apart(tmp_path: Path, concat: bool) -> None:
    path = _merged(tmp_path / "m.mcap", coalesce=False, concat=concat)
    notes: list[Diagnostic] = []
    ex = load_demos(path, None, notes=notes)
    assert len(ex) == 70 and sorted(set(ex.episode.tolist())) == [0, 1, 2, 3]
    assert len(notes) == 1 and "2 recordings" in notes[0].message and "renumbered" in notes[0].message
    code, err = _cli(["demos", "info", str(path)])
    assert code == 0 and "renumbered" in err


@pytest.mark.parametrize("concat", [False, True])
def test_recordings_merged_into_one_channel_are_refused_clearly(tmp_path: Path, concat: bool) -> None:
    path = _merged(tmp_path / "m.mcap", coalesce=True, concat=concat)
    _bad(["demos", "info", str(path)], path, "joins recordings", "sequence number 0", "its own file")
    code, err = _cli(["demos", "info", "--salvage", str(path)])
    assert code == 0 and "kept" in err  # the messages before the second recording began


def test_merged_recordings_of_two_domains_are_refused(tmp_path: Path) -> None:
    other = Domain("socnav", SOCNAV.actions, SOCNAV.inputs[:-1])
    path = _merged(tmp_path / "m.mcap", coalesce=False, other=other)
    _bad(["demos", "info", str(path)], path, "different domains")


def test_json_lines_joined_with_cat_keep_their_episodes_apart(tmp_path: Path) -> None:
    a, b = socnav_examples(30, seed=1, episodes=2), socnav_examples(20, seed=2, episodes=2)
    path = tmp_path / "ab.jsonl"
    path.write_text(jsonl_text(a) + jsonl_text(b))
    notes: list[Diagnostic] = []
    ex = read_jsonl(path, notes=notes)
    assert len(ex) == 50 and len(notes) == 1 and "lines 1, 32" in notes[0].message
    assert set(ex.episode[:30].tolist()) == set(a.episode.tolist())
    assert set(ex.episode[30:].tolist()).isdisjoint(ex.episode[:30].tolist())
    other = Domain("other", ("A",), (InputSpec("x", "num"),))
    c = socnav_examples(1)
    mixed = tmp_path / "mixed.jsonl"
    mixed.write_text(jsonl_text(c) + json.dumps({"idips": {"format": FORMAT, "domain": "other",
                                                           "schema": demo_schema(other)}}) + "\n")
    _bad(["demos", "info", str(mixed)], mixed, "line 3", "different domains")


# ---- class 7: ROS 2 mappings and bags -------------------------------------------------------------

_CONSTANTS = """
goal = { value = [8.0, 0.0] }
target = { value = [1.0, 0.0] }
human_pos = { value = [[100.0, 0.0], [100.0, 0.0], [100.0, 0.0]] }
human_vel = { value = [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]] }
human_present = { value = [false, false, false] }
door_pos = { value = [100.0, 0.0] }
"""
SERVICE_MAP = """domain = "socnav"
[label]
topic = "/add_two_ints/_service_event"
field = "request[0].a"
[label.actions]
1 = "GoAlone"
2 = "GoAlone"
3 = "Halt"
4 = "Halt"
5 = "GoAlone"
6 = "GoAlone"
[inputs]
robot_vel = { topic = "/add_two_ints/_service_event", fields = ["request[0].a", "request[0].b"] }
door_open = { value = true }
""" + _CONSTANTS


def test_a_label_on_a_service_event_topic_of_a_real_bag(tmp_path: Path) -> None:
    (tmp_path / "svc.toml").write_text(SERVICE_MAP)
    ex = read_ros2(SERVICES, tmp_path / "svc.toml")
    assert len(ex) == 6  # one example per request; the six responses carry no request
    assert [SOCNAV.actions[a] for a in ex.next] == ["GoAlone", "GoAlone", "Halt", "Halt", "GoAlone", "GoAlone"]
    assert ex.inputs["robot_vel"].tolist() == [[float(a), 3.0] for a in range(1, 7)]
    (tmp_path / "sum.toml").write_text(SERVICE_MAP.replace('field = "request[0].a"', 'field = "response[0].sum"'))
    with pytest.raises(InputFileError, match="label 7 has no entry") as info:
        read_ros2(SERVICES, tmp_path / "sum.toml")  # the responses' sums: 4, 5, 6, then 7
    assert "label message on /add_two_ints/_service_event, 4" in str(info.value.diagnostics[0].location)


def test_a_message_definition_the_decoder_cannot_read_is_exit_3(tmp_path: Path) -> None:
    bag = tmp_path / "odd.mcap"
    with bag.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros2")
        sid = w.register_schema("pkg/msg/Odd", "ros2msg", b"this is not --- a definition ???\n")
        cid = w.register_channel("/odd", "cdr", sid)
        w.add_message(cid, log_time=1, data=b"\x00\x01\x00\x00", publish_time=1)
        w.finish()  # type: ignore[no-untyped-call]
    mapping = tmp_path / "odd.toml"
    mapping.write_text('domain = "socnav"\n[label]\ntopic = "/odd"\n[inputs]\nrobot_vel = { value = [0.0, 0.0] }\n'
                       "door_open = { value = true }\n" + _CONSTANTS)
    _bad(["demos", "info", str(bag), "--mapping", str(mapping)], bag, "/odd", "cannot be read")


VECTOR3 = "float64 x\nfloat64 y\nfloat64 z\n"


def _vector_bag(path: Path) -> Path:
    with path.open("wb") as f:
        w = Ros2Writer(f)
        vec = w.register_msgdef("geometry_msgs/msg/Vector3", VECTOR3)
        text = w.register_msgdef("std_msgs/msg/String", "string data\n")
        for k in range(5):
            w.write_message("/vel", vec, {"x": 0.5 * k, "y": -0.25 * k, "z": 0.0}, log_time=100_000_000 * k)
            w.write_message("/action", text, {"data": "Halt" if k > 2 else "GoAlone"},
                            log_time=100_000_000 * k + 10)
        w.finish()  # type: ignore[no-untyped-call]
    return path


VECTOR_MAP = """domain = "socnav"
[label]
topic = "/action"
[inputs]
robot_vel = { topic = "/vel", field = "" }
door_open = { value = true }
""" + _CONSTANTS


def test_a_topic_whose_whole_message_is_the_value(tmp_path: Path) -> None:
    bag = _vector_bag(tmp_path / "vel.mcap")
    (tmp_path / "vel.toml").write_text(VECTOR_MAP)
    ex = read_ros2(bag, tmp_path / "vel.toml")
    assert ex.inputs["robot_vel"].tolist() == [[0.5 * k, -0.25 * k] for k in range(5)]
    assert [SOCNAV.actions[a] for a in ex.next] == ["GoAlone"] * 3 + ["Halt"] * 2


BAD_MAPPINGS = {
    "constant label": ('topic = "/action"', 'value = "GoAlone"', "[label] needs `topic`"),
    "label without topic": ('topic = "/action"\n', "", "[label] needs `topic`"),
    "label fields": ('topic = "/action"', 'topic = "/action"\nfields = ["data"]', "one `field`"),
    "typo in a source": ('field = ""', 'feild = ""', "unknown key(s) feild"),
    "typo at the top": ('domain = "socnav"', 'domian = "socnav"', "unknown key(s) domian"),
    "value and topic": ("door_open = { value = true }", 'door_open = { value = true, topic = "/vel" }',
                        "both a constant"),
    "constant of another shape": ("door_open = { value = true }", "door_open = { value = 1 }",
                                  "constant value of inputs.door_open"),
    "field and fields": ('field = ""', 'field = "", fields = ["x", "y"]', "both `field` and `fields`"),
    "bad path": ('field = ""', 'field = "x..y"', "needs `topic`"),
}


@pytest.mark.parametrize("case", sorted(BAD_MAPPINGS))
def test_a_bad_mapping_is_exit_3_naming_it_and_its_documentation(tmp_path: Path, case: str) -> None:
    old, new, words = BAD_MAPPINGS[case]
    bag = _vector_bag(tmp_path / "vel.mcap")
    mapping = tmp_path / "bad.toml"
    assert old in VECTOR_MAP
    mapping.write_text(VECTOR_MAP.replace(old, new, 1))
    err = _bad(["demos", "info", str(bag), "--mapping", str(mapping)], mapping, words)
    assert "docs/DEMOS.md" in err


def test_every_hint_about_a_bag_points_at_the_documentation(tmp_path: Path) -> None:
    bag = _vector_bag(tmp_path / "vel.mcap")
    for old, new in [('topic = "/action"', 'topic = "/vel"'),  # a Vector3 is no action name
                     ('field = ""', 'field = "w"')]:  # no such field
        mapping = tmp_path / "m.toml"
        mapping.write_text(VECTOR_MAP.replace(old, new, 1))
        with pytest.raises(InputFileError) as info:
            read_ros2(bag, mapping)
        assert DOC in info.value.diagnostics[0].notes[-1]


# ---- fuzz: every reader keeps the contract --------------------------------------------------------

_fuzz = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                       HealthCheck.too_slow])
_json = st.recursive(st.none() | st.booleans() | st.floats() | st.integers(-(2**70), 2**70) | st.text(max_size=4),
                     lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner,
                                                                                 max_size=3), max_leaves=5)


def _paths(value: object, at: tuple[object, ...] = ()) -> list[tuple[object, ...]]:
    out = [at] if at else []
    if isinstance(value, dict):
        for k, v in value.items():
            out += _paths(v, (*at, k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            out += _paths(v, (*at, i))
    return out


@st.composite
def _retyped(draw: st.DrawFn, base: object) -> object:
    """`base` with a few values replaced by JSON values of any type, or deleted."""
    out = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(out)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent: Any = out
        for step in path[:-1]:
            parent = parent[step]
        if draw(st.booleans()) and isinstance(parent, dict):
            del parent[path[-1]]
        else:
            parent[path[-1]] = draw(_json)
    return out


_edits = st.lists(st.tuples(st.integers(0, 3), st.integers(0, 10**6), st.integers(0, 255)), min_size=1,
                  max_size=4)


def _mutate(data: bytes, edits: list[tuple[int, int, int]]) -> bytes:
    """Byte damage: overwrite, insert, delete, truncate."""
    out = bytearray(data)
    for kind, pos, value in edits:
        if not out:
            break
        p = pos % len(out)
        if kind == 0:
            out[p] = value
        elif kind == 1:
            out.insert(p, value)
        elif kind == 2:
            del out[p]
        else:
            del out[p:]
    return bytes(out)


def _contract(path: Path, *extra: str) -> None:
    for domain in ([], ["--domain", "socnav"]):
        code, err = _cli(["demos", "info", str(path), *domain, *extra])
        assert code in (0, 3), err
        if code == 3:
            assert err.count("error[") == 1 and str(path.name) in err, err


@given(steps=_retyped(_STEPS[:6]), cut=st.one_of(st.none(), st.integers(0, 4000)),
       edits=st.one_of(st.none(), _edits))
@_fuzz
def test_fuzz_pips_values(tmp_path: Path, steps: object, cut: int | None,
                          edits: list[tuple[int, int, int]] | None) -> None:
    data = json.dumps(steps).encode()
    data = data if cut is None else data[:cut]
    (tmp_path / "f.json").write_bytes(data if edits is None else _mutate(data, edits))
    _contract(tmp_path / "f.json")


_RECORDS = jsonl_text(socnav_examples(8, seed=3)).splitlines()


@given(records=_retyped([json.loads(line) for line in _RECORDS]), edits=st.one_of(st.none(), _edits))
@_fuzz
def test_fuzz_json_lines(tmp_path: Path, records: object, edits: list[tuple[int, int, int]] | None) -> None:
    assert isinstance(records, list)
    data = ("\n".join(json.dumps(r) for r in records) + "\n").encode()
    (tmp_path / "f.jsonl").write_bytes(data if edits is None else _mutate(data, edits))
    _contract(tmp_path / "f.jsonl")


_MCAP = {c: mcap_bytes(socnav_examples(30, seed=6), compression=c) for c in ("zstd", "lz4", "none")}


@given(compression=st.sampled_from(sorted(_MCAP)), edits=_edits, salvage=st.booleans())
@_fuzz
def test_fuzz_mcap_bytes(tmp_path: Path, compression: str, edits: list[tuple[int, int, int]], salvage: bool) -> None:
    (tmp_path / "f.mcap").write_bytes(_mutate(_MCAP[compression], edits))
    _contract(tmp_path / "f.mcap", *(["--salvage"] if salvage else []))


@given(records=_retyped([json.loads(line) for line in _RECORDS[1:4]]))
@_fuzz
def test_fuzz_mcap_messages(tmp_path: Path, records: object) -> None:
    """Messages of any JSON type, in a file the real mcap writer wrote."""
    assert isinstance(records, list)
    with (tmp_path / "f.mcap").open("wb") as f:
        w = Writer(f)
        w.start()
        w.add_metadata("idips", {"format": FORMAT, "domain": "socnav"})
        cid = w.register_channel(TOPIC, "json", w.register_schema(SCHEMA_NAME, "jsonschema", schema_bytes(SOCNAV)))
        for i, r in enumerate(records):
            w.add_message(cid, log_time=i, data=json.dumps(r).encode(), publish_time=i, sequence=i)
        w.finish()  # type: ignore[no-untyped-call]
    _contract(tmp_path / "f.mcap")


@given(which=st.sampled_from(["seek", "services"]), edits=_edits)
@_fuzz
def test_fuzz_ros2_bags(tmp_path: Path, which: str, edits: list[tuple[int, int, int]]) -> None:
    bag, mapping = (ROS2 / "test_bag_for_seek_0.mcap", ROS2 / "seek.toml") if which == "seek" else (SERVICES, None)
    if mapping is None:
        mapping = tmp_path / "svc.toml"
        mapping.write_text(SERVICE_MAP)
    (tmp_path / "f.mcap").write_bytes(_mutate(bag.read_bytes(), edits))
    code, err = _cli(["demos", "info", str(tmp_path / "f.mcap"), "--mapping", str(mapping)])
    assert code in (0, 3), err
