"""The MCAP run log: compression, crash-safe flushing, truncation versus corruption."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import pytest
from mcap.reader import make_reader

from sgoce_dist.coordinator.log import RunLog, read_log

GENOME = {"subprograms": [{"o": ["DIVIDE", "GROW", "DIE"] * 20, "a": [0, 1, 2] * 20,
                           "p": [[0.5, 1.0]] * 60, "v": [None] * 60}]}


def write(path, n: int, flush_every: int = 0, **kw) -> list[tuple[str, dict]]:
    log = RunLog(path, **kw)
    recs = []
    for i in range(n):
        rec = ("/request", {"eval_id": i, "attempt": 0, "worker": "", "new": True,
                            "genome": GENOME, "seed": i})
        log.write(*rec)
        recs.append(rec)
        if flush_every and (i + 1) % flush_every == 0:
            log.flush()
    log.close()
    return recs


def test_chunks_are_compressed_and_read_back_exactly(tmp_path):
    recs = write(tmp_path / "z.mcap", 300, flush_every=50)
    write(tmp_path / "n.mcap", 300, flush_every=50, compression="none")
    zsize, nsize = (tmp_path / "z.mcap").stat().st_size, (tmp_path / "n.mcap").stat().st_size
    assert zsize * 5 < nsize                       # genomes are very repetitive
    assert [(t, m) for t, m, _ in read_log(tmp_path / "z.mcap")] == recs
    with open(tmp_path / "z.mcap", "rb") as f:      # mcap's own reader agrees
        summary = make_reader(f).get_summary()
        chunks = summary.chunk_indexes
        assert len(chunks) == 6 and {c.compression for c in chunks} == {"zstd"}
        assert summary.statistics.message_count == 300
    with pytest.raises(ValueError, match="compression"):
        RunLog(tmp_path / "x.mcap", compression="gzip")


def test_a_flushed_log_survives_a_crash_and_reports_truncation(tmp_path):
    """Copying the file while the writer is open is what a SIGKILL leaves behind: every
    flushed chunk, no footer. Cutting it inside the last chunk is a truncated tail."""
    path = tmp_path / "live.mcap"
    log = RunLog(path)
    for i in range(100):
        log.write("/request", {"eval_id": i, "new": True, "genome": GENOME})
        if i == 59:
            log.flush()
    killed = tmp_path / "killed.mcap"
    shutil.copy(path, killed)                      # 60 flushed, 40 still in memory
    log.close()
    problems = []
    got = [m["eval_id"] for t, m, _ in read_log(killed, problems)]
    assert got == list(range(60))                  # every flushed record, then no footer
    assert [(p.kind, p.offset) for p in problems] == [("truncated", killed.stat().st_size)]
    assert "without its footer" in problems[0].describe(killed)
    data = killed.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])        # inside the one chunk
    problems = []
    got = [m["eval_id"] for t, m, _ in read_log(cut, problems)]
    assert got == [] and len(problems) == 1
    p = problems[0]
    assert p.kind == "truncated" and p.size == len(data) // 2 and 0 < p.offset < p.size
    assert "ends inside a record at byte" in p.describe(cut)


def test_a_corrupt_chunk_is_reported_with_its_offset(tmp_path):
    path = tmp_path / "ok.mcap"
    write(path, 200, flush_every=50)
    data = bytearray(path.read_bytes())
    offsets = []
    with open(path, "rb") as f:
        for c in make_reader(f).get_summary().chunk_indexes:
            offsets.append(c.chunk_start_offset)
    third = offsets[2]
    data[third + 100] ^= 0xFF                      # flip a byte inside chunk 3's data
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    problems = []
    got = [m["eval_id"] for t, m, _ in read_log(bad, problems)]
    assert got == list(range(100))                 # chunks 1 and 2, then it stops
    assert [(p.kind, p.offset) for p in problems] == [("corrupt", third)]
    assert "is corrupt at byte" in problems[0].describe(bad)


def test_rerun_reads_the_compressed_log(tmp_path):
    rerun = os.path.join(os.path.dirname(sys.executable), "rerun")
    if not os.path.exists(rerun):
        pytest.skip("the rerun CLI is not installed next to this interpreter")
    path = tmp_path / "r.mcap"
    write(path, 120, flush_every=40)
    r = subprocess.run([rerun, "mcap", "info", str(path)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert "zstd" in (r.stdout + r.stderr).lower()


def test_a_log_written_under_a_temporary_name_takes_its_final_name_and_goes_on(tmp_path):
    final = tmp_path / "run.r1.mcap"
    log = RunLog(tmp_path / "run.r1.mcap.partial", final_path=final)
    log.write("/failure", {"eval_id": 1, "attempts": 3, "reason": "copied"})
    assert not final.exists()                 # an interrupted copy is never the latest log
    log.publish()
    log.write("/failure", {"eval_id": 2, "attempts": 3, "reason": "new"})
    log.close()
    assert not (tmp_path / "run.r1.mcap.partial").exists()
    assert [m["eval_id"] for _t, m, _ns in read_log(final)] == [1, 2]


def test_chunk_parser_agrees_with_mcaps_own(tmp_path):
    """mcapchunk.records against mcap's breakup_chunk (the reference) on every chunk of
    a compressed and an uncompressed log; a record running past its chunk is refused."""
    from mcap.records import Channel, Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk

    from sgoce_dist.coordinator import mcapchunk

    for comp in ("zstd", "none"):
        path = tmp_path / f"{comp}.mcap"
        write(path, 200, flush_every=30, compression=comp)
        n = 0
        with open(path, "rb") as f:
            for rec in StreamReader(f, emit_chunks=True).records:
                if not isinstance(rec, Chunk):
                    continue
                last = rec
                want = [(mcapchunk.OP_CHANNEL, r.id, r.topic, 0) if isinstance(r, Channel)
                        else (mcapchunk.OP_MESSAGE, r.channel_id, bytes(r.data), r.log_time)
                        for r in breakup_chunk(rec) if isinstance(r, Channel | Message)]
                got = [(op, c, bytes(p) if isinstance(p, bytes) else p, t)
                       for op, c, p, t in mcapchunk.records(mcapchunk.decompress(rec))]
                assert got == want
                n += sum(op == mcapchunk.OP_MESSAGE for op, *_ in got)
        assert n == 200
    data = mcapchunk.decompress(last)
    with pytest.raises(ValueError, match="past"):
        list(mcapchunk.records(data[:-3]))


def test_raw_topics_come_undecoded(tmp_path):
    import msgpack

    from sgoce_dist.coordinator.log import unpack

    recs = write(tmp_path / "r.mcap", 20)
    got = list(read_log(tmp_path / "r.mcap", raw=("/request",)))
    assert all(isinstance(m, bytes) for _t, m, _ in got)
    assert [unpack(m) for _t, m, _ in got] == [m for _t, m in recs]
    assert msgpack.unpackb(got[0][1]) == recs[0][1] and unpack(recs[0][1]) == recs[0][1]


def test_a_background_copy_comes_first_and_the_log_is_renamed_when_it_is_done(tmp_path):
    """copy() queues what is written after it until publish() has copied the old
    records: the file order is the call order; the name changes only then."""
    import msgpack

    final = tmp_path / "run.r1.mcap"
    log = RunLog(tmp_path / "run.r1.mcap.partial", final_path=final)
    log.write("/run", {"run": "x"})
    old = [("/result", msgpack.packb({"eval_id": i}), 1000 + i) for i in range(3000)]
    old.append(("/event", {"events": [["replace", 1]]}, 5000))   # a decoded one too
    log.copy(old)
    log.write("/result", {"eval_id": "tail"})                    # the replayed tail
    with pytest.raises(RuntimeError, match="pending"):
        log.copy([])
    log.publish()
    log.write("/result", {"eval_id": "new"})
    log.close()
    assert final.exists() and not (tmp_path / "run.r1.mcap.partial").exists()
    got = list(read_log(final))
    assert [m.get("eval_id") for _t, m, _ in got[1:3001]] == list(range(3000))
    assert [t for _t, _m, t in got[1:3002]] == [1000 + i for i in range(3000)] + [5000]
    assert [m.get("eval_id") for _t, m, _ in got[3002:]] == ["tail", "new"]


def test_a_copy_never_published_is_written_at_close_under_the_temporary_name(tmp_path):
    partial = tmp_path / "run.r1.mcap.partial"
    log = RunLog(partial, final_path=tmp_path / "run.r1.mcap")
    log.copy([("/result", {"eval_id": 1}, 7)])
    log.write("/result", {"eval_id": 2})
    log.close()                    # e.g. Ctrl-C during the replay
    assert not (tmp_path / "run.r1.mcap").exists()
    assert [m["eval_id"] for _t, m, _ in read_log(partial)] == [1, 2]


def test_a_run_folders_newest_log_is_its_last_finished_resume(tmp_path):
    from sgoce_dist.coordinator.log import latest_log

    assert latest_log(tmp_path) == tmp_path / "run.mcap"
    for name in ("run.mcap", "run.r1.mcap", "run.r2.mcap", "run.r10.mcap.partial",
                 "run.rx.mcap", "other.r9.mcap"):
        (tmp_path / name).write_bytes(b"")
    assert latest_log(tmp_path) == tmp_path / "run.r2.mcap"   # r10 is still being copied
    (tmp_path / "run.r10.mcap").write_bytes(b"")
    assert latest_log(tmp_path) == tmp_path / "run.r10.mcap"  # 10 > 2 as numbers
