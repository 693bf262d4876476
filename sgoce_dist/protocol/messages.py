"""The fields of every message type and their checks; :func:`decode`, which never raises."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from itertools import chain
from typing import Any

import msgpack

from ..schema import Bad, Field, check, check_float
from .base import (
    MAX_GENOME_DEPTH,
    MAX_INFO,
    MAX_ITEMS,
    MAX_TERMS,
    MAX_TRACE_BYTES,
    MSG_LIMITS,
    PROTOCOL_MAJOR,
    PROTOCOL_MINOR,
    Rejection,
)
from .encoding import config_hash


# ---------------------------------------------------------------- validation
def _items_of(spec: dict[str, Field] | None, what: str, empty_ok: bool = False
              ) -> Callable[[Any, str, bool], None]:
    """The check of an ``items`` list: 1..MAX_ITEMS maps (each checked against ``spec``;
    None: the receiver checks them one by one)."""
    def check_items(items: Any, where: str, _failed: bool) -> None:
        if not isinstance(items, list):
            raise Bad("wrong_type", f"{where}: expected a list, got {type(items).__name__}")
        if not items and not empty_ok:
            raise Bad("empty", f"{where.rsplit('.', 1)[0]}: no {what}")
        if len(items) > MAX_ITEMS:
            raise Bad("too_many", f"{where}: {len(items)} {what} > {MAX_ITEMS}")
        for i, it in enumerate(items):
            if not isinstance(it, dict):
                raise Bad("wrong_type", f"{where}[{i}] is not a map")
            if spec is not None:
                check(it, spec, f"{where}[{i}]")
    return check_items


_CONTAINERS = frozenset((list, dict))
_LIST = frozenset((list,))
_TREE_KEYS = frozenset(("o", "a", "p", "v"))


def _flat(v: Iterable) -> bool:
    """No list or map among ``v``'s elements (C-level iteration)."""
    return not any(map(_CONTAINERS.__contains__, map(type, v)))


def _wire_shaped(g: Any) -> bool:
    """A ``Genome.to_wire`` form: ``{"subprograms": [{"o": [scalars], "a": [scalars],
    "p": [[scalars]], "v": [scalars]}]}``, depth 5 with string keys; anything else is
    left to the generic :func:`_depth_ok` walk."""
    if type(g) is not dict or len(g) != 1 or type(subs := g.get("subprograms")) is not list:
        return False
    for t in subs:
        if type(t) is not dict or t.keys() != _TREE_KEYS:
            return False
        o, a, p, v = t["o"], t["a"], t["p"], t["v"]
        if not (type(o) is list and type(a) is list and type(p) is list and type(v) is list):
            return False
        if set(map(type, p)) - _LIST or not _flat(chain(o, a, v, chain.from_iterable(p))):
            return False
    return True


def _genome(g: Any, where: str, _failed: bool) -> None:
    if not isinstance(g, dict | list):
        raise Bad("wrong_type", f"{where}: expected a map or list, got {type(g).__name__}")
    if not _wire_shaped(g) and not _depth_ok(g, 0):
        raise Bad("bad_genome", f"{where} nested too deep or has odd types")


def _terms(terms: Any, where: str, failed: bool) -> None:
    if not isinstance(terms, dict):
        raise Bad("wrong_type", f"{where}: expected a map, got {type(terms).__name__}")
    if len(terms) > MAX_TERMS:
        raise Bad("too_many", f"{where}: {len(terms)} > {MAX_TERMS}")
    for name, v in terms.items():
        if not isinstance(name, str) or len(name) > 128:
            raise Bad("wrong_type", f"{where} has a bad name")
        if type(v) is float and v - v == 0.0:  # finite (inf and nan give nan)
            continue
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise Bad("wrong_type", f"{where}.{name}: expected a number")
        check_float(v, f"{where}.{name}", failed)


def _depth_ok(o: Any, depth: int) -> bool:
    """Nesting depth of containers <= MAX_GENOME_DEPTH and string map keys. (Scalars need
    no check: ``decode`` refuses msgpack extension types, so only msgpack's plain types
    can occur.)"""
    level = [o]
    for _ in range(MAX_GENOME_DEPTH - depth + 1):
        nxt: list = []
        for c in level:
            if type(c) is dict:
                if not all(type(k) is str for k in c):
                    return False
                nxt += [v for v in c.values() if type(v) is list or type(v) is dict]
            elif type(c) is list:
                nxt += [v for v in c if type(v) is list or type(v) is dict]
        if not nxt:
            return True
        level = nxt
    return False


def _no_ext(code: int, data: bytes) -> Any:
    raise ValueError(f"msgpack extension type {code} not allowed")


def _check_trace(tr: Any, where: str, _failed: bool = False) -> None:
    """A flat map of named scalars, strings, byte strings and lists of strings."""
    if not isinstance(tr, dict) or len(tr) > MAX_TERMS:
        raise Bad("wrong_type", f"{where}: not a map of at most {MAX_TERMS} fields")
    size = 0
    for k, v in tr.items():
        if not isinstance(k, str) or len(k) > 64:
            raise Bad("wrong_type", f"{where} has a bad field name")
        if isinstance(v, bytes | str):
            size += len(v)
        elif isinstance(v, list):
            if len(v) > 64 or not all(isinstance(x, str) and len(x) <= 64 for x in v):
                raise Bad("wrong_type", f"{where}.{k}: a list of at most 64 short strings")
        elif isinstance(v, float) and not math.isfinite(v):
            raise Bad("non_finite", f"{where}.{k} is not finite")
        elif not isinstance(v, int | float | bool):
            raise Bad("wrong_type", f"{where}.{k}: unsupported {type(v).__name__}")
    if size > MAX_TRACE_BYTES:
        raise Bad("oversized", f"{where}: {size} bytes > {MAX_TRACE_BYTES}")


def _check_info(info: Any, where: str, _failed: bool = False) -> None:
    if not isinstance(info, dict) or len(info) > MAX_INFO:
        raise Bad("wrong_type", f"{where}: not a map of at most {MAX_INFO} entries")
    for k, v in info.items():
        if not isinstance(k, str) or len(k) > 64:
            raise Bad("wrong_type", f"{where} has a bad key")
        if isinstance(v, str):
            if len(v) > 256:
                raise Bad("too_long", f"{where}.{k}: longer than 256 characters")
        elif isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise Bad("wrong_type", f"{where}.{k}: a short string or a finite number")


_OBJ = {"type": "object"}
GENOME = Field("custom", check=_genome, json={"type": ["object", "array"]},
               doc=f"a genome in wire form (core.tree.Genome; nesting ≤ {MAX_GENOME_DEPTH})")
EVAL_ID = Field("int", doc="the coordinator's evaluation id")
ATTEMPT = Field("int", 1, 1000, doc="attempt number (re-issues count up)")

REQUEST_ITEM: dict[str, Field] = {
    "eval_id": EVAL_ID, "attempt": ATTEMPT,
    "seed": Field("int", 0, 2**64 - 1, doc="simulation (bias-noise) seed"),
    "deadline": Field("float", doc="unix time after which the result is no longer wanted"),
    "genome": GENOME,
}
"""One evaluation of an ``eval_req`` message."""

RESULT_ITEM: dict[str, Field] = {
    "eval_id": EVAL_ID, "attempt": ATTEMPT,
    "failed": Field("bool", doc="the evaluation failed (fitness -inf)"),
    "fitness": Field("float", neg_inf="if_failed", doc="larger is better"),
    "terms": Field("custom", check=_terms, json=_OBJ,
                   doc=f"named fitness terms (at most {MAX_TERMS}, finite)"),
    "reason": Field("str", doc="why it failed, or why it stopped early"),
    "t_recv": Field("float", doc="worker's unix time at receipt"),
    "t_start": Field("float", doc="worker's unix time at start"),
    "t_end": Field("float", doc="worker's unix time at end"),
    "trace": Field("custom", optional=True, check=_check_trace, json=_OBJ,
                   doc="a robot's own record of the trial (flat map)"),
    "info": Field("custom", optional=True, check=_check_info, json=_OBJ,
                  doc=f"up to {MAX_INFO} short strings or numbers"),
}
"""One item of an ``eval_res`` message (checked by the receiver: :func:`check_result_item`)."""

NACK_ITEM: dict[str, Field] = {"eval_id": EVAL_ID, "attempt": ATTEMPT,
                               "reason": Field("str", doc="why it could not evaluate")}
"""One item of an ``eval_nack`` message: an evaluation handed back, with why."""

MIGRANT: dict[str, Field] = {"fitness": Field("float", neg_inf="always"), "genome": GENOME}
"""One migrant of a ``migrants`` message."""

_PEERS = {"run": Field("id", doc="the run"), "coord": Field("id", doc="the coordinator"),
          "worker": Field("id", doc="the worker (one process)")}

MESSAGES: dict[str, dict[str, Field]] = {
    "eval_req": {**_PEERS, "config": Field("hash", doc="the experiment's config hash"),
                 "items": Field("custom", check=_items_of(REQUEST_ITEM, "items"),
                                json={"type": "array"},
                                doc=f"1 to {MAX_ITEMS} evaluations (below)")},
    "eval_res": {**_PEERS, "items": Field("custom", check=_items_of(None, "items"),
                                          json={"type": "array"},
                                          doc=f"1 to {MAX_ITEMS} results, each checked "
                                              "on its own (below)")},
    "eval_nack": {**_PEERS, "leaving": Field("bool", optional=True,
                                             doc="the worker is shutting down (1.1): send "
                                                 "it nothing more; items may be empty"),
                  "items": Field("custom", check=_items_of(NACK_ITEM, "items"),
                                 json={"type": "array"},
                                 doc=f"1 to {MAX_ITEMS} evaluations handed back")},
    "config": {"hash": Field("str", doc="checked: the content must hash to it"),
               "experiment": Field("map", doc="the experiment dict")},
    "migrants": {"run": Field("id"), "coord": Field("id", doc="the sending coordinator"),
                 "src_island": Field("int", 0, 1_000_000, doc="global island sent from"),
                 "dst_island": Field("int", 0, 1_000_000, doc="global island sent to"),
                 "migrants": Field("custom", check=_items_of(MIGRANT, "migrants",
                                                             empty_ok=True),
                                   json={"type": "array"}, doc="the migrants (below)")},
    "estop": {"run": Field("id"), "robot": Field("id"),
              "by": Field("str", maxlen=128, doc="who tripped or cleared it"),
              "reason": Field("str", maxlen=512)},
    "gate": {"run": Field("id"), "robot": Field("id"),
             "by": Field("str", maxlen=128, doc="the operator")},
}
"""The fields of each message type (besides ``v`` and ``t``)."""

FIELD_TABLES: dict[str, dict[str, Field]] = {
    "eval_req": MESSAGES["eval_req"], "eval_req.items[]": REQUEST_ITEM,
    "eval_res": MESSAGES["eval_res"], "eval_res.items[]": RESULT_ITEM,
    "eval_nack": MESSAGES["eval_nack"], "eval_nack.items[]": NACK_ITEM,
    "config": MESSAGES["config"], "migrants": MESSAGES["migrants"],
    "migrants.migrants[]": MIGRANT, "estop": MESSAGES["estop"], "gate": MESSAGES["gate"],
}
"""Every field of every message, for the generated table of docs/runtime.md
(``python -m sgoce_dist.protocol`` prints it)."""


def check_result_item(it: dict) -> Rejection | None:
    """Validate one item of an ``eval_res`` message; None if it is valid."""
    try:
        check(it, RESULT_ITEM, "eval_res.item")
    except Bad as e:
        return Rejection(e.reason, e.detail)
    except Exception as e:
        return Rejection("invalid", f"{type(e).__name__}: {e}"[:300])
    return None


def _check_message(msg: dict) -> None:
    t = msg["t"]
    if t == "eval_nack" and msg.get("leaving") is True and msg.get("items") == []:
        return  # "I am leaving", with nothing to hand back
    check(msg, MESSAGES[t], t)
    if t == "config" and config_hash(msg["experiment"]) != msg["hash"]:
        raise Bad("hash_mismatch", "config: content does not match its hash")


def decode(data: bytes | bytearray | memoryview, expect: str | tuple[str, ...],
           run: str | None = None) -> dict | Rejection:
    """Decode and validate one message; never raises.

    ``expect``: the message type(s) acceptable on this key. ``run``: if given, the
    message's ``run`` field (where it has one) must match.
    """
    expected = (expect,) if isinstance(expect, str) else tuple(expect)
    limit = max(MSG_LIMITS[t] for t in expected)
    try:
        n = len(data)
        if n > limit:
            return Rejection("oversized", f"{n} bytes > limit {limit} for {'/'.join(expected)}")
        msg = msgpack.unpackb(bytes(data), raw=False, strict_map_key=True,
                              use_list=True, ext_hook=_no_ext)
    except Exception as e:  # msgpack raises many types (ExtraData, ValueError, ...)
        return Rejection("malformed", f"not a msgpack message: {type(e).__name__}: {e}"[:300])
    try:
        if not isinstance(msg, dict):
            raise Bad("malformed", f"message is a {type(msg).__name__}, not a map")
        v = msg.get("v")
        if (not isinstance(v, list) or len(v) != 2
                or not all(isinstance(x, int) and not isinstance(x, bool) for x in v)):
            raise Bad("malformed", "message has no protocol version 'v': [major, minor]")
        if v[0] != PROTOCOL_MAJOR:
            raise Bad("version", f"peer speaks protocol {v[0]}.{v[1]}, we speak "
                       f"{PROTOCOL_MAJOR}.{PROTOCOL_MINOR}: message refused")
        t = msg.get("t")
        if t not in expected:
            raise Bad("wrong_type", f"message type {str(t)[:40]!r} not expected here "
                       f"(expected {'/'.join(expected)})")
        _check_message(msg)
        if run is not None and "run" in msg and msg["run"] != run:
            raise Bad("wrong_run", f"message for run {msg['run']!r}, this is run {run!r}")
        return msg
    except Bad as e:
        return Rejection(e.reason, e.detail)
    except Exception as e:  # a checker bug must not crash a node either
        return Rejection("invalid", f"{type(e).__name__}: {e}"[:300])
