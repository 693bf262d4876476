"""The run log's MCAP writer against mcap's own Writer (the reference): the same calls
must give the same bytes, and mcap's readers must read the file back."""

from __future__ import annotations

import io

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from sgoce_dist.coordinator.mcapwrite import McapWriter

KINDS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "": CompressionType.NONE}


def _script(seed: int) -> list[tuple]:
    """A random call sequence: 3 schemas and 4 channels, then messages of random sizes,
    times (not monotonic: copied records keep their own) and channels, with flushes."""
    rng = np.random.default_rng(seed)
    calls: list[tuple] = [("schema", f"s{i}", "jsonschema", bytes(rng.integers(0, 256, i * 7,
                                                                               np.uint8)))
                          for i in range(3)]
    calls += [("channel", f"/t{i}", "msgpack", int(rng.integers(1, 4))) for i in range(4)]
    t = 1_700_000_000_000_000_000
    for seq in range(int(rng.integers(1, 400))):
        t += int(rng.integers(-1000, 100_000))
        data = bytes(rng.integers(0, 256, int(rng.integers(0, 3000)), np.uint8))
        calls.append(("msg", int(rng.integers(1, 5)), t, data, seq))
        if rng.random() < 0.03:
            calls.append(("flush",))
    return calls


def _drive(w, calls, add_message) -> None:
    w.start(profile="sgoce", library="lib")
    for c in calls:
        if c[0] == "schema":
            w.register_schema(name=c[1], encoding=c[2], data=c[3])
        elif c[0] == "channel":
            w.register_channel(topic=c[1], message_encoding=c[2], schema_id=c[3])
        elif c[0] == "msg":
            add_message(w, *c[1:])
        else:
            w.flush()
    w.finish()


def _ours(calls, compression: str, chunk_size: int) -> bytes:
    buf = io.BytesIO()
    _drive(McapWriter(buf, chunk_size=chunk_size, compression=compression), calls,
           lambda w, cid, t, data, seq: w.add_message(cid, t, data, sequence=seq))
    return buf.getvalue()


def _mcaps(calls, compression: str, chunk_size: int) -> bytes:
    buf = io.BytesIO()
    _drive(Writer(buf, chunk_size=chunk_size, compression=KINDS[compression]), calls,
           lambda w, cid, t, data, seq: w.add_message(channel_id=cid, log_time=t, data=data,
                                                      publish_time=t, sequence=seq))
    return buf.getvalue()


@pytest.mark.parametrize("compression", ["zstd", "lz4", ""])
@pytest.mark.parametrize("seed", range(6))
def test_same_bytes_as_mcaps_writer(seed, compression):
    calls = _script(seed)
    chunk_size = [1 << 20, 4096, 100][seed % 3]   # one chunk, several, one per message
    assert _ours(calls, compression, chunk_size) == _mcaps(calls, compression, chunk_size)


def test_mcaps_readers_read_it_back():
    calls = _script(7)
    data = _ours(calls, "zstd", 4096)
    reader = make_reader(io.BytesIO(data))
    got = [(ch.id, m.log_time, m.data, m.sequence) for _s, ch, m in
           reader.iter_messages(log_time_order=False)]
    want = [(c[1], c[2], c[3], c[4]) for c in calls if c[0] == "msg"]
    assert got == want
    summary = reader.get_summary()
    assert summary.statistics.message_count == len(want)
    assert {c.compression for c in summary.chunk_indexes} == {"zstd"}


def test_no_messages_no_chunk():
    """Schemas and channels alone make no chunk (mcap writes none either): the summary
    still lists them."""
    calls = [("schema", "s", "jsonschema", b"{}"), ("channel", "/a", "msgpack", 1)]
    data = _ours(calls, "zstd", 1 << 20)
    assert data == _mcaps(calls, "zstd", 1 << 20)
    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary.chunk_indexes == [] and [c.topic for c in summary.channels.values()] == ["/a"]


def test_unknown_compression_is_refused():
    with pytest.raises(ValueError, match="compression"):
        McapWriter(io.BytesIO(), compression="gzip")
