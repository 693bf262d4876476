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

Chunks are zstd-compressed and closed (mcap's ``Writer.flush``) every ``flush_s`` seconds
(1 s), so a killed coordinator loses at most that tail. Compression works per chunk:
a shorter ``flush_s`` keeps less at risk but compresses worse (docs/runtime.md gives the
figures). The reader is a streaming reader: a file cut by a crash (no footer) is read up to
its last complete record, and :func:`read_log` reports how it ended: truncated (the file
stops inside a record) or corrupt (a complete record that does not parse, a chunk whose CRC
does not match), with the byte offset.
"""

from __future__ import annotations

import json
import os
import threading
import time
from collections.abc import Collection, Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any, BinaryIO

import msgpack

from .. import protocol as P
from ..schema import Field, check, json_schema, markdown
from . import mcapchunk

F = Field


def _o(kind: str, doc: str = "", **kw) -> Field:
    """An optional field."""
    return F(kind, optional=True, doc=doc, **kw)


_RESULT = {k: f for k, f in P.RESULT_ITEM.items() if k not in ("trace", "info")}

RECORDS: dict[str, dict[str, Field]] = {
    "/run": {"run": F("str", doc="the run's name"),
             "coordinator": _o("str", "the coordinator's id"),
             "experiment": F("map", doc="the experiment dict (the run is self-contained)"),
             "config_hash": F("str", doc="its content hash (protocol.config_hash)"),
             "seed": F("int", doc="the run's seed"), "budget": F("int", doc="offspring events"),
             "mode": _o("str", "ordered | unordered"), "window": _o("int", "W"),
             "protocol": _o("list", "[major, minor]"),
             "continues": _o("str", "the log a resumed run continues"),
             "frozen": _o("custom", "content hashes of the frozen modules' genome files",
                          json={"type": "object"})},
    "/request": {"key": _o("str", "content key of the genome (coordinator/genomes.py)"),
                 "eval_id": P.EVAL_ID,
                 "attempt": F("int", 0, 1000, doc="0: the request of a new evaluation"),
                 "island": _o("int", "the island it belongs to"),
                 "seed": _o("int", "simulation (bias-noise) seed", hi=2**64 - 1),
                 "worker": F("str", doc="empty: not dispatched yet (see /dispatch)"),
                 "genome": _o("custom", P.GENOME.doc, json=P.GENOME.json),
                 "deadline": _o("float"), "new": F("bool", doc="Evolver.ask() made it")},
    "/dispatch": {"worker": F("str", doc="the worker it went to"),
                  "deadline": _o("float", "unix time"),
                  "items": F("list", doc="[eval_id, attempt] pairs")},
    "/result": {**_RESULT, "worker": F("str", doc="the worker whose result was accepted"),
                "latency": F("float", doc="seconds from the first dispatch to this result"),
                "island": _o("int", "the island it belongs to")},
    "/robot_dispatch": {"eval_id": P.EVAL_ID, "robot": F("str", doc="the robot endpoint")},
    "/robot_result": {"eval_id": P.EVAL_ID, "robot": F("str", doc="the robot endpoint"),
                      "fitness": _o("float", "the trial's fitness", neg_inf="if_failed"),
                      "terms": _o("map"), "failed": _o("bool"), "reason": _o("str"),
                      "sim": F("map", doc="the same controller's simulated result"),
                      "gap": _o("custom", "robot minus simulated fitness",
                                json={"type": ["number", "null"]}),
                      "info": _o("map"), "trace": _o("map", "the robot's own record")},
    "/failure": {"eval_id": P.EVAL_ID, "attempts": _o("int", "attempts made"),
                 "reason": F("str", doc="the last attempt's reason")},
    "/dropped": {"eval_id": _o("int"), "attempt": _o("int"), "worker": _o("str"),
                 "why": _o("str", "duplicate, stale...")},
    "/rejection": {"source": _o("str", "who sent it"),
                   "reason": F("str", doc="the reason category (docs/runtime.md)"),
                   "detail": _o("str"), "count": _o("int", "this reason's running count"),
                   "total": _o("int", "all reasons' running count")},
    "/worker": {"worker": _o("str"), "event": _o("str", "joined, left, deadline, refused..."),
                "kind": _o("str", "sim | robot"), "slots": _o("int")},
    "/event": {"events": _o("list", "the Evolver's integration events of one loop")},
    "/migration": {"direction": _o("str", "out | in"), "src_island": _o("int"),
                   "dst_island": _o("int"), "coordinator": _o("str"),
                   "migrants": _o("list", "[{genome, fitness}]")},
    "/snapshot": {"integrated": _o("int", "results integrated when it was taken"),
                  "state": _o("custom", "Evolver.snapshot(), genomes by key",
                              json={"type": "object"})},
    "/summary": {"integrated": _o("int"), "failures": _o("int"),
                 "rejections": _o("map", "per reason, exact"), "dropped": _o("int"),
                 "champion_fitness": _o("custom", "", json={"type": ["number", "null"]})},
}
"""The fields of each log record (the wire items' fields where a record holds one:
:data:`sgoce_dist.protocol.RESULT_ITEM`...); :data:`SCHEMAS` is their JSON Schema, which
each channel registers."""

SCHEMAS: dict[str, dict] = {topic: json_schema(spec) for topic, spec in RECORDS.items()}


def check_record(topic: str, m: Mapping) -> None:
    """Validate a record against :data:`RECORDS` (raises :class:`sgoce_dist.schema.Bad`)."""
    check(m, RECORDS[topic], topic)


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
        from mcap.writer import CompressionType, Writer

        self.path = os.fspath(path)
        self.final_path = None if final_path is None else os.fspath(final_path)
        kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                 "none": CompressionType.NONE}
        if compression not in kinds:
            raise ValueError(f"log compression must be one of {sorted(kinds)}, "
                             f"got {compression!r}")
        self._f: BinaryIO = open(self.path, "wb")  # noqa: SIM115 (closed in close())
        self._w = Writer(self._f, chunk_size=chunk_size, compression=kinds[compression])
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
        self._w.add_message(channel_id=self._channels[topic], log_time=t, publish_time=t,
                            data=data, sequence=self._seq & 0xFFFFFFFF)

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


def unpack(data: bytes | Any) -> Any:
    """A log message from its msgpack bytes (a message already decoded is returned as is)."""
    if isinstance(data, bytes | bytearray | memoryview):
        return msgpack.unpackb(data, raw=False, strict_map_key=False)
    return data


if __name__ == "__main__":  # the record table of docs/runtime.md
    print(markdown(RECORDS), end="")
