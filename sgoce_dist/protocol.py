"""The sgoce wire protocol: message types, key expressions, versions, limits, validation.

Every side (coordinator, worker, robot endpoint) imports this one module. It has no
dependency on Zenoh at import time (``zenoh_config`` imports it lazily) and none on
``sim``.

Messages are msgpack maps (never pickle). Every message has ``"v": [major, minor]`` and
``"t": <type>``. A peer speaking another *major* version is refused with a clear log
line; a different minor is accepted (minor versions only add optional fields).

Decoding never raises to the caller's event loop: :func:`decode` returns either a
validated message dict or a :class:`Rejection`, which the caller counts and logs.

Key expressions (``<run>``, ``<id>`` are ``[A-Za-z0-9_.-]{1,64}``)::

    sgoce/<run>/worker/<wid>/eval           requests to one worker (subscriber on the worker)
    sgoce/<run>/results/<cid>               results and nacks to one coordinator
    sgoce/<run>/config/<hash>               experiment configs (queryable on the coordinator)
    sgoce/<run>/migrants/<island>           migrants for an island (any coordinator)
    sgoce/<run>/alive/worker/<wid>/<kind>/<slots>/<major>.<minor>   worker liveliness token
    sgoce/<run>/alive/coordinator/<cid>     coordinator liveliness token
    sgoce/<run>/robot/<wid>/estop           trip a robot's emergency stop
    sgoce/<run>/robot/<wid>/estop/clear     clear it (an operator's credentials only)
    sgoce/<run>/robot/<wid>/gate            an operator confirms the robot's start pose

Liveliness tokens have no payload in Zenoh, so the worker token's key carries kind,
slots and protocol version after the ``alive/worker/<wid>`` prefix. A worker's ``<wid>``
names one process: its ``--id`` label, ``.``, and 8 hex digits of its Zenoh session id.
"""

from __future__ import annotations

import hashlib
import logging
import math
import threading
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from itertools import chain
from typing import Any

import msgpack

from .schema import ID_RE, Bad, Field, check, check_float, markdown

log = logging.getLogger("sgoce.protocol")

PROTOCOL_MAJOR = 1
PROTOCOL_MINOR = 2  # 1.2: results may carry trace/info; robot e-stop and gate
VERSION = (PROTOCOL_MAJOR, PROTOCOL_MINOR)

# ---------------------------------------------------------------- size limits (bytes)
MAX_REQUEST_BYTES = 16 * 1024 * 1024
MAX_RESULT_BYTES = 4 * 1024 * 1024
MAX_CONFIG_BYTES = 4 * 1024 * 1024
MAX_MIGRANTS_BYTES = 8 * 1024 * 1024
MAX_ITEMS = 4096            # evaluations per request/result message
MAX_TERMS = 64              # fitness terms per result
MAX_GENOME_DEPTH = 16       # nesting depth of a genome wire form
MAX_TRACE_BYTES = 2 * 1024 * 1024  # a result's optional trace (a robot's own record)
MAX_INFO = 16                       # entries of a result's optional info map

MSG_LIMITS = {
    "eval_req": MAX_REQUEST_BYTES,
    "eval_res": MAX_RESULT_BYTES,
    "eval_nack": MAX_RESULT_BYTES,
    "config": MAX_CONFIG_BYTES,
    "migrants": MAX_MIGRANTS_BYTES,
    "estop": 4096,
    "gate": 4096,
}
MAX_ANY_BYTES = max(MSG_LIMITS.values())


# ---------------------------------------------------------------- key expressions
def check_id(name: str, what: str = "id") -> str:
    """Validate a run / worker / coordinator id (it becomes a key-expression chunk)."""
    if not isinstance(name, str) or not ID_RE.match(name):
        raise ValueError(f"invalid {what} {name!r}: use 1-64 characters of [A-Za-z0-9_.-]")
    return name


def key_worker_eval(run: str, wid: str) -> str:
    return f"sgoce/{run}/worker/{wid}/eval"


def key_results(run: str, cid: str) -> str:
    return f"sgoce/{run}/results/{cid}"


def key_config(run: str, h: str) -> str:
    return f"sgoce/{run}/config/{h}"


def key_config_all(run: str) -> str:
    return f"sgoce/{run}/config/*"


def key_migrants(run: str, island: int | str) -> str:
    return f"sgoce/{run}/migrants/{island}"


def key_alive_worker(run: str, wid: str, kind: str, slots: int,
                     version: tuple[int, int] = VERSION) -> str:
    return f"sgoce/{run}/alive/worker/{wid}/{kind}/{int(slots)}/{version[0]}.{version[1]}"


def key_alive_workers(run: str) -> str:
    return f"sgoce/{run}/alive/worker/**"


def key_alive_coordinator(run: str, cid: str) -> str:
    return f"sgoce/{run}/alive/coordinator/{cid}"


def key_robot_estop(run: str, wid: str) -> str:
    return f"sgoce/{run}/robot/{wid}/estop"


def key_robot_estop_clear(run: str, wid: str) -> str:
    return f"sgoce/{run}/robot/{wid}/estop/clear"


def key_robot_gate(run: str, wid: str) -> str:
    return f"sgoce/{run}/robot/{wid}/gate"


@dataclass(frozen=True)
class WorkerToken:
    """What a worker's liveliness key says about it."""

    wid: str
    kind: str
    slots: int
    version: tuple[int, int]


def parse_worker_token(run: str, key: str) -> WorkerToken | Rejection:
    """Parse ``sgoce/<run>/alive/worker/<wid>/<kind>/<slots>/<maj>.<min>``."""
    prefix = f"sgoce/{run}/alive/worker/"
    if not key.startswith(prefix):
        return Rejection("bad_key", f"liveliness key {key!r} outside {prefix}")
    parts = key[len(prefix):].split("/")
    if len(parts) != 4:
        return Rejection("bad_key", f"liveliness key {key!r}: expected <wid>/<kind>/<slots>/<ver>")
    wid, kind, slots_s, ver_s = parts
    try:
        check_id(wid, "worker id")
        check_id(kind, "worker kind")
        slots = int(slots_s)
        maj_s, min_s = ver_s.split(".")
        version = (int(maj_s), int(min_s))
    except ValueError as e:
        return Rejection("bad_key", f"liveliness key {key!r}: {e}")
    if not 1 <= slots <= 4096:
        return Rejection("bad_key", f"liveliness key {key!r}: slots {slots} out of range")
    if version[0] != PROTOCOL_MAJOR:
        return Rejection("version", f"worker {wid} speaks protocol {version[0]}.{version[1]}, "
                         f"we speak {PROTOCOL_MAJOR}.{PROTOCOL_MINOR}: refused")
    return WorkerToken(wid, kind, slots, version)


# ---------------------------------------------------------------- rejections
@dataclass(frozen=True)
class Rejection:
    """A message that was refused; ``reason`` is a short category used as counter key."""

    reason: str
    detail: str

    def __bool__(self) -> bool:  # a Rejection is falsy so that `if msg:` reads naturally
        return False


class RejectionCounter:
    """Thread-safe counts of rejected messages by category, with a rate-limited log."""

    def __init__(self, logger: logging.Logger | None = None, where: str = ""):
        self.counts: Counter[str] = Counter()
        self._lock = threading.Lock()
        self._log = logger or log
        self._where = where

    def add(self, rej: Rejection, source: str = "") -> None:
        with self._lock:
            self.counts[rej.reason] += 1
            n = self.counts[rej.reason]
        if n <= 20 or n % 1000 == 0:
            self._log.warning("%srejected message (%s, #%d)%s: %s", self._where, rej.reason, n,
                              f" from {source}" if source else "", rej.detail)

    @property
    def total(self) -> int:
        with self._lock:
            return sum(self.counts.values())

    def as_dict(self) -> dict[str, int]:
        with self._lock:
            return dict(self.counts)


# ---------------------------------------------------------------- encoding helpers
def canonical_packb(obj: Any) -> bytes:
    """Canonical msgpack (maps with sorted keys, recursively) for content hashing."""

    def canon(o: Any) -> Any:
        if isinstance(o, dict):
            return {k: canon(o[k]) for k in sorted(o, key=lambda x: (str(type(x)), x))}
        if isinstance(o, list | tuple):
            return [canon(x) for x in o]
        return o

    return msgpack.packb(canon(obj), use_bin_type=True)


def config_hash(experiment: dict) -> str:
    """Content hash of an experiment dict (sha256 of canonical msgpack): the experiment's
    own ``core.experiment.experiment_hash`` when available."""
    try:
        from .core.experiment import experiment_hash
    except ImportError:  # pragma: no cover
        return hashlib.sha256(canonical_packb(experiment)).hexdigest()
    return experiment_hash(experiment)


@dataclass(frozen=True)
class Packed:
    """A value already in msgpack form (a genome's ``Genome.packed``): :func:`pack` splices
    its bytes in as they are, so a genome sent to many workers is packed once."""

    data: bytes


def pack(msg: dict) -> bytes:
    """The msgpack bytes of ``msg``; :class:`Packed` values inside maps and arrays are
    spliced in as they are (a map's Packed values come after its other entries: the bytes
    decode to ``msg`` with its Packed values decoded)."""
    if not _holds_packed(msg):
        return msgpack.packb(msg, use_bin_type=True)
    out: list[bytes] = []
    _pack_into(msg, out, msgpack.Packer(use_bin_type=True))
    return b"".join(out)


_SCALARS = frozenset((int, float, str, bool, bytes, type(None)))


def _holds_packed(obj: Any) -> bool:
    t = type(obj)
    if t in _SCALARS:
        return False
    if t is Packed or isinstance(obj, Packed):
        return True
    if isinstance(obj, dict | list | tuple):
        scalars = _SCALARS   # scalars inline: a request item's fields cost no call
        for v in (obj.values() if isinstance(obj, dict) else obj):
            tv = type(v)
            if tv in scalars:
                continue
            if tv is Packed or _holds_packed(v):
                return True
    return False


def _pack_into(obj: Any, out: list[bytes], p: msgpack.Packer) -> None:
    if isinstance(obj, Packed):
        out.append(obj.data)
    elif isinstance(obj, dict):
        plain: dict = {}
        held: list[tuple[Any, Any]] = []
        scalars = _SCALARS
        for k, v in obj.items():
            if type(v) not in scalars and _holds_packed(v):
                held.append((k, v))
            else:
                plain[k] = v
        out.append(p.pack_map_header(len(obj)))
        if plain:   # one packb for the plain entries, less their map header
            n = len(plain)
            out.append(p.pack(plain)[1 if n < 16 else 3 if n < 65536 else 5:])
        for k, v in held:
            out.append(p.pack(k))
            _pack_into(v, out, p)
    elif isinstance(obj, list | tuple) and _holds_packed(obj):
        out.append(p.pack_array_header(len(obj)))
        for v in obj:
            _pack_into(v, out, p)
    else:
        out.append(p.pack(obj))


def _envelope(t: str, **fields: Any) -> dict:
    return {"v": [PROTOCOL_MAJOR, PROTOCOL_MINOR], "t": t, **fields}


def make_eval_request(run: str, coord: str, worker: str, config: str,
                      items: list[dict]) -> dict:
    """``items``: dicts with eval_id, attempt, seed, genome (wire form), deadline (unix s)."""
    return _envelope("eval_req", run=run, coord=coord, worker=worker, config=config,
                     items=items)


def make_eval_result(run: str, coord: str, worker: str, items: list[dict]) -> dict:
    """``items``: eval_id, attempt, fitness, terms, failed, reason, t_recv, t_start, t_end."""
    return _envelope("eval_res", run=run, coord=coord, worker=worker, items=items)


def make_eval_nack(run: str, coord: str, worker: str, items: list[dict],
                   leaving: bool = False) -> dict:
    """The worker could not evaluate (no config, overloaded...): ``items`` = eval_id, attempt,
    reason. Not a fitness: the coordinator re-issues the evaluation elsewhere. ``leaving``
    (protocol 1.1): the worker is shutting down, send it nothing more (``items`` may then
    be empty)."""
    extra = {"leaving": True} if leaving else {}
    return _envelope("eval_nack", run=run, coord=coord, worker=worker, items=items, **extra)


def make_estop(run: str, robot: str, by: str, reason: str = "") -> dict:
    """Trip (on ``key_robot_estop``) or clear (on ``key_robot_estop_clear``) a robot's
    e-stop; ``by`` names who did it (logged by the robot)."""
    return _envelope("estop", run=run, robot=robot, by=by, reason=reason)


def make_gate(run: str, robot: str, by: str) -> dict:
    """An operator says the robot is in its start pose: the next trial may start."""
    return _envelope("gate", run=run, robot=robot, by=by)


def make_config(h: str, experiment: dict) -> dict:
    return _envelope("config", hash=h, experiment=experiment)


def make_migrants(run: str, coord: str, src_island: int, dst_island: int,
                  migrants: list[dict]) -> dict:
    """``migrants``: dicts with genome (wire form) and fitness."""
    return _envelope("migrants", run=run, coord=coord, src_island=src_island,
                     dst_island=dst_island, migrants=migrants)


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


# ---------------------------------------------------------------- zenoh configuration
ENDPOINT_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws", "unixsock-stream")


def check_endpoint(endpoint: str) -> str:
    """``endpoint`` if it is a Zenoh endpoint we can use (``<protocol>/<host>:<port>``, or
    ``unixsock-stream/<path>``); else ValueError with one line saying how to write it."""
    ep = str(endpoint).strip()
    proto, sep, addr = ep.partition("/")
    if not sep:
        hint = f"tcp/{ep}" if ":" in ep else f"tcp/{ep}:7447"
        raise ValueError(f"endpoint {ep!r} has no protocol: write it as "
                         f"<protocol>/<host>:<port>, e.g. {hint}")
    if proto not in ENDPOINT_PROTOCOLS:
        raise ValueError(f"endpoint {ep!r}: unknown protocol {proto!r} "
                         f"(one of {', '.join(ENDPOINT_PROTOCOLS)})")
    if proto == "unixsock-stream":
        if not addr:
            raise ValueError(f"endpoint {ep!r}: no socket path")
        return ep
    host, colon, port = addr.split("?")[0].split("#")[0].rpartition(":")
    if not colon or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"endpoint {ep!r}: expected {proto}/<host>:<port> with a port in "
                         "0..65535")
    return ep


def check_endpoints(*groups: list[str] | None) -> None:
    """:func:`check_endpoint` on every endpoint of the given lists (None: none)."""
    for group in groups:
        for ep in group or []:
            check_endpoint(ep)


def zenoh_config(*, listen: list[str] | None = None, connect: list[str] | None = None,
                 mode: str = "peer", lease_ms: int | None = None,
                 config_file: str | None = None, extra: dict[str, Any] | None = None):
    """A Zenoh config with sgoce defaults: no multicast scouting, no gossip beyond our
    links, optional explicit listen/connect endpoints, a configurable transport lease.

    ``config_file`` (json5) is loaded first; the arguments are inserted on top. ``extra``
    maps config paths to JSON-serialisable values (e.g. TLS / auth settings).
    """
    import json

    import zenoh

    cfg = zenoh.Config.from_file(config_file) if config_file else zenoh.Config()
    cfg.insert_json5("mode", json.dumps(mode))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("scouting/gossip/enabled", "false")
    # Zenoh's peer default listens on tcp/[::]:0 (all interfaces): never do that silently
    cfg.insert_json5("listen/endpoints", json.dumps(list(listen or [])))
    if connect is not None:
        cfg.insert_json5("connect/endpoints", json.dumps(list(connect)))
        # keep retrying (a coordinator that restarts, a link that comes back)
        cfg.insert_json5("connect/exit_on_failure", "false")
        cfg.insert_json5("connect/retry", '{"period_init_ms": 200, "period_max_ms": 1000, '
                         '"period_increase_factor": 2}')
    if lease_ms is not None:
        cfg.insert_json5("transport/link/tx/lease", str(int(lease_ms)))
        # keep-alives: the lease divided by 4 as Zenoh's default ratio
        cfg.insert_json5("transport/link/tx/keep_alive", "4")
    for k, val in (extra or {}).items():
        cfg.insert_json5(k, json.dumps(val))
    return cfg


if __name__ == "__main__":  # the field table of docs/runtime.md
    print(markdown(FIELD_TABLES), end="")
