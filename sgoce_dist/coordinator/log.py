"""The MCAP run log: one file per run, msgpack-encoded messages, jsonschema channel schemas.

Channels (topic → what):

- ``/run``        the run header: experiment dict + hash, seed, budget, mode, window,
                  coordinator id, protocol version, command line (first message; a resumed
                  run writes a new file whose header names the log it continues).
- ``/request``    every evaluation the Evolver asked for (one record at ``Evolver.ask()``,
                  ``new=True``): eval id, island, seed, genome (wire form).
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
- ``/snapshot``   periodic ``Evolver.snapshot()``.
- ``/summary``    the end-of-run summary (counters, champion).

The order of ``/request`` (new) and ``/result``/``/failure``/``/migration`` (in) messages in
the file is the order of the coordinator's ``ask``/``tell``/immigration calls: replaying it
rebuilds the Evolver exactly (see ``cli_resume``). Chunks are closed and the file flushed
every ``flush_s`` seconds, so a killed coordinator loses at most that tail; the reader is
a streaming reader that tolerates a truncated file (no footer).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterator
from typing import Any, BinaryIO

import msgpack

_NUM = {"type": "number"}
_INT = {"type": "integer"}
_STR = {"type": "string"}


def _obj(props: dict, required: list[str] | None = None) -> dict:
    return {"type": "object", "properties": props, "required": required or [],
            "additionalProperties": True}


SCHEMAS: dict[str, dict] = {
    "/run": _obj({"run": _STR, "coordinator": _STR, "experiment": {"type": "object"},
                  "config_hash": _STR, "seed": _INT, "budget": _INT, "mode": _STR,
                  "window": _INT, "protocol": {"type": "array"}, "continues": _STR},
                 ["run", "experiment", "config_hash", "seed", "budget"]),
    "/request": _obj({"eval_id": _INT, "attempt": _INT, "island": _INT, "seed": _INT,
                      "worker": _STR, "genome": {}, "deadline": _NUM, "new": {"type": "boolean"}},
                     ["eval_id", "attempt", "worker", "new"]),
    "/dispatch": _obj({"worker": _STR, "deadline": _NUM, "items": {"type": "array"}},
                      ["worker", "items"]),
    "/result": _obj({"eval_id": _INT, "attempt": _INT, "worker": _STR, "fitness": _NUM,
                     "terms": {"type": "object"}, "failed": {"type": "boolean"},
                     "reason": _STR, "t_recv": _NUM, "t_start": _NUM, "t_end": _NUM,
                     "latency": _NUM}, ["eval_id", "attempt", "fitness", "failed"]),
    "/failure": _obj({"eval_id": _INT, "attempts": _INT, "reason": _STR},
                     ["eval_id", "reason"]),
    "/dropped": _obj({"eval_id": _INT, "attempt": _INT, "worker": _STR, "why": _STR}),
    "/rejection": _obj({"source": _STR, "reason": _STR, "detail": _STR, "count": _INT,
                        "total": _INT}, ["reason"]),
    "/worker": _obj({"worker": _STR, "event": _STR, "kind": _STR, "slots": _INT}),
    "/event": _obj({"events": {"type": "array"}}),
    "/migration": _obj({"direction": _STR, "src_island": _INT, "dst_island": _INT,
                        "coordinator": _STR, "migrants": {"type": "array"}}),
    "/snapshot": _obj({"integrated": _INT, "state": {}}),
    "/summary": _obj({"integrated": _INT, "failures": _INT, "rejections": {"type": "object"},
                      "dropped": _INT, "champion_fitness": _NUM}),
}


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

    def __init__(self, path: str | os.PathLike, flush_s: float = 0.5,
                 chunk_size: int = 256 * 1024):
        from mcap.writer import CompressionType, Writer

        self.path = os.fspath(path)
        self._f: BinaryIO = open(self.path, "wb")  # noqa: SIM115 (closed in close())
        self._w = Writer(self._f, chunk_size=chunk_size, compression=CompressionType.NONE)
        self._w.start(profile="sgoce", library="sgoce-dist")
        self._channels: dict[str, int] = {}
        for topic, schema in SCHEMAS.items():
            sid = self._w.register_schema(name=f"sgoce{topic.replace('/', '.')}",
                                          encoding="jsonschema",
                                          data=json.dumps(schema).encode())
            self._channels[topic] = self._w.register_channel(
                topic=topic, message_encoding="msgpack", schema_id=sid)
        self._seq = 0
        self.flush_s = flush_s
        self._last_flush = time.monotonic()
        self.closed = False

    def write(self, topic: str, obj: dict, t_ns: int | None = None) -> None:
        t = time.time_ns() if t_ns is None else t_ns
        self._seq += 1
        self._w.add_message(channel_id=self._channels[topic], log_time=t, publish_time=t,
                            data=_pack(obj), sequence=self._seq & 0xFFFFFFFF)

    def maybe_flush(self) -> None:
        if time.monotonic() - self._last_flush >= self.flush_s:
            self.flush()

    def flush(self) -> None:
        """Close the current chunk and push it to the OS (survives a SIGKILL)."""
        fin = getattr(self._w, "_Writer__finalize_chunk", None)  # mcap has no public API
        if fin is not None:
            fin()
        self._f.flush()
        self._last_flush = time.monotonic()

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self._w.finish()
        self._f.flush()
        os.fsync(self._f.fileno())
        self._f.close()


def read_log(path: str | os.PathLike) -> Iterator[tuple[str, dict, int]]:
    """Yield ``(topic, message, log_time_ns)`` in file order; tolerates a truncated file."""
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    channels: dict[int, str] = {}
    with open(path, "rb") as f:
        reader = StreamReader(f, skip_magic=False, validate_crcs=False)
        it = reader.records
        while True:
            try:
                rec = next(it)
            except StopIteration:
                return
            except Exception:  # truncated tail (no footer, partial record/chunk)
                return
            if isinstance(rec, Channel):
                channels[rec.id] = rec.topic
            elif isinstance(rec, Message):
                topic = channels.get(rec.channel_id)
                if topic is None:
                    continue
                try:
                    obj = msgpack.unpackb(rec.data, raw=False, strict_map_key=False)
                except Exception:
                    return
                yield topic, obj, rec.log_time
