"""The run log's records: the fields of each channel, defined once.

:data:`RECORDS` gives each topic's fields as :mod:`sgoce_dist.schema` specs (a record
that holds a wire item reuses the item's fields, :data:`sgoce_dist.protocol.RESULT_ITEM`
for ``/result``); :data:`SCHEMAS`, their JSON Schemas, is what each MCAP channel registers;
:func:`check_record` validates a record. ``python -m sgoce_dist.coordinator.records``
prints the field table of docs/runtime.md.
"""

from __future__ import annotations

from collections.abc import Mapping

from .. import protocol as P
from ..schema import Field, check, json_schema, markdown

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
             "deadline_s": _o("float", "seconds an attempt may take"),
             "max_attempts": _o("int", "attempts before an evaluation fails"),
             "island_base": _o("int", "global number of its first island"),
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


if __name__ == "__main__":  # the record table of docs/runtime.md
    print(markdown(RECORDS), end="")
