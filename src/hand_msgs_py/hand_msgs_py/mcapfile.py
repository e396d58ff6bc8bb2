"""MCAP files as this project writes and checks them: every CRC written, every CRC checked, corruption located.

Writing: :class:`McapStorage` is a rosbags storage plugin (rosbags' own MCAP writer leaves every CRC 0).  It writes
the ``ros2`` profile with schemas and channels in the data section (so a file cut short still names its channels),
messages in chunks with their CRC-32, a message index per chunk, a ``rosbag2`` metadata record, the data-section
CRC in the DataEnd record, and a summary (schemas, channels, chunk indexes, statistics, offsets) under the footer's
summary CRC.  Each channel carries the ``offered_qos_profiles`` and ``topic_type_hash`` (RIHS01) metadata that ROS 2
Jazzy's rosbag2 writes, and the embedded rosbag2 metadata names ``ros_distro: jazzy``.

Reading: :func:`scan` walks a file's records (reading chunk headers only) and lists its channels and chunks;
:func:`verify` reads every byte and checks the chunk, data-section and summary CRCs; :func:`read_chunk` decompresses
one chunk, checks its CRC and returns its messages.  A problem is a :class:`McapProblem` that names the file and,
where it can, the chunk (index, byte offset, log-time range), so a reader can refuse the bag with one line or skip
exactly that chunk.  A CRC of 0 means "not written" (bags from other writers, or older ones) and is reported by
:attr:`McapScan.has_crcs` rather than passed off as checked.
"""

from __future__ import annotations

import contextlib
import heapq
import os
import re
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

from rosbags.interfaces import Connection, MessageDefinitionFormat
from rosbags.rosbag2 import CompressionMode

try:                                    # the zstd module rosbags uses: stdlib from Python 3.14, else the backport
    from compression import zstd  # type: ignore[import-not-found]
except ImportError:
    from backports import zstd

MAGIC = b"\x89MCAP0\r\n"
LIBRARY = "hand_msgs_py mcapfile 1"
ROS_DISTRO = "jazzy"
CHUNK_BYTES = 1 << 20

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_STATISTICS, OP_METADATA = 0x07, 0x08, 0x0B, 0x0C
OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 0x0D, 0x0E, 0x0F
_FOOTER_LEN = 20
_MAX_RECORD = 1 << 34  # a record length beyond 16 GiB is corruption, not data


def _s(text: str) -> bytes:
    b = text.encode("utf-8")
    return struct.pack("<I", len(b)) + b


def _map(items: dict[str, str]) -> bytes:
    body = b"".join(_s(k) + _s(v) for k, v in items.items())
    return struct.pack("<I", len(body)) + body


def _record(op: int, body: bytes) -> bytes:
    return struct.pack("<BQ", op, len(body)) + body


def jazzy_metadata(text: str) -> str:
    """rosbag2 metadata YAML text with ``ros_distro`` set to Jazzy (rosbags writes its own name there)."""
    return re.sub(r"^(\s*)ros_distro:.*$", rf"\g<1>ros_distro: {ROS_DISTRO}", text, flags=re.MULTILINE)


class McapStorage:
    """rosbags storage plugin writing ``<bag>/<bag>.mcap`` with CRCs (see module doc).

    ``chunk_bytes`` bounds the uncompressed size of a chunk; ``flush_chunks`` writes each closed chunk through to the
    OS (and fsyncs it when ``fsync`` is set) so that a crash keeps every closed chunk.
    """

    chunk_bytes = CHUNK_BYTES
    flush_chunks = False
    fsync = False

    def __init__(self, path: Path, compression: CompressionMode) -> None:
        self.path = path / f"{path.name}.mcap"
        self._fh: BinaryIO | None = self.path.open("xb")
        self._crc = 0
        self._pos = 0
        self.compression = "zstd" if compression == CompressionMode.STORAGE else ""
        self._schema_records: list[bytes] = []
        self._schema_ids: dict[str, int] = {}
        self._channel_records: list[bytes] = []
        self._chunk_indexes: list[bytes] = []
        self._counts: dict[int, int] = {}
        self._start = 2**63 - 1
        self._end = 0
        self._new_chunk()
        self._emit(MAGIC)
        self._emit(_record(OP_HEADER, _s("ros2") + _s(LIBRARY)))

    def _emit(self, data: bytes | bytearray | memoryview) -> None:
        assert self._fh is not None
        self._fh.write(data)
        self._crc = zlib.crc32(data, self._crc)
        self._pos += len(data)

    def _new_chunk(self) -> None:
        self._chunk = bytearray()
        self._chunk_crc = 0
        self._chunk_index: dict[int, list[tuple[int, int]]] = {}
        self._chunk_start = 2**63 - 1
        self._chunk_end = 0

    def add_msgtype(self, connection: Connection) -> None:
        """Write the schema of ``connection``'s message type (once per type)."""
        if connection.msgtype in self._schema_ids:
            return
        sid = len(self._schema_records) + 1
        enc = "ros2msg" if connection.msgdef.format == MessageDefinitionFormat.MSG else "ros2idl"
        rec = _record(OP_SCHEMA, struct.pack("<H", sid) + _s(connection.msgtype) + _s(enc)
                      + _s(connection.msgdef.data))
        self._schema_ids[connection.msgtype] = sid
        self._schema_records.append(rec)
        self._emit(rec)

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        """Write the channel of ``connection`` with its QoS and type hash metadata."""
        if connection.msgtype not in self._schema_ids:
            self.add_msgtype(connection)
        ext: Any = connection.ext
        meta = {"offered_qos_profiles": offered_qos_profiles, "topic_type_hash": connection.digest}
        rec = _record(OP_CHANNEL, struct.pack("<HH", connection.id, self._schema_ids[connection.msgtype])
                      + _s(connection.topic) + _s(ext.serialization_format) + _map(meta))
        self._channel_records.append(rec)
        self._counts[connection.id] = 0
        self._emit(rec)

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        """Append one message to the open chunk; the chunk is closed when it reaches ``chunk_bytes``."""
        t = int(timestamp)
        self._chunk_index.setdefault(connection.id, []).append((t, len(self._chunk)))
        head = struct.pack("<BQHIQQ", OP_MESSAGE, 22 + len(data), connection.id, 0, t, t)
        self._chunk += head
        self._chunk += data
        self._chunk_crc = zlib.crc32(data, zlib.crc32(head, self._chunk_crc))
        self._chunk_start = min(self._chunk_start, t)
        self._chunk_end = max(self._chunk_end, t)
        self._start = min(self._start, t)
        self._end = max(self._end, t)
        self._counts[connection.id] = self._counts.get(connection.id, 0) + 1
        if len(self._chunk) >= self.chunk_bytes:
            self.close_chunk()

    def close_chunk(self) -> None:
        """Write the open chunk (with its CRC) and its message indexes; no-op when the chunk is empty."""
        if not self._chunk:
            return
        raw = memoryview(self._chunk)
        comp = zstd.compress(raw) if self.compression == "zstd" else raw
        head = (struct.pack("<QQQI", self._chunk_start, self._chunk_end, len(raw), self._chunk_crc)
                + _s(self.compression) + struct.pack("<Q", len(comp)))
        chunk_at = self._pos
        self._emit(struct.pack("<BQ", OP_CHUNK, len(head) + len(comp)) + head)
        self._emit(comp)          # written from the buffer as it is: no copy of the chunk's data
        chunk_len = self._pos - chunk_at
        offsets = []
        for cid in sorted(self._chunk_index):
            entries = b"".join(struct.pack("<QQ", t, off) for t, off in self._chunk_index[cid])
            offsets.append((cid, self._pos))
            self._emit(_record(OP_MESSAGE_INDEX, struct.pack("<HI", cid, len(entries)) + entries))
        index_len = self._pos - chunk_at - chunk_len
        offs = b"".join(struct.pack("<HQ", cid, off) for cid, off in offsets)
        self._chunk_indexes.append(_record(OP_CHUNK_INDEX, struct.pack("<QQQQ", self._chunk_start, self._chunk_end,
                                                                        chunk_at, chunk_len)
                                           + struct.pack("<I", len(offs)) + offs + struct.pack("<Q", index_len)
                                           + _s(self.compression) + struct.pack("<QQ", len(comp), len(raw))))
        self._new_chunk()
        if self.flush_chunks and self._fh is not None:
            self._fh.flush()
            if self.fsync:
                os.fsync(self._fh.fileno())

    def close(self, version: int, metadata: str) -> None:
        """Write the last chunk, the rosbag2 metadata record, DataEnd (data CRC), the summary and the footer."""
        del version  # the rosbag2 version is part of ``metadata``
        self.close_chunk()
        meta_at = self._pos
        self._emit(_record(OP_METADATA, _s("rosbag2") + _map({"serialized_metadata": jazzy_metadata(metadata)})))
        meta_len = self._pos - meta_at
        self._emit(_record(OP_DATA_END, struct.pack("<I", self._crc)))
        summary_at = self._pos
        summary = bytearray()
        groups: list[tuple[int, int, int]] = []

        def group(op: int, records: list[bytes]) -> None:
            if records:
                groups.append((op, summary_at + len(summary), sum(len(r) for r in records)))
                for r in records:
                    summary.extend(r)

        group(OP_SCHEMA, self._schema_records)
        group(OP_CHANNEL, self._channel_records)
        group(OP_CHUNK_INDEX, self._chunk_indexes)
        group(OP_METADATA_INDEX, [_record(OP_METADATA_INDEX, struct.pack("<QQ", meta_at, meta_len) + _s("rosbag2"))])
        counts = b"".join(struct.pack("<HQ", cid, n) for cid, n in sorted(self._counts.items()))
        total = sum(self._counts.values())
        start, end = (self._start, self._end) if total else (0, 0)
        group(OP_STATISTICS, [_record(OP_STATISTICS, struct.pack("<QHIIII", total, len(self._schema_records),
                                                                 len(self._channel_records), 0, 1,
                                                                 len(self._chunk_indexes))
                                      + struct.pack("<QQI", start, end, len(counts)) + counts)])
        offsets_at = summary_at + len(summary)
        for op, at, length in groups:
            summary.extend(_record(OP_SUMMARY_OFFSET, struct.pack("<BQQ", op, at, length)))
        head = struct.pack("<BQQQ", OP_FOOTER, _FOOTER_LEN, summary_at, offsets_at)
        crc = zlib.crc32(head, zlib.crc32(bytes(summary)))
        assert self._fh is not None
        self._fh.write(bytes(summary) + head + struct.pack("<I", crc) + MAGIC)
        self._fh.close()
        self._fh = None

    def abort(self) -> None:
        """Close the file without summary (it stays a valid MCAP prefix)."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None


# -- reading ------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ChunkInfo:
    """Where one chunk lies in a file and what its header says."""

    path: Path
    index: int
    offset: int
    start_ns: int
    end_ns: int
    uncompressed_size: int
    crc: int
    compression: str
    data_offset: int
    compressed_size: int

    def describe(self) -> str:
        """``<file>: chunk <i> at byte <offset> (log time a..b ns)`` for error lines."""
        return (f"{self.path}: chunk {self.index} at byte {self.offset} "
                f"(log time {self.start_ns}..{self.end_ns} ns)")


@dataclass(frozen=True)
class McapProblem:
    """One corruption: the file, the chunk if it can be located (else None), and what is wrong."""

    path: Path
    chunk: ChunkInfo | None
    reason: str

    def __str__(self) -> str:
        where = self.chunk.describe() if self.chunk is not None else str(self.path)
        return f"{where}: {self.reason}"


class McapCorruption(Exception):
    """A :class:`McapProblem` raised while reading."""

    def __init__(self, problem: McapProblem) -> None:
        super().__init__(str(problem))
        self.problem = problem


@dataclass
class McapScan:
    """What a record walk of one file found (see :func:`scan`)."""

    path: Path
    schemas: dict[int, str] = field(default_factory=dict)
    channels: dict[int, tuple[str, int]] = field(default_factory=dict)  # id -> (topic, schema id)
    channel_meta: dict[int, dict[str, str]] = field(default_factory=dict)
    chunks: list[ChunkInfo] = field(default_factory=list)
    data_crc: int | None = None            # DataEnd's stored CRC (None: no DataEnd, file cut short)
    complete: bool = False                 # footer and end magic present
    problems: list[McapProblem] = field(default_factory=list)

    @property
    def has_crcs(self) -> bool:
        """True when the chunks (and the data section, if the file is complete) carry CRCs."""
        return bool(self.chunks) and all(c.crc != 0 for c in self.chunks) and (not self.complete or bool(self.data_crc))

    def topic(self, channel_id: int) -> tuple[str, str] | None:
        """``(topic, message type)`` of a channel, or None when the channel is unknown."""
        ch = self.channels.get(channel_id)
        if ch is None:
            return None
        return ch[0], self.schemas.get(ch[1], "")


def _read_str(buf: bytes | memoryview, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", buf, pos)
    end = pos + 4 + n
    if end > len(buf):
        raise ValueError("string runs past the end of its record")
    return bytes(buf[pos + 4:end]).decode("utf-8"), end


def _read_map(buf: bytes | memoryview, pos: int) -> tuple[dict[str, str], int]:
    (n,) = struct.unpack_from("<I", buf, pos)
    pos += 4
    end = pos + n
    out: dict[str, str] = {}
    while pos < end:
        k, pos = _read_str(buf, pos)
        v, pos = _read_str(buf, pos)
        out[k] = v
    return out, pos


def _schema_or_channel(result: McapScan, op: int, body: bytes | memoryview) -> None:
    if op == OP_SCHEMA:
        (sid,) = struct.unpack_from("<H", body, 0)
        name, _ = _read_str(body, 2)
        result.schemas[sid] = name
    else:
        cid, sid = struct.unpack_from("<HH", body, 0)
        topic, pos = _read_str(body, 4)
        _, pos = _read_str(body, pos)
        meta, _ = _read_map(body, pos)
        result.channels[cid] = (topic, sid)
        result.channel_meta[cid] = meta


def _walk(path: Path, fh: BinaryIO, full: bool) -> Iterator[tuple[int, int, int, bytes | None]]:
    """Yield ``(opcode, record offset, body length, body or None)`` for every record; bodies of chunks only when
    ``full`` (else the chunk header's first bytes).  Raises :class:`McapCorruption` on a broken structure."""
    size = os.fstat(fh.fileno()).st_size
    if fh.read(8) != MAGIC:
        raise McapCorruption(McapProblem(path, None, "not an MCAP file (bad start magic)"))
    pos = 8
    while pos < size:
        head = fh.read(9)
        if len(head) < 9:
            raise McapCorruption(McapProblem(path, None, f"file ends inside a record header at byte {pos}"))
        op, length = struct.unpack("<BQ", head)
        if length > _MAX_RECORD or pos + 9 + length > size:
            raise McapCorruption(McapProblem(path, None, f"record 0x{op:02x} at byte {pos} claims {length} bytes, "
                                                         f"past the end of the file ({size} bytes): truncated or "
                                                         "corrupt"))
        if op == OP_CHUNK and not full:
            body = fh.read(min(length, 4096))
            fh.seek(pos + 9 + length)
        else:
            body = fh.read(length)
        yield op, pos, length, body
        pos += 9 + length
        if op == OP_FOOTER:
            return


def _chunk_info(path: Path, index: int, offset: int, length: int, body: bytes) -> ChunkInfo:
    start, end, usize, crc = struct.unpack_from("<QQQI", body, 0)
    comp, p = _read_str(body, 28)
    (csize,) = struct.unpack_from("<Q", body, p)
    if p + 8 + csize != length:
        raise ValueError(f"compressed size {csize} does not fit the record length {length}")
    return ChunkInfo(path, index, offset, start, end, usize, crc, comp, offset + 9 + p + 8, csize)


def scan(path: str | os.PathLike[str]) -> McapScan:
    """Walk the records of one MCAP file (chunk headers only) and list its schemas, channels and chunks.

    Structural damage (bad magic, a record running past the end, an unreadable chunk header) is raised as
    :class:`McapCorruption`; a file cut short after complete records is returned with ``complete`` False.
    """
    p = Path(path)
    out = McapScan(p)
    with open(p, "rb") as fh:
        try:
            for op, pos, length, body in _walk(p, fh, full=False):
                assert body is not None
                try:
                    if op in (OP_SCHEMA, OP_CHANNEL):
                        _schema_or_channel(out, op, body)
                    elif op == OP_CHUNK:
                        out.chunks.append(_chunk_info(p, len(out.chunks), pos, length, body))
                    elif op == OP_DATA_END:
                        (out.data_crc,) = struct.unpack_from("<I", body, 0)
                        break
                except (struct.error, ValueError, UnicodeDecodeError) as exc:
                    chunk = None
                    if op == OP_CHUNK:
                        chunk = ChunkInfo(p, len(out.chunks), pos, 0, 0, 0, 0, "?", pos, 0)
                    raise McapCorruption(McapProblem(p, chunk, f"unreadable record 0x{op:02x} at byte {pos}: "
                                                               f"{exc}")) from None
        except McapCorruption as exc:
            out.problems.append(exc.problem)
        fh.seek(max(0, os.fstat(fh.fileno()).st_size - 8))
        out.complete = out.data_crc is not None and fh.read(8) == MAGIC
    return out


def merged_messages(files: list[McapScan], start_ns: int | None = None, stop_ns: int | None = None,
                    topics: set[str] | None = None, skip: Any = None,
                    check_crc: bool = True) -> Iterator[tuple[str, str, int, bytes]]:
    """``(topic, msgtype, log time, data)`` of every message of ``files`` in log-time order, ``start <= t < stop``.

    Chunks are read lazily in order of their first log time, so memory holds about one chunk per file.  A corrupt
    chunk raises :class:`McapCorruption`, unless ``skip(problem)`` returns True, which drops that chunk.
    """
    lo = -1 if start_ns is None else int(start_ns)
    hi = 2**63 if stop_ns is None else int(stop_ns)
    order = sorted(((c.start_ns, fi, c.index, c) for fi, f in enumerate(files) for c in f.chunks
                    if c.end_ns >= lo and c.start_ns < hi), key=lambda x: x[:3])
    handles: dict[int, BinaryIO] = {}
    heap: list[tuple[int, int, int, int, str, str, bytes]] = []
    k = 0
    with contextlib.ExitStack() as stack:
        while True:
            while k < len(order) and (not heap or order[k][0] <= heap[0][0]):
                _, fi, idx, info = order[k]
                k += 1
                fh = handles.get(fi)
                if fh is None:
                    fh = handles[fi] = stack.enter_context(open(files[fi].path, "rb"))
                try:
                    recs = read_chunk(info, fh, files[fi], check_crc)
                    rows = []
                    for t, n, cid, data in recs:
                        if not lo <= t < hi:
                            continue
                        name = files[fi].topic(cid)
                        if name is None:
                            raise McapCorruption(McapProblem(info.path, info, f"message on unknown channel {cid}"))
                        if topics is None or name[0] in topics:
                            rows.append((t, fi, idx, n, name[0], name[1], data))
                except McapCorruption as exc:
                    if skip is not None and skip(exc.problem):
                        continue
                    raise
                if not heap and (k == len(order) or order[k][0] > info.end_ns
                                 or (order[k][0] == info.end_ns and order[k][1] >= fi)):
                    for row in rows:          # no other chunk overlaps this one: stream it, no heap
                        yield row[4], row[5], row[0], row[6]
                    continue
                for row in rows:
                    heapq.heappush(heap, row)
            if not heap:
                return
            t, _fi, _idx, _n, topic, msgtype, data = heapq.heappop(heap)
            yield topic, msgtype, t, data


def _decompress(info: ChunkInfo, data: bytes, check_crc: bool = True) -> bytes:
    try:
        if info.compression == "zstd":
            raw = zstd.decompress(data)
        elif info.compression == "":
            raw = data
        elif info.compression == "lz4":
            import lz4.frame

            raw = lz4.frame.decompress(data)
        else:
            raise McapCorruption(McapProblem(info.path, info, f"unknown compression {info.compression!r}"))
    except McapCorruption:
        raise
    except (zstd.ZstdError, RuntimeError, ValueError, MemoryError) as exc:
        raise McapCorruption(McapProblem(info.path, info, f"does not decompress ({info.compression}): {exc}")) from None
    if len(raw) != info.uncompressed_size:
        raise McapCorruption(McapProblem(info.path, info, f"decompresses to {len(raw)} bytes, header says "
                                                          f"{info.uncompressed_size}"))
    if info.crc and check_crc:
        actual = zlib.crc32(raw)
        if actual != info.crc:
            raise McapCorruption(McapProblem(info.path, info, f"CRC mismatch (stored 0x{info.crc:08x}, "
                                                              f"computed 0x{actual:08x})"))
    return raw


def chunk_records(info: ChunkInfo, raw: bytes, channels: McapScan) -> list[tuple[int, int, int, bytes]]:
    """Messages of a decompressed chunk as ``(log time, record number, channel id, data)``; schema and channel
    records inside the chunk (other writers put them there) are added to ``channels``."""
    out: list[tuple[int, int, int, bytes]] = []
    pos = 0
    n = len(raw)
    view = memoryview(raw)
    try:
        while pos < n:
            op, length = struct.unpack_from("<BQ", raw, pos)
            body_at = pos + 9
            if body_at + length > n:
                raise ValueError(f"record at chunk byte {pos} runs past the chunk")
            if op == OP_MESSAGE:
                cid, _seq, t, _pub = struct.unpack_from("<HIQQ", raw, body_at)
                out.append((t, len(out), cid, bytes(view[body_at + 22:body_at + length])))
            elif op in (OP_SCHEMA, OP_CHANNEL):
                _schema_or_channel(channels, op, view[body_at:body_at + length])
            pos = body_at + length
    except (struct.error, ValueError, UnicodeDecodeError) as exc:
        raise McapCorruption(McapProblem(info.path, info, f"records do not parse: {exc}")) from None
    return out


def read_chunk(info: ChunkInfo, fh: BinaryIO, channels: McapScan,
               check_crc: bool = True) -> list[tuple[int, int, int, bytes]]:
    """Read, decompress and CRC-check one chunk (``check_crc`` off: the whole file was just verified another way);
    its messages sorted by log time (see :func:`chunk_records`)."""
    fh.seek(info.data_offset)
    data = fh.read(info.compressed_size)
    if len(data) != info.compressed_size:
        raise McapCorruption(McapProblem(info.path, info, "file ends inside the chunk"))
    recs = chunk_records(info, _decompress(info, data, check_crc), channels)
    recs.sort(key=lambda r: (r[0], r[1]))
    return recs


def verify(path: str | os.PathLike[str]) -> tuple[McapScan, list[McapProblem]]:
    """Read every byte of one MCAP file: chunk CRCs, the data-section CRC and the summary CRC.

    Returns the scan and the problems found (empty when the file is intact).  A corrupt chunk is located; damage
    outside the chunks (channel records, indexes, summary) is reported for the file as a whole.  The data-section
    CRC also covers the chunks, so its mismatch counts as damage outside them only when every chunk checked out.
    Structural damage that stops the walk is one problem; chunks after it cannot be checked.
    """
    p = Path(path)
    out = McapScan(p)
    problems: list[McapProblem] = []
    crc = zlib.crc32(MAGIC)
    summary_crc = 0
    summary_at = None
    try:
        with open(p, "rb") as fh:
            for op, pos, length, body in _walk(p, fh, full=True):
                assert body is not None
                head = struct.pack("<BQ", op, length)
                if op == OP_DATA_END:
                    (out.data_crc,) = struct.unpack_from("<I", body, 0)
                    if out.data_crc and out.data_crc != crc and not any(q.chunk for q in problems):
                        problems.append(McapProblem(p, None, f"data section CRC mismatch (stored 0x{out.data_crc:08x},"
                                                             f" computed 0x{crc:08x}): a record outside the chunks' "
                                                             "messages is corrupt"))
                    summary_at = pos + 9 + length
                    continue
                if out.data_crc is None:
                    crc = zlib.crc32(body, zlib.crc32(head, crc))
                elif op != OP_FOOTER:
                    summary_crc = zlib.crc32(body, zlib.crc32(head, summary_crc))
                if op in (OP_SCHEMA, OP_CHANNEL) and out.data_crc is None:
                    try:
                        _schema_or_channel(out, op, body)
                    except (struct.error, ValueError, UnicodeDecodeError) as exc:
                        problems.append(McapProblem(p, None, f"unreadable record 0x{op:02x} at byte {pos}: {exc}"))
                elif op == OP_CHUNK:
                    try:
                        info = _chunk_info(p, len(out.chunks), pos, length, body)
                    except (struct.error, ValueError, UnicodeDecodeError) as exc:
                        bad = ChunkInfo(p, len(out.chunks), pos, 0, 0, 0, 0, "?", pos, 0)
                        out.chunks.append(bad)
                        problems.append(McapProblem(p, bad, f"unreadable chunk header: {exc}"))
                        continue
                    out.chunks.append(info)
                    start = info.data_offset - pos - 9
                    try:
                        chunk_records(info, _decompress(info, bytes(body[start:start + info.compressed_size])), out)
                    except McapCorruption as exc:
                        problems.append(exc.problem)
                elif op == OP_FOOTER:
                    s_at, s_off, stored = struct.unpack_from("<QQI", body, 0)
                    out.complete = fh.read(8) == MAGIC
                    if not out.complete:
                        problems.append(McapProblem(p, None, "bad end magic after the footer"))
                    if stored:
                        computed = zlib.crc32(struct.pack("<BQQQ", OP_FOOTER, _FOOTER_LEN, s_at, s_off), summary_crc)
                        if s_at and s_at != summary_at:
                            problems.append(McapProblem(p, None, f"footer points the summary at byte {s_at}, "
                                                                 f"it starts at {summary_at}"))
                        elif computed != stored:
                            problems.append(McapProblem(p, None, f"summary CRC mismatch (stored 0x{stored:08x}, "
                                                                 f"computed 0x{computed:08x})"))
    except McapCorruption as exc:
        problems.append(exc.problem)
    return out, problems
