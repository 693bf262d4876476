"""A chunked MCAP writer for the run log, byte for byte what mcap's ``Writer`` writes.

mcap's writer builds a record object per message and writes it field by field through a
byte-stream builder: some 30 Python calls per message, a tenth of the coordinator's time
per offspring at a few thousand offspring/s. This one packs a message's header with one
``struct`` call into the open chunk and appends its index entry. Chunks, message indexes,
statistics and the summary section are the MCAP specification's, in the order and with
the options of mcap's ``Writer`` defaults (chunking, every index, statistics, repeated
schemas and channels, summary offsets, chunk and summary CRCs, no data-section CRC):
``tests/coordinator/test_mcapwrite.py`` checks that both write the same bytes.

Schemas and channels are registered before the first message and written into the first
chunk (as mcap does). :meth:`McapWriter.flush` closes the open chunk and pushes it to the
OS: a killed writer leaves a file readable up to its last flushed chunk.
"""

from __future__ import annotations

import struct
import zlib
from typing import BinaryIO

MAGIC = b"\x89MCAP0\r\n"
LIBRARY = "sgoce-dist"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_MESSAGE_INDEX, OP_CHUNK_INDEX = 7, 8
OP_ATTACHMENT_INDEX, OP_STATISTICS, OP_METADATA_INDEX = 0x0A, 0x0B, 0x0D
OP_SUMMARY_OFFSET, OP_DATA_END = 0x0E, 0x0F

_MSG = struct.Struct("<BQHIQQ")      # opcode, length, channel, sequence, log, publish time
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_PAIR = struct.Struct("<QQ")


def _string(s: str) -> bytes:
    b = s.encode()
    return _U32.pack(len(b)) + b


def _record(op: int, body: bytes) -> bytes:
    return bytes((op,)) + _U64.pack(len(body)) + body


def _compressor(compression: str):
    if compression == "zstd":
        import zstandard

        return zstandard.compress
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.compress
    if compression == "":
        return None
    raise ValueError(f"MCAP chunk compression must be zstd, lz4 or '', got {compression!r}")


class McapWriter:
    """Append messages to an MCAP file: :meth:`start`, register, :meth:`add_message`,
    :meth:`flush` as often as wanted, :meth:`finish` once (the stream is not closed)."""

    def __init__(self, stream: BinaryIO, chunk_size: int = 1024 * 1024,
                 compression: str = "zstd") -> None:
        self._f = stream
        self.chunk_size = int(chunk_size)
        self.compression = compression
        self._compress = _compressor(compression)
        self._offset = 0                          # bytes written to the stream
        self._schemas: list[bytes] = []           # their records, for the summary
        self._channels: list[bytes] = []
        self._chunk = bytearray()                 # the open chunk's records
        self._index: dict[int, list[int]] = {}    # channel -> [time, offset, time, ...]
        self._n_chunk = 0                         # messages in the open chunk
        self._t_lo = self._t_hi = 0               # their log time range
        self._n = 0                               # messages in the closed chunks
        self._t_first = self._t_last = 0          # their log time range
        self._counts: dict[int, int] = {}         # channel -> messages, first-message order
        self._chunk_indexes: list[bytes] = []
        self._n_chunks = 0
        self.finished = False

    def _write(self, data: bytes) -> None:
        self._f.write(data)
        self._offset += len(data)

    def start(self, profile: str = "", library: str = LIBRARY) -> None:
        self._write(MAGIC)
        self._write(_record(OP_HEADER, _string(profile) + _string(library)))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self._schemas) + 1
        rec = _record(OP_SCHEMA, _U16.pack(sid) + _string(name) + _string(encoding)
                      + _U32.pack(len(data)) + data)
        self._schemas.append(rec)
        self._chunk += rec
        self._maybe_close()
        return sid

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        cid = len(self._channels) + 1
        rec = _record(OP_CHANNEL, _U16.pack(cid) + _U16.pack(schema_id) + _string(topic)
                      + _string(message_encoding) + _U32.pack(0))
        self._channels.append(rec)
        self._chunk += rec
        self._maybe_close()
        return cid

    def add_message(self, channel_id: int, log_time: int, data: bytes,
                    sequence: int = 0) -> None:
        """One message, its publish time its log time (the file's statistics are folded
        in from each chunk as it closes)."""
        chunk = self._chunk
        if self._n_chunk:
            if log_time < self._t_lo:
                self._t_lo = log_time
            if log_time > self._t_hi:
                self._t_hi = log_time
        else:
            self._t_lo = self._t_hi = log_time
        self._n_chunk += 1
        idx = self._index.get(channel_id)
        if idx is None:
            idx = self._index[channel_id] = []
        idx.append(log_time)
        idx.append(len(chunk))
        chunk += _MSG.pack(OP_MESSAGE, 22 + len(data), channel_id, sequence, log_time,
                           log_time)
        chunk += data
        if len(chunk) > self.chunk_size:
            self._close_chunk()

    def _maybe_close(self) -> None:
        if len(self._chunk) > self.chunk_size:
            self._close_chunk()

    def _close_chunk(self) -> None:
        """Write the open chunk and its message indexes (a chunk without messages waits)."""
        if not self._n_chunk:
            return
        self._n_chunks += 1
        if self._n:
            self._t_first = min(self._t_first, self._t_lo)
            self._t_last = max(self._t_last, self._t_hi)
        else:
            self._t_first, self._t_last = self._t_lo, self._t_hi
        self._n += self._n_chunk
        for cid, pairs in self._index.items():   # first-message order, chunk by chunk
            self._counts[cid] = self._counts.get(cid, 0) + len(pairs) // 2
        raw = bytes(self._chunk)
        data = self._compress(raw) if self._compress is not None else raw
        start = self._offset
        body = (_PAIR.pack(self._t_lo, self._t_hi) + _U64.pack(len(raw))
                + _U32.pack(zlib.crc32(raw)) + _string(self.compression)
                + _U64.pack(len(data)))
        self._write(bytes((OP_CHUNK,)) + _U64.pack(len(body) + len(data)) + body)
        self._write(data)
        chunk_length = self._offset - start
        offsets = []
        index_start = self._offset
        for cid, pairs in self._index.items():
            offsets.append(_U16.pack(cid) + _U64.pack(self._offset))
            self._write(_record(OP_MESSAGE_INDEX, _U16.pack(cid) + _U32.pack(8 * len(pairs))
                                + struct.pack(f"<{len(pairs)}Q", *pairs)))
        self._chunk_indexes.append(_record(OP_CHUNK_INDEX, b"".join((
            _PAIR.pack(self._t_lo, self._t_hi), _PAIR.pack(start, chunk_length),
            _U32.pack(10 * len(offsets)), *offsets, _U64.pack(self._offset - index_start),
            _string(self.compression), _PAIR.pack(len(data), len(raw))))))
        self._chunk.clear()
        self._index = {}
        self._n_chunk = 0
        self._t_lo = self._t_hi = 0

    def flush(self) -> None:
        """Close the open chunk (if it holds messages) and flush the stream."""
        self._close_chunk()
        self._f.flush()

    def finish(self) -> None:
        """The last chunk, the data end, the summary section and the footer."""
        if self.finished:
            return
        self.finished = True
        self._close_chunk()
        self._write(_record(OP_DATA_END, _U32.pack(0)))
        summary_start = self._offset
        groups: list[tuple[int, bytes]] = [
            (OP_SCHEMA, b"".join(self._schemas)), (OP_CHANNEL, b"".join(self._channels)),
            (OP_STATISTICS, _record(OP_STATISTICS, b"".join((
                _U64.pack(self._n), _U16.pack(len(self._schemas)),
                struct.pack("<IIII", len(self._channels), 0, 0, self._n_chunks),
                _PAIR.pack(self._t_first, self._t_last), _U32.pack(10 * len(self._counts)),
                *(_U16.pack(c) + _U64.pack(n) for c, n in self._counts.items()))))),
            (OP_CHUNK_INDEX, b"".join(self._chunk_indexes)),
            (OP_ATTACHMENT_INDEX, b""), (OP_METADATA_INDEX, b"")]
        summary, offsets, at = [], [], summary_start
        for op, data in groups:
            summary.append(data)
            offsets.append(_record(OP_SUMMARY_OFFSET, struct.pack("<BQQ", op, at, len(data))))
            at += len(data)
        summary_offset_start = at
        summary_data = b"".join(summary + offsets)
        head = struct.pack("<BQQQ", OP_FOOTER, 20, summary_start if summary_data else 0,
                           summary_offset_start)
        crc = zlib.crc32(head, zlib.crc32(summary_data))
        self._write(summary_data)
        self._write(head + _U32.pack(crc))
        self._write(MAGIC)
        self._f.flush()


__all__ = ["McapWriter"]
