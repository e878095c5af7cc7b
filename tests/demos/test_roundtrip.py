"""Write -> read gives equal Examples, for every format; the fast MCAP path agrees with json.loads."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from idipsc.demos import fixed
from idipsc.demos.examples import Examples
from idipsc.demos.jsonl import read_jsonl, write_jsonl
from idipsc.demos.mcap_format import ExtraChannel, mcap_bytes, read_mcap, write_mcap
from idipsc.demos.mcap_scan import scan
from idipsc.demos.schema import TOPIC, demo_schema, domain_from_schema, schema_bytes
from idipsc.demos.validate import Collector
from idipsc.domain import SOCNAV

from .support import domains, examples_of, socnav_examples

_tmp = settings(suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
                deadline=None)


def _same_extra(a: Examples, b: Examples) -> bool:
    def norm(e: Examples) -> list[dict[str, object]]:
        return list(e.extra) if e.extra else [{} for _ in range(len(e))]

    return norm(a) == norm(b)


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_mcap_roundtrip_socnav(tmp_path: Path, compression: str) -> None:
    ex = socnav_examples(5000, seed=1)
    path = tmp_path / "d.mcap"
    write_mcap(path, ex, compression=compression)
    back = read_mcap(path)
    assert back.equals(ex)
    assert read_mcap(path, SOCNAV).equals(ex)


def test_jsonl_roundtrip_socnav(tmp_path: Path) -> None:
    ex = socnav_examples(300, seed=2)
    write_jsonl(tmp_path / "d.jsonl", ex)
    assert read_jsonl(tmp_path / "d.jsonl").equals(ex)
    assert read_jsonl(tmp_path / "d.jsonl", SOCNAV).equals(ex)


def test_mcap_is_deterministic() -> None:
    ex = socnav_examples(400, seed=3)
    assert mcap_bytes(ex) == mcap_bytes(socnav_examples(400, seed=3))


@given(data=st.data())
@settings(_tmp, max_examples=40)
def test_roundtrip_random_domains(tmp_path: Path, data: st.DataObject) -> None:
    domain = data.draw(domains())
    ex = data.draw(examples_of(domain, extras=True))
    for compression in ("zstd", "lz4", "none"):
        write_mcap(tmp_path / "r.mcap", ex, compression=compression)
        back = read_mcap(tmp_path / "r.mcap")
        assert back.equals(ex) and _same_extra(back, ex)
    write_jsonl(tmp_path / "r.jsonl", ex)
    back = read_jsonl(tmp_path / "r.jsonl")
    assert back.equals(ex) and _same_extra(back, ex)


def test_schema_rebuilds_domain_and_validates_messages() -> None:
    ex = socnav_examples(50, seed=4)
    assert domain_from_schema(schema_bytes(SOCNAV)) == SOCNAV
    schema = demo_schema(SOCNAV)
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    units = {k: v["x-unit"] for k, v in schema["properties"]["state"]["properties"].items()}  # type: ignore[index]
    assert units["robot_vel"] == "m/s" and units["human_pos"] == "m" and units["door_open"] == "1"
    layout = fixed.make_layout(SOCNAV, *fixed.widths(ex))
    for msg in fixed.encode(ex, layout):
        validator.validate(json.loads(msg))


def _payloads(data: bytes) -> list[bytes]:
    sc = scan(data, lambda c: c.topic == TOPIC)
    return [seg.payload(i) for seg in sc.segments for i in range(len(seg))]


@given(data=st.data())
@settings(deadline=None, max_examples=40)
def test_fast_path_equals_json_loads(data: st.DataObject) -> None:
    """Every canonical message decodes to exactly what json.loads and the general checks give."""
    domain = data.draw(domains())
    ex = data.draw(examples_of(domain))
    layout = fixed.make_layout(domain, *fixed.widths(ex))
    msgs = fixed.encode(ex, layout)
    canonical = [m for m in msgs if len(m) == layout.length]
    slow = Collector(domain)
    for m in canonical:
        slow.add(json.loads(m), 0.0)
    if not canonical:
        return
    matrix = np.frombuffer(b"".join(canonical), dtype=np.uint8).reshape(len(canonical), -1)
    cols, ok = fixed.decode(layout, matrix)
    ref = slow.columns()
    assert (ok | (np.abs(ref.episode) >= 10**18)).all()  # only 19-digit episodes are left to json.loads
    for name in ref.inputs:  # bit for bit, -0.0 included
        assert np.array_equal(cols.inputs[name][ok].view(np.uint8), ref.inputs[name][ok].view(np.uint8))
    for a, b in [(cols.prev, ref.prev), (cols.next, ref.next), (cols.episode, ref.episode), (cols.t, ref.t),
                 (cols.weight, ref.weight)]:
        assert np.array_equal(a[ok], b[ok])
    assert [s for s, k in zip(cols.source, ok, strict=True) if k] == [
        s for s, k in zip(ref.source, ok, strict=True) if k]


@given(data=st.data())
@settings(deadline=None, max_examples=40)
def test_array_encoder_equals_python_formatting(data: st.DataObject) -> None:
    """The byte-matrix writer gives exactly the bytes of one Python `%` per message."""
    domain = data.draw(domains())
    ex = data.draw(examples_of(domain, extras=True))
    layout = fixed.make_layout(domain, *fixed.widths(ex))
    assert fixed.encode(ex, layout) == fixed.encode_python(ex, layout)


@given(st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=1, max_size=200))
@settings(deadline=None, max_examples=200)
def test_float_formatting_is_pythons(values: list[float]) -> None:
    x = np.array(values)
    F, ok = fixed.format_floats(x)
    for i in np.flatnonzero(ok).tolist():
        assert F[i].tobytes().decode() == f"{values[i]: .16e}"
    common = np.abs(x[np.abs(x) > 0])
    common = common[(common > 1e-10) & (common < 1e20)]
    assert ok[np.isin(np.abs(x), common)].mean() > 0.9 if len(common) > 50 else True


@given(st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=1, max_size=200))
@settings(deadline=None, max_examples=200)
def test_float_fields_are_exact(values: list[float]) -> None:
    texts = [f"{v: .16e}" for v in values]
    fit = [t for t in texts if len(t) == fixed.FLOAT_W]
    if not fit:
        return
    vals, ok = fixed.parse_float_fields(np.frombuffer("".join(fit).encode(), dtype=np.uint8).reshape(-1, 23))
    assert ok.all()
    assert [struct.pack("<d", v) for v in vals] == [struct.pack("<d", float(t)) for t in fit]


def test_float_fields_half_way_and_bad_text() -> None:
    cases = [" 1.0000000000000001e+00", "-2.2250738585072014e-08", " 9.0071992547409925e+15",
             " 0.0000000000000000e+00", "-0.0000000000000000e+00", " 1.7976931348623157e+99"]
    F = np.frombuffer("".join(cases).encode(), dtype=np.uint8).reshape(-1, 23)
    vals, ok = fixed.parse_float_fields(F)
    assert ok.all() and [struct.pack("<d", v) for v in vals] == [struct.pack("<d", float(c)) for c in cases]
    bad = [" 1.0000000000000001e+0x", "+1.0000000000000001e+00", " 1.00000000000000a1e+00"]
    _, ok = fixed.parse_float_fields(np.frombuffer("".join(bad).encode(), dtype=np.uint8).reshape(-1, 23))
    assert not ok.any()


def test_hand_edited_messages_take_the_general_path(tmp_path: Path) -> None:
    """A canonical file whose messages were rewritten by another tool still reads, through json.loads."""
    ex = socnav_examples(30, seed=5)
    write_mcap(tmp_path / "a.mcap", ex)
    msgs = _payloads((tmp_path / "a.mcap").read_bytes())
    body = json.loads(msgs[7])
    body["state"]["goal"] = [1.25, -3.5]
    msgs[7] = json.dumps(body).encode()  # same content otherwise, other layout
    msgs[8] = msgs[8].replace(b'"t":', b'"t" :', 1)  # one blank more
    from .support import demo_mcap

    demo_mcap(tmp_path / "b.mcap", msgs)
    back = read_mcap(tmp_path / "b.mcap")
    assert np.array_equal(back.inputs["goal"][7], [1.25, -3.5])
    keep = np.ones(len(ex), dtype=bool)
    keep[7] = False
    assert back.subset(keep).equals(ex.subset(keep))


def test_extra_channels_are_stored_and_ignored(tmp_path: Path) -> None:
    ex = socnav_examples(100, seed=6)
    scene = ExtraChannel("/idips/scene", "foxglove.SceneUpdate", "jsonschema", b"{}", "json",
                         [(i * 50_000_000, b'{"entities":[]}') for i in range(150)])
    write_mcap(tmp_path / "s.mcap", ex, extra_channels=[scene])
    assert read_mcap(tmp_path / "s.mcap").equals(ex)
    sc = scan((tmp_path / "s.mcap").read_bytes(), lambda c: c.topic == "/idips/scene")
    assert sc.count() == 150 and sc.damage is None
    assert mcap_bytes(ex, extra_channels=[scene]) == mcap_bytes(ex, extra_channels=[scene])


def test_writer_refuses_nan() -> None:
    ex = socnav_examples(5)
    ex.inputs["goal"][2, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        mcap_bytes(ex)
