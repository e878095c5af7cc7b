"""A damage-tolerant pass over an MCAP file: schemas, channels, metadata, and chosen topics' messages."""

from __future__ import annotations

import io
import struct
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, InvalidMagic, RecordLengthLimitExceeded
from mcap.opcode import Opcode
from mcap.records import Channel, Header, Metadata, Schema
from mcap.stream_reader import CRCValidationError

# The `mcap` package raises many kinds of exceptions on damaged input (its own, `struct.error`, `EOFError`,
# `UnicodeDecodeError`, zstd and lz4 errors, `MemoryError` on absurd lengths); this module is the one place
# that catches them, and turns each into a `Damage` that says where the readable part of the file ends.
U8 = npt.NDArray[np.uint8]
U64 = npt.NDArray[np.uint64]
U32 = npt.NDArray[np.uint32]
_MSG_HEAD = 22  # channel id (2), sequence (4), log time (8), publish time (8)
MAGIC = b"\x89MCAP0\r\n"
_MAX_CHUNK = 1 << 30  # refuse to inflate a chunk that claims more than this (a corrupt size field)


class Damage(Exception):
    """The file cannot be read past this point; `message` says why in words a user can act on."""

    def __init__(self, message: str, offset: int) -> None:
        super().__init__(message)
        self.message = message
        self.offset = offset


@dataclass
class Segment:
    """Consecutive messages of one channel: a (n, L) byte matrix when all have length L, else a list."""

    channel: int
    log_time: U64
    rows: U8 | None = None
    payloads: list[bytes] | None = None
    sequence: U32 | None = None  # each message's sequence number, as its writer numbered it

    def __len__(self) -> int:
        return int(self.log_time.shape[0])

    def payload(self, i: int) -> bytes:
        if self.rows is not None:
            return bytes(self.rows[i].tobytes())
        assert self.payloads is not None
        return self.payloads[i]


@dataclass
class Scan:
    profile: str = ""
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    segments: list[Segment] = field(default_factory=list)
    damage: Damage | None = None  # where reading stopped, if the file is damaged
    complete: bool = False  # the footer and closing magic were read

    def count(self) -> int:
        return sum(len(s) for s in self.segments)


def _describe(exc: BaseException) -> str:
    if isinstance(exc, InvalidMagic):
        return "not an MCAP file (its first bytes are not the MCAP magic)"
    if isinstance(exc, (EndOfFile, EOFError)) or (isinstance(exc, struct.error) and "buffer" in str(exc)):
        return "the file is truncated: it ends inside a record"
    if isinstance(exc, CRCValidationError):
        return f"corrupt data: a {type(exc.record).__name__} record fails its CRC check"
    if isinstance(exc, RecordLengthLimitExceeded):
        return "corrupt data: a record claims a length beyond the end of the file"
    if isinstance(exc, UnicodeDecodeError):
        return "corrupt data: a record holds text that is not UTF-8"
    if isinstance(exc, MemoryError):
        return "corrupt data: a record claims an impossible size"
    name = type(exc).__name__
    return f"corrupt data ({name}: {exc})" if str(exc) else f"corrupt data ({name})"


def _zstd(raw: memoryview, size: int) -> bytes:
    """A zstd chunk: one frame, or several one after the other (as a streaming compressor writes them)."""
    import zstandard

    stated = zstandard.frame_content_size(raw)  # of the first frame; -1 when the frame does not say
    if stated > size:
        raise Damage("corrupt data: a chunk's zstd frame is larger than the chunk's stated size", 0)
    if stated == size:  # the usual case, and the fastest: one frame holding the whole chunk
        return bytes(zstandard.ZstdDecompressor().decompress(raw, max_output_size=size))
    reader = zstandard.ZstdDecompressor().stream_reader(raw, read_across_frames=True)
    return _read_at_most(reader.read, size + 1)  # one byte more than declared is enough to know it is wrong


def _read_at_most(read: Callable[[int], bytes], limit: int) -> bytes:
    out = bytearray()
    while len(out) < limit:
        part = read(limit - len(out))
        if not part:
            break
        out += part
    return bytes(out)


def _lz4(raw: memoryview, size: int) -> bytes:
    """An lz4 chunk: one frame or several, each inflated to at most what the chunk still has room for."""
    import lz4.frame  # type: ignore[import-untyped]

    if lz4.frame.get_frame_info(raw).get("content_size", 0) == size:  # the usual case: one whole frame
        return bytes(lz4.frame.decompress(raw))
    out = bytearray()
    rest = bytes(raw)
    while rest:
        stated = lz4.frame.get_frame_info(rest).get("content_size", 0)  # 0: the frame does not say
        if stated > size - len(out):
            raise Damage("corrupt data: a chunk's lz4 frames are larger than the chunk's stated size", 0)
        frame = lz4.frame.LZ4FrameDecompressor()
        out += frame.decompress(rest, max_length=size + 1 - len(out))
        if len(out) > size:
            break  # the size check below names it
        if not frame.eof:
            raise Damage("corrupt data: a chunk's lz4 frame is cut short", 0)
        rest = frame.unused_data
    return bytes(out)


def _inflate(compression: str, raw: memoryview, size: int, crc: int) -> bytes:
    """A chunk's records. Frames are inflated to at most the chunk's stated size, so a corrupt size field
    cannot make the reader allocate gigabytes."""
    if size > _MAX_CHUNK:
        raise Damage("corrupt data: a chunk claims an impossible uncompressed size", 0)
    if compression == "zstd":
        data = _zstd(raw, size)
    elif compression == "lz4":
        data = _lz4(raw, size)
    elif compression == "":
        data = bytes(raw)
    else:
        raise Damage(f"unsupported chunk compression {compression!r} (idipsc reads zstd, lz4, none)", 0)
    if len(data) != size:
        raise Damage("corrupt data: a chunk inflates to another size than it declares", 0)
    if crc != 0 and zlib.crc32(data) != crc:
        raise Damage("corrupt data: a chunk fails its CRC check", 0)
    return data


def _chunk(data: bytes, body: int, end: int) -> tuple[str, memoryview, int, int]:
    """A Chunk record's compression, compressed bytes, uncompressed size and CRC (without copying)."""
    _start, _end, size, crc, clen = struct.unpack_from("<QQQII", data, body)
    at = body + 32
    compression = data[at:at + clen].decode("utf-8")
    at += clen
    (dlen,) = struct.unpack_from("<Q", data, at)
    at += 8
    if at + dlen > end:
        raise Damage("corrupt data: a chunk's data runs past its record", body)
    return compression, memoryview(data)[at:at + dlen], size, crc


class _Collector:
    def __init__(self, scan: Scan, wanted: Callable[[Channel], bool]) -> None:
        self.scan = scan
        self.wanted = wanted
        self.ids: set[int] = set()
        self._cur: Segment | None = None
        self._times: list[int] = []
        self._seqs: list[int] = []
        self._payloads: list[bytes] = []
        self.ready: list[Segment] = []  # complete segments not yet handed out

    def take(self) -> list[Segment]:
        out, self.ready = self.ready, []
        return out

    def channel(self, ch: Channel) -> None:
        self.scan.channels.setdefault(ch.id, ch)
        if self.wanted(self.scan.channels[ch.id]):
            self.ids.add(ch.id)

    def flush(self) -> None:
        if self._cur is not None and self._times:
            self._cur.log_time = np.array(self._times, dtype=np.uint64)
            self._cur.sequence = np.array(self._seqs, dtype=np.uint32)
            self._cur.payloads = self._payloads
            self.ready.append(self._cur)
        self._cur, self._times, self._seqs, self._payloads = None, [], [], []

    def message(self, cid: int, seq: int, log_time: int, payload: bytes) -> None:
        if cid not in self.ids:
            return
        if self._cur is None or self._cur.channel != cid:
            self.flush()
            self._cur = Segment(cid, np.zeros(0, dtype=np.uint64))
        self._times.append(log_time)
        self._seqs.append(seq)
        self._payloads.append(payload)

    def rows(self, cid: int, block: U8) -> None:
        self.flush()
        times = np.ascontiguousarray(block[:, 15:23]).view("<u8")[:, 0].astype(np.uint64)
        seqs = np.ascontiguousarray(block[:, 11:15]).view("<u4")[:, 0].astype(np.uint32)
        self.ready.append(Segment(cid, times, rows=block[:, 9 + _MSG_HEAD:], sequence=seqs))


def _stride_block(data: bytes, pos: int, cid: int, length: int) -> U8 | None:
    """The rest of a chunk as one (n, stride) matrix if it is all messages of one channel and one size."""
    stride = 9 + length
    rest = len(data) - pos
    if rest % stride or rest // stride < 2:
        return None
    block = np.frombuffer(data, dtype=np.uint8, offset=pos).reshape(-1, stride)
    head = np.frombuffer(struct.pack("<BQH", Opcode.MESSAGE, length, cid), dtype=np.uint8)
    return block if bool((block[:, :11] == head).all()) else None


def _chunk_records(data: bytes, col: _Collector) -> None:
    pos, n = 0, len(data)
    while pos < n:
        if pos + 9 > n:
            raise Damage("corrupt data: a chunk ends inside a record header", pos)
        op, length = struct.unpack_from("<BQ", data, pos)
        body, end = pos + 9, pos + 9 + length
        if end > n:
            raise Damage("corrupt data: a record inside a chunk runs past the chunk's end", pos)
        if op == Opcode.MESSAGE:
            if length < _MSG_HEAD:
                raise Damage("corrupt data: a message record is too short", pos)
            cid, seq, log_time = struct.unpack_from("<HIQ", data, body)
            if cid in col.ids:
                block = _stride_block(data, pos, cid, length)
                if block is not None:
                    col.rows(cid, block)
                    return
            col.message(cid, seq, log_time, data[body + _MSG_HEAD:end])
        elif op == Opcode.CHANNEL:
            col.channel(Channel.read(ReadDataStream(io.BytesIO(data[body:end]))))
        elif op == Opcode.SCHEMA:
            schema = Schema.read(ReadDataStream(io.BytesIO(data[body:end])))
            col.scan.schemas.setdefault(schema.id, schema)
        pos = end


def _stream(data: bytes, body: int, end: int) -> ReadDataStream:
    return ReadDataStream(io.BytesIO(data[body:end]))


def iter_scan(data: bytes, wanted: Callable[[Channel], bool], out: Scan) -> Iterator[Segment]:
    """The segments of the wanted channels, chunk by chunk, while `out` fills with schemas, channels and
    metadata; never raises on damage (it ends, and `out.damage` says where and why).

    Handing segments out as they are read lets a reader decode and drop each chunk, instead of holding
    the whole inflated file. The records are walked here rather than with `mcap.StreamReader`, which
    parses every message-index entry in Python (as costly as the messages) where this only skips them.
    """
    col = _Collector(out, wanted)
    pos, n = len(MAGIC), len(data)
    try:
        if data[:len(MAGIC)] != MAGIC:
            raise Damage("not an MCAP file (its first bytes are not the MCAP magic)", 0)
        while True:
            if pos + 9 > n:
                raise Damage("the file is truncated: it ends inside a record", pos)
            op, length = struct.unpack_from("<BQ", data, pos)
            body, end = pos + 9, pos + 9 + length
            if end > n:
                raise Damage("the file is truncated: a record runs past the end of the file", pos)
            if op == Opcode.HEADER:
                out.profile = Header.read(_stream(data, body, end)).profile
            elif op == Opcode.METADATA:
                meta = Metadata.read(_stream(data, body, end))
                out.metadata.setdefault(meta.name, dict(meta.metadata))
            elif op == Opcode.SCHEMA:
                schema = Schema.read(_stream(data, body, end))
                out.schemas.setdefault(schema.id, schema)
            elif op == Opcode.CHANNEL:
                col.channel(Channel.read(_stream(data, body, end)))
            elif op == Opcode.MESSAGE:
                if length < _MSG_HEAD:
                    raise Damage("corrupt data: a message record is too short", pos)
                cid, seq, log_time = struct.unpack_from("<HIQ", data, body)
                col.message(cid, seq, log_time, data[body + _MSG_HEAD:end])
            elif op == Opcode.CHUNK:
                try:
                    _chunk_records(_inflate(*_chunk(data, body, end)), col)
                except Damage as d:
                    raise Damage(d.message, pos) from None
                col.flush()
            elif op == Opcode.FOOTER:
                if data[end:end + len(MAGIC)] != MAGIC:
                    raise Damage("corrupt data: the file does not end with the MCAP magic", end)
                out.complete = True
                break
            pos = end
            yield from col.take()
        col.flush()
    except Damage as d:
        col.flush()
        out.damage = d
    except Exception as exc:  # every failure of a damaged container ends here, as data, never a traceback
        col.flush()
        out.damage = Damage(_describe(exc), pos)
    yield from col.take()


def scan(data: bytes, wanted: Callable[[Channel], bool]) -> Scan:
    """Everything readable at once (see `iter_scan`)."""
    out = Scan()
    out.segments = list(iter_scan(data, wanted, out))
    return out
