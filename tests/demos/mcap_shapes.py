"""A short real recording, and the same file rewritten by the official `mcap` writer in other shapes."""

from __future__ import annotations

import io
import random
from collections.abc import Callable
from pathlib import Path
from typing import Any

import lz4.frame
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, IndexType, Writer

from idipsc.demos.mcap_scan import MAGIC
from idipsc.sim.record import Recording, record, write_recording

Triple = tuple[Schema | None, Channel, Message]
Order = Callable[[list[Triple]], list[Triple]]

# The writer's options for each shape; "no summary" leaves out every summary record and index.
SHAPES: dict[str, dict[str, Any]] = {
    "unchunked": {"use_chunking": False},
    "lz4 chunks": {"compression": CompressionType.LZ4, "chunk_size": 4096},
    "zstd chunks": {"compression": CompressionType.ZSTD, "chunk_size": 4096},
    "uncompressed chunks": {"compression": CompressionType.NONE, "chunk_size": 4096},
    "no summary": {"repeat_schemas": False, "repeat_channels": False, "use_statistics": False,
                   "index_types": IndexType.NONE, "use_summary_offsets": False},
    "no CRCs": {"enable_crcs": False, "chunk_size": 4096},
}


def short_recording(path: Path, oracle: str = "door", seed: int = 3) -> Recording:
    """Two short episodes of a simulated demonstrator, written as `idipsc record` writes them."""
    rec = record(oracle, 2, seed=seed, humans=2, time_limit=4.0)
    write_recording(path, rec.examples, [e.steps for e in rec.episodes], rec.offsets)
    return rec


def shuffled(messages: list[Triple]) -> list[Triple]:
    """Every message at a random place (seeded): log time, not file order, says when each happened."""
    out = list(messages)
    random.Random(0).shuffle(out)
    return out


def rewrite(src: Path, dst: Path, *, order: Order | None = None, **options: Any) -> Path:
    """`src`'s metadata, schemas, channels and messages written again by mcap's Writer with `options`,
    the messages in file order (or as `order` rearranges them)."""
    with src.open("rb") as f:
        reader = make_reader(f)
        metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
        messages: list[Triple] = list(reader.iter_messages(log_time_order=False))
    if order is not None:
        messages = order(messages)
    with dst.open("wb") as f:
        w = Writer(f, **options)
        w.start(profile="", library="mcap-python (test rewrite)")
        for name, data in metadata:
            w.add_metadata(name, data)
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for schema, channel, message in messages:
            if channel.id not in channels:
                sid = 0
                if schema is not None:
                    if schema.id not in schemas:
                        schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
                    sid = schemas[schema.id]
                channels[channel.id] = w.register_channel(channel.topic, channel.message_encoding, sid,
                                                          dict(channel.metadata))
            w.add_message(channels[channel.id], log_time=message.log_time, data=message.data,
                          publish_time=message.publish_time, sequence=message.sequence)
        w.finish()
    return dst


def _two_frames(compression: str, raw: bytes, sized: bool) -> bytes:
    half = len(raw) // 2
    if compression == "zstd":
        zc = zstandard.ZstdCompressor(write_content_size=sized)
        return bytes(zc.compress(raw[:half]) + zc.compress(raw[half:]))
    return bytes(lz4.frame.compress(raw[:half], store_size=sized) + lz4.frame.compress(raw[half:], store_size=sized))


def two_frame_chunks(src: Path, dst: Path, compression: str, *, sized: bool = True) -> Path:
    """`src` (a file without summary or indexes, whose chunks use `compression`) with every chunk's data
    compressed again as two frames one after the other, as a streaming compressor writes them; `sized`
    says whether each frame states its content size."""
    out = RecordBuilder()
    for rec in StreamReader(io.BytesIO(src.read_bytes()), emit_chunks=True).records:
        if isinstance(rec, Chunk):
            assert rec.compression == compression
            raw = (zstandard.ZstdDecompressor().decompress(rec.data, max_output_size=rec.uncompressed_size)
                   if compression == "zstd" else lz4.frame.decompress(rec.data))
            rec = Chunk(compression=compression, data=_two_frames(compression, raw, sized),
                        message_start_time=rec.message_start_time, message_end_time=rec.message_end_time,
                        uncompressed_crc=rec.uncompressed_crc, uncompressed_size=rec.uncompressed_size)
        rec.write(out)
    dst.write_bytes(MAGIC + out.end() + MAGIC)
    return dst


def chunks(path: Path) -> list[Chunk]:
    """The file's Chunk records, as the official stream reader sees them."""
    records = StreamReader(io.BytesIO(path.read_bytes()), emit_chunks=True).records
    return [r for r in records if isinstance(r, Chunk)]
