"""The records inside an MCAP chunk, parsed directly (the log reader's hot loop).

mcap's own ``breakup_chunk`` builds a Python record object per message through a
byte-stream reader: on a 97 000-evaluation log (190 000 messages) that was about 40 of the
45 s that reading it cost, against about 1.5 s for this loop (docs/runtime.md).
Only what the run log holds is decoded: Channel records (id → topic) and Message records
(channel id, log time, payload); Schema records and anything else are skipped. The layout
is the MCAP specification's (little-endian; a record is opcode u8, length u64, body).
Malformed input raises ValueError, which :func:`~sgoce_dist.coordinator.log.read_log`
reports as a corrupt chunk.
"""

from __future__ import annotations

import zlib
from collections.abc import Iterator
from typing import Any

OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
_MESSAGE_HEAD = 2 + 4 + 8 + 8  # channel id, sequence, log time, publish time


def decompress(chunk: Any) -> bytes:
    """A Chunk record's records, decompressed and checked against its CRC."""
    comp = chunk.compression
    if comp == "":
        data = bytes(chunk.data)
    elif comp == "zstd":
        import zstandard

        data = zstandard.ZstdDecompressor().decompress(
            chunk.data, max_output_size=chunk.uncompressed_size)
    elif comp == "lz4":
        import lz4.frame

        data = lz4.frame.decompress(chunk.data)
    else:
        raise ValueError(f"unsupported chunk compression {comp!r}")
    if len(data) != chunk.uncompressed_size:
        raise ValueError(f"chunk decompresses to {len(data)} bytes, "
                         f"its header says {chunk.uncompressed_size}")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ValueError("chunk CRC mismatch")
    return data


def records(data: bytes) -> Iterator[tuple[int, int, Any, int]]:
    """``(opcode, channel_id, payload, log_time)`` for the Channel and Message records of
    a decompressed chunk: a Channel gives its topic (str) as payload and log time 0, a
    Message its data (bytes)."""
    i, n = 0, len(data)
    frm = int.from_bytes
    while i < n:
        if i + 9 > n:
            raise ValueError(f"record header cut at byte {i} of the chunk")
        op = data[i]
        length = frm(data[i + 1:i + 9], "little")
        body, end = i + 9, i + 9 + length
        if end > n:
            raise ValueError(f"record at byte {i} of the chunk runs past its end")
        if op == OP_MESSAGE:
            if length < _MESSAGE_HEAD:
                raise ValueError(f"message record at byte {i} is too short")
            yield (OP_MESSAGE, data[body] | (data[body + 1] << 8),
                   data[body + _MESSAGE_HEAD:end], frm(data[body + 6:body + 14], "little"))
        elif op == OP_CHANNEL:
            if length < 8:
                raise ValueError(f"channel record at byte {i} is too short")
            tlen = frm(data[body + 4:body + 8], "little")
            if body + 8 + tlen > end:
                raise ValueError(f"channel record at byte {i}: topic runs past the record")
            yield (OP_CHANNEL, data[body] | (data[body + 1] << 8),
                   data[body + 8:body + 8 + tlen].decode(), 0)
        i = end
