"""Our recordings through the official `mcap` library: decoded with our DecoderFactory, and rewritten by its
writer in other shapes (unchunked, lz4, zstd, no summary, no CRCs, out of log-time order, chunks of several
compressed frames) that the project's reader must read into the same examples."""

from __future__ import annotations

from pathlib import Path

import pytest
from mcap.exceptions import DecoderNotFoundError
from mcap.reader import make_reader
from mcap.records import Schema
from mcap.writer import CompressionType, IndexType, Writer

from idipsc.demos.mcap_format import DecoderFactory, read_mcap
from idipsc.demos.schema import SCHEMA_NAME, TOPIC, schema_bytes
from idipsc.diagnostics import Diagnostic, InputFileError
from idipsc.domain import SOCNAV
from idipsc.sim.foxglove import TOPIC as SCENE_TOPIC

from .mcap_shapes import SHAPES, chunks, rewrite, short_recording, shuffled, two_frame_chunks
from .support import body_bytes, good_body


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("rec") / "demos.mcap"
    short_recording(path)
    return path


def test_the_decoder_factory_decodes_every_channel_of_a_recording(tmp_path: Path) -> None:
    rec = short_recording(tmp_path / "demos.mcap")
    ex = rec.examples
    with (tmp_path / "demos.mcap").open("rb") as f:
        with pytest.raises(DecoderNotFoundError):  # what a user's script meets without the factory
            next(iter(make_reader(f).iter_decoded_messages()))
        f.seek(0)
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        decoded = list(reader.iter_decoded_messages())
    demos = [(m, d) for _s, c, m, d in decoded if c.topic == TOPIC]
    scenes = [(m, d) for _s, c, m, d in decoded if c.topic == SCENE_TOPIC]
    assert {c.topic for _s, c, _m, _d in decoded} == {TOPIC, SCENE_TOPIC}
    assert len(demos) == len(scenes) == len(ex) > 50
    for i, (msg, body) in enumerate(demos):
        assert isinstance(body, dict)
        assert body["prev"] == SOCNAV.actions[ex.prev[i]] and body["next"] == SOCNAV.actions[ex.next[i]]
        assert body["episode"] == ex.episode[i] and body["t"] == ex.t[i]  # the writer keeps floats exact
        assert body["state"] == ex.state(i)
        assert msg.log_time == round(ex.t[i] * 1e9)
    for (msg, scene), (demo_msg, _) in zip(scenes, demos, strict=True):
        assert isinstance(scene, dict) and [e["id"] for e in scene["entities"]] == ["hallway", "humans", "robot"]
        assert msg.log_time == demo_msg.log_time


def test_the_decoder_factory_claims_json_channels_only() -> None:
    factory = DecoderFactory()
    demo = Schema(id=1, name=SCHEMA_NAME, encoding="jsonschema", data=schema_bytes(SOCNAV))
    decode = factory.decoder_for("json", demo)
    assert decode is not None and decode(b'{"a": [1, 2.5, true]}') == {"a": [1, 2.5, True]}
    assert factory.decoder_for("json", None) is not None  # a schemaless JSON channel
    assert factory.decoder_for("cdr", Schema(id=2, name="std_msgs/msg/String", encoding="ros2msg",
                                             data=b"string data")) is None
    assert factory.decoder_for("json", Schema(id=3, name="x", encoding="protobuf", data=b"")) is None


@pytest.mark.parametrize("shape", sorted(SHAPES))
def test_rewritten_by_the_official_writer_the_examples_are_the_same(recorded: Path, tmp_path: Path,
                                                                    shape: str) -> None:
    original = read_mcap(recorded)
    dst = rewrite(recorded, tmp_path / "shape.mcap", **SHAPES[shape])
    assert read_mcap(dst).equals(original)
    assert read_mcap(dst, SOCNAV).equals(original)
    with dst.open("rb") as f:
        summary = make_reader(f).get_summary()
    found = chunks(dst)
    if shape == "unchunked":
        assert not found
    elif shape == "no summary":
        assert summary is None
    elif shape == "no CRCs":
        assert found and all(c.uncompressed_crc == 0 for c in found)
    else:
        want = {"lz4 chunks": "lz4", "zstd chunks": "zstd", "uncompressed chunks": ""}[shape]
        assert len(found) > 1 and {c.compression for c in found} == {want}


@pytest.mark.parametrize("chunked", [True, False])
def test_messages_stored_out_of_log_time_order_are_read_in_log_time_order(recorded: Path, tmp_path: Path,
                                                                          chunked: bool) -> None:
    options = {"chunk_size": 4096} if chunked else {"use_chunking": False}
    dst = rewrite(recorded, tmp_path / "shuffled.mcap", order=shuffled, **options)
    with dst.open("rb") as f:
        stored = [m.log_time for _s, c, m in make_reader(f).iter_messages(log_time_order=False)
                  if c.topic == TOPIC]
    assert stored != sorted(stored)  # the rewrite did scramble them
    assert read_mcap(dst).equals(read_mcap(recorded))


@pytest.mark.parametrize("compression,sized", [("zstd", True), ("zstd", False), ("lz4", True), ("lz4", False)])
def test_chunks_of_several_compressed_frames_are_read_whole(recorded: Path, tmp_path: Path, compression: str,
                                                            sized: bool) -> None:
    kind = CompressionType.ZSTD if compression == "zstd" else CompressionType.LZ4
    plain = rewrite(recorded, tmp_path / "plain.mcap", compression=kind, chunk_size=4096,
                    **SHAPES["no summary"])
    framed = two_frame_chunks(plain, tmp_path / "framed.mcap", compression, sized=sized)
    assert framed.read_bytes() != plain.read_bytes()
    assert read_mcap(framed).equals(read_mcap(recorded))


def test_a_bad_time_in_a_reordered_file_is_named_by_its_place_in_the_file(tmp_path: Path) -> None:
    """Stored newest first; the message logged at 0.3 s says t = 0.05, before the one logged at 0.2 s.
    In log-time order it is the fourth example, but the diagnostic names it as the file stores it."""
    path = tmp_path / "reversed.mcap"
    with path.open("wb") as f:
        w = Writer(f, index_types=IndexType.NONE)
        w.start()
        w.add_metadata("idips", {"format": "idips.demo/1", "domain": "socnav"})
        cid = w.register_channel(TOPIC, "json", w.register_schema(SCHEMA_NAME, "jsonschema",
                                                                  schema_bytes(SOCNAV)))
        for k in (4, 3, 2, 1, 0):  # message 1 of the file is logged at 0.4 s, message 2 at 0.3 s, …
            body = good_body(k, t=0.05 if k == 3 else 0.1 * k)
            w.add_message(cid, log_time=k * 100_000_000, publish_time=k * 100_000_000, data=body_bytes(body))
        w.finish()
    with pytest.raises(InputFileError) as err:
        read_mcap(path)
    diag = err.value.diagnostics[0]
    assert "t=0.05 is not after t=0.2" in diag.message and diag.location is not None
    assert diag.location.endswith("message 2 (episode 0, t=0.05)")
    notes: list[Diagnostic] = []
    kept = read_mcap(path, salvage=True, notes=notes)
    assert kept.t.tolist() == pytest.approx([0.0, 0.1, 0.2]) and "kept 3 examples" in notes[0].message
