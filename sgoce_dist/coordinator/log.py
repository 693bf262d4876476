"""The MCAP run log: one file per run, msgpack-encoded messages, jsonschema channel schemas.

Channels (topic → what):

- ``/run``        the run header: experiment dict + hash, seed, budget, mode, window,
                  coordinator id, protocol version, command line (first message; a resumed
                  run writes a new file whose header names the log it continues).
- ``/request``    every evaluation the Evolver asked for (one record at ``Evolver.ask()``,
                  ``new=True``): the genome's content key (:mod:`.genomes`), eval id,
                  island, seed, genome (wire form).
- ``/dispatch``   every request message sent: worker, deadline and its ``[eval id,
                  attempt]`` items (first attempts and re-issues alike).
- ``/result``     every *accepted* result (the one ``Evolver.tell()`` got): fitness, terms,
                  failed/reason, worker, attempt, worker timings, round-trip latency.
- ``/failure``    an evaluation given up after its attempts (told to the Evolver as failed).
- ``/dropped``    duplicates and stale results (dropped, counted).
- ``/rejection``  messages refused by validation (reason category + detail; the first 20
  of each reason and every 1000th, with the running ``count`` of the reason and ``total``).
- ``/worker``     workers joining, leaving, refused, timed out.
- ``/event``      integration events returned by ``Evolver.tell()`` (replacements...).
- ``/migration``  migrants sent to / received from other coordinators.
- ``/snapshot``   periodic ``Evolver.snapshot()``, the genomes this log's requests
                  carried as references to them (:mod:`.genomes`).
- ``/summary``    the end-of-run summary (counters, champion).

The order of ``/request`` (new) and ``/result``/``/failure``/``/migration`` (in) messages in
the file is the order of the coordinator's ``ask``/``tell``/immigration calls: replaying it
rebuilds the Evolver exactly (see ``cli_resume``).

The file is written by :mod:`.mcapwrite` (the bytes mcap's own ``Writer`` writes, at a
fraction of its cost per message). Chunks are zstd-compressed and closed every
``flush_s`` seconds (1 s), so a killed coordinator loses at most that tail. Compression
works per chunk: a shorter ``flush_s`` keeps less at risk but compresses worse
(docs/runtime.md gives the figures). The reader is a streaming reader: a file cut by a
crash (no footer) is read up to its last complete record, and :func:`read_log` reports
how it ended: truncated (the file stops inside a record) or corrupt (a complete record
that does not parse, a chunk whose CRC does not match), with the byte offset.
"""

from __future__ import annotations

import json
import os
import re
import threading
import time
from collections.abc import Collection, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import msgpack

from . import mcapchunk
from .mcapwrite import McapWriter
from .records import RECORDS, SCHEMAS, check_record  # noqa: F401 (re-exported)


def _default(o: Any) -> Any:
    # numpy scalars / arrays and tuples reach us from snapshots; make them msgpack-able
    if hasattr(o, "tolist"):
        return o.tolist()
    if isinstance(o, set | frozenset):
        return sorted(o)
    raise TypeError(f"cannot encode {type(o).__name__} in the run log")


def _pack(obj: Any) -> bytes:
    return msgpack.packb(obj, use_bin_type=True, default=_default)


class RunLog:
    """Append-only MCAP writer with periodic flushing (crash safety)."""

    def __init__(self, path: str | os.PathLike, flush_s: float = 1.0,
                 chunk_size: int = 1024 * 1024, compression: str = "zstd",
                 final_path: str | os.PathLike | None = None):
        """``final_path``: the name the log takes at :meth:`publish` (a resumed run writes
        under a temporary name until its copy of the old log is complete, so that an
        interrupted copy is never taken for the latest log)."""
        self.path = os.fspath(path)
        self.final_path = None if final_path is None else os.fspath(final_path)
        kinds = {"zstd": "zstd", "lz4": "lz4", "none": ""}
        if compression not in kinds:
            raise ValueError(f"log compression must be one of {sorted(kinds)}, "
                             f"got {compression!r}")
        self._f: BinaryIO = open(self.path, "wb")  # noqa: SIM115 (closed in close())
        self._w = McapWriter(self._f, chunk_size=chunk_size, compression=kinds[compression])
        self._w.start(profile="sgoce", library="sgoce-dist")
        self._channels: dict[str, int] = {}
        for topic, schema in SCHEMAS.items():
            sid = self._w.register_schema(name=f"sgoce{topic.replace('/', '.')}",
                                          encoding="jsonschema",
                                          data=json.dumps(schema).encode())
            self._channels[topic] = self._w.register_channel(
                topic=topic, message_encoding="msgpack", schema_id=sid)
        self._seq = 0
        self._lock = threading.Lock()
        self._queued: list[tuple[str, bytes, int]] | None = None  # writes behind a copy
        self._copier: threading.Thread | None = None
        self._copy_error: Exception | None = None
        self._publish_wanted = False
        self.flush_s = flush_s
        self._last_flush = time.monotonic()
        self.closed = False

    def write(self, topic: str, obj: dict | bytes, t_ns: int | None = None) -> None:
        """Append one record; ``obj`` may be its msgpack bytes already (a copied record).
        While :meth:`copy` runs, the record is queued behind the copied ones."""
        t = time.time_ns() if t_ns is None else t_ns
        data = obj if isinstance(obj, bytes) else _pack(obj)
        with self._lock:
            if self._queued is not None:
                self._queued.append((topic, data, t))
            else:
                self._append(topic, data, t)

    def _append(self, topic: str, data: bytes, t: int) -> None:
        self._seq += 1
        self._w.add_message(self._channels[topic], t, data, self._seq & 0xFFFFFFFF)

    def copy(self, records: Iterable[tuple[str, Any, int | None]]) -> None:
        """Append ``records`` (topic, message or its msgpack bytes, log time in ns), in a
        background thread started by :meth:`publish`: a resumed run copies its old log's
        prefix this way, so it replays its tail and starts integrating without waiting
        for the copy (nor sharing the CPU with it while it replays). Records written
        meanwhile are queued behind the copy, so the file order is the call order;
        :meth:`close` waits for it."""
        if self._copier is not None:
            raise RuntimeError("RunLog.copy: a copy is already pending")
        self._queued = []
        self._copier = threading.Thread(target=self._copy, args=(list(records),),
                                        name="log-copy", daemon=True)

    def _copy(self, recs: list[tuple[str, Any, int]]) -> None:
        try:
            for topic, m, t in recs:
                data = m if isinstance(m, bytes) else _pack(m)
                with self._lock:
                    self._append(topic, data, time.time_ns() if t is None else t)
        except Exception as exc:  # noqa: BLE001 (reported by publish/close)
            self._copy_error = exc
        finally:
            with self._lock:
                for rec in self._queued or ():
                    self._append(*rec)
                self._queued = None
                if self._publish_wanted and self._copy_error is None:
                    self._publish()

    def maybe_flush(self) -> None:
        if time.monotonic() - self._last_flush >= self.flush_s:
            self.flush()

    def publish(self) -> None:
        """Give the log its ``final_path`` (writing goes on into the same file); with a
        pending :meth:`copy`, start it: the log is renamed when it is complete."""
        with self._lock:
            if self._queued is None:
                self._publish()
                return
            self._publish_wanted = True
        if not self._copier.is_alive() and self._copier.ident is None:
            self._copier.start()

    def _publish(self) -> None:
        if self.final_path is not None and self.final_path != self.path:
            self._flush()
            os.replace(self.path, self.final_path)
            self.path = self.final_path

    def flush(self) -> None:
        """Close the current chunk and push it to the OS (survives a SIGKILL)."""
        with self._lock:
            self._flush()

    def _flush(self) -> None:
        self._w.flush()
        self._last_flush = time.monotonic()

    def close(self) -> None:
        """Finish the file (after a running :meth:`copy`); raises what a copy raised."""
        if self.closed:
            return
        if self._copier is not None:
            if self._copier.ident is None:  # never published: copy now, keep the name
                self._copier.start()
            self._copier.join()
        self.closed = True
        self._w.finish()
        self._f.flush()
        os.fsync(self._f.fileno())
        self._f.close()
        if self._copy_error is not None:
            raise RuntimeError(f"copying the old log failed: {self._copy_error!r}")


@dataclass(frozen=True)
class LogProblem:
    """How a log ended other than at its footer: ``kind`` ``truncated`` (no footer: the
    file stops at or inside a record, as a killed writer leaves it) or ``corrupt`` (a
    complete record that does not parse or whose CRC does not match); ``offset``: the
    byte where that record starts."""

    kind: str
    offset: int
    size: int
    detail: str

    def describe(self, path: str | os.PathLike) -> str:
        """One line for the user."""
        if self.kind == "truncated" and self.offset >= self.size:
            return (f"{path} ends at byte {self.size} without its footer (the writer was "
                    "killed, or is still writing): every record before is read")
        if self.kind == "truncated":
            return (f"{path} ends inside a record at byte {self.offset} of {self.size} "
                    "(the writer was killed): read up to there")
        return (f"{path} is corrupt at byte {self.offset} of {self.size} ({self.detail}): "
                "read up to there, the rest is ignored")


def _classify(f: BinaryIO, offset: int, size: int, exc: Exception) -> LogProblem:
    """Truncated when the record starting at ``offset`` runs past the end of the file."""
    f.seek(offset)
    head = f.read(9)
    length = int.from_bytes(head[1:9], "little") if len(head) == 9 else None
    if length is None or offset + 9 + length > size:
        return LogProblem("truncated", offset, size, f"{type(exc).__name__}")
    return LogProblem("corrupt", offset, size, f"{type(exc).__name__}: {exc}"[:200])


def read_log(path: str | os.PathLike, problems: list[LogProblem] | None = None,
             raw: Collection[str] = ()) -> Iterator[tuple[str, Any, int]]:
    """Yield ``(topic, message, log_time_ns)`` in file order, up to the footer or to the
    last complete, valid record; in the latter case a :class:`LogProblem` is appended to
    ``problems`` (when given). Messages of the topics in ``raw`` are yielded as their
    msgpack bytes, undecoded (:func:`unpack` decodes them): a reader that only counts or
    copies them skips most of the decoding."""
    from mcap.records import Channel, Chunk, Message
    from mcap.stream_reader import StreamReader

    channels: dict[int, str] = {}
    keep = frozenset(raw)

    def decoded(cid: int, data: bytes, t: int) -> tuple[str, Any, int]:
        topic = channels[cid]
        return topic, (bytes(data) if topic in keep else unpack(data)), t

    with open(path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        reader = StreamReader(f, skip_magic=False, emit_chunks=True, validate_crcs=True)
        it = reader.records
        good = 8  # past the magic
        while True:
            try:
                rec = next(it)
                batch = []
                if isinstance(rec, Chunk):
                    for op, cid, payload, t in mcapchunk.records(mcapchunk.decompress(rec)):
                        if op == mcapchunk.OP_CHANNEL:
                            channels[cid] = payload
                        elif cid in channels:
                            batch.append(decoded(cid, payload, t))
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec.topic
                elif isinstance(rec, Message) and rec.channel_id in channels:
                    batch.append(decoded(rec.channel_id, rec.data, rec.log_time))
            except StopIteration:
                return
            except Exception as exc:
                if problems is not None:
                    problems.append(_classify(f, good, size, exc))
                return
            good = f.tell()
            yield from batch


def latest_log(folder: str | os.PathLike) -> Path:
    """The newest log of a run folder: the continued log ``run.r<k>.mcap`` of the highest
    ``k`` that ``sgoce resume`` finished writing (not a ``.partial`` one), else
    ``run.mcap``."""
    folder = Path(folder)
    ks = [int(m[1]) for p in folder.glob("run.r*.mcap")
          if (m := re.fullmatch(r"run\.r(\d+)\.mcap", p.name))]
    return folder / (f"run.r{max(ks)}.mcap" if ks else "run.mcap")


def unpack(data: bytes | Any) -> Any:
    """A log message from its msgpack bytes (a message already decoded is returned as is)."""
    if isinstance(data, bytes | bytearray | memoryview):
        return msgpack.unpackb(data, raw=False, strict_map_key=False)
    return data

