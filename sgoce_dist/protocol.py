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
import re
import threading
from collections import Counter
from dataclasses import dataclass
from typing import Any

import msgpack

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
MAX_STR = 4096              # reason strings etc.
MAX_GENOME_DEPTH = 16       # nesting depth of a genome wire form
MAX_INT = 2**63 - 1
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

_ID_RE = re.compile(r"^[A-Za-z0-9_.\-]{1,64}$")
_HASH_RE = re.compile(r"^[0-9a-f]{16,128}$")


# ---------------------------------------------------------------- key expressions
def check_id(name: str, what: str = "id") -> str:
    """Validate a run / worker / coordinator id (it becomes a key-expression chunk)."""
    if not isinstance(name, str) or not _ID_RE.match(name):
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


def pack(msg: dict) -> bytes:
    return msgpack.packb(msg, use_bin_type=True)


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
class _Bad(Exception):
    def __init__(self, reason: str, detail: str):
        super().__init__(detail)
        self.reason = reason
        self.detail = detail


def _need(d: dict, k: str, types: type | tuple, where: str) -> Any:
    if k not in d:
        raise _Bad("missing_field", f"{where}: missing field {k!r}")
    v = d[k]
    if isinstance(v, bool) and bool not in (types if isinstance(types, tuple) else (types,)):
        raise _Bad("wrong_type", f"{where}.{k}: expected {types}, got bool")
    if not isinstance(v, types):
        raise _Bad("wrong_type", f"{where}.{k}: expected {types}, got {type(v).__name__}")
    return v


def _int(d: dict, k: str, where: str, lo: int = 0, hi: int = MAX_INT) -> int:
    v = _need(d, k, int, where)
    if not lo <= v <= hi:
        raise _Bad("out_of_range", f"{where}.{k}={v} outside [{lo}, {hi}]")
    return v


def _float(d: dict, k: str, where: str, allow_neg_inf: bool = False) -> float:
    v = _need(d, k, (int, float), where)
    v = float(v)
    if not math.isfinite(v) and not (allow_neg_inf and v == -math.inf):
        raise _Bad("non_finite", f"{where}.{k}={v} is not finite")
    return v


def _str(d: dict, k: str, where: str, maxlen: int = MAX_STR) -> str:
    v = _need(d, k, str, where)
    if len(v) > maxlen:
        raise _Bad("too_long", f"{where}.{k}: string of {len(v)} chars > {maxlen}")
    return v


def _ident(d: dict, k: str, where: str) -> str:
    v = _need(d, k, str, where)
    if not _ID_RE.match(v):
        raise _Bad("bad_id", f"{where}.{k}={v[:80]!r} is not a valid id")
    return v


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


def _items(msg: dict, where: str) -> list:
    items = _need(msg, "items", list, where)
    if not items:
        raise _Bad("empty", f"{where}: no items")
    if len(items) > MAX_ITEMS:
        raise _Bad("too_many", f"{where}: {len(items)} items > {MAX_ITEMS}")
    for i, it in enumerate(items):
        if not isinstance(it, dict):
            raise _Bad("wrong_type", f"{where}.items[{i}] is not a map")
    return items


def _check_req(msg: dict) -> None:
    w = "eval_req"
    for k in ("run", "coord", "worker"):
        _ident(msg, k, w)
    h = _need(msg, "config", str, w)
    if not _HASH_RE.match(h):
        raise _Bad("bad_id", f"{w}.config is not a hex hash")
    for i, it in enumerate(_items(msg, w)):
        wi = f"{w}.items[{i}]"
        _int(it, "eval_id", wi)
        _int(it, "attempt", wi, 1, 1000)
        _int(it, "seed", wi, 0, 2**64 - 1)
        _float(it, "deadline", wi)
        g = _need(it, "genome", (dict, list), wi)
        if not _depth_ok(g, 0):
            raise _Bad("bad_genome", f"{wi}.genome nested too deep or has odd types")


def _check_res(msg: dict) -> None:
    # items are validated one by one by the receiver (check_result_item), so that one bad
    # item neither poisons the others nor hides which evaluation it claimed to be
    w = "eval_res"
    for k in ("run", "coord", "worker"):
        _ident(msg, k, w)
    _items(msg, w)


def check_result_item(it: dict) -> Rejection | None:
    """Validate one item of an ``eval_res`` message; None if it is valid."""
    wi = "eval_res.item"
    try:
        _int(it, "eval_id", wi)
        _int(it, "attempt", wi, 1, 1000)
        failed = _need(it, "failed", bool, wi)
        _float(it, "fitness", wi, allow_neg_inf=failed)
        terms = _need(it, "terms", dict, wi)
        if len(terms) > MAX_TERMS:
            raise _Bad("too_many", f"{wi}.terms: {len(terms)} > {MAX_TERMS}")
        for name in terms:
            if not isinstance(name, str) or len(name) > 128:
                raise _Bad("wrong_type", f"{wi}.terms has a bad name")
            _float(terms, name, f"{wi}.terms", allow_neg_inf=failed)
        _str(it, "reason", wi)
        for k in ("t_recv", "t_start", "t_end"):
            _float(it, k, wi)
        if "trace" in it:
            _check_trace(it["trace"], f"{wi}.trace")
        if "info" in it:
            _check_info(it["info"], f"{wi}.info")
    except _Bad as e:
        return Rejection(e.reason, e.detail)
    except Exception as e:
        return Rejection("invalid", f"{type(e).__name__}: {e}"[:300])
    return None


def _check_trace(tr: Any, where: str) -> None:
    """A flat map of named scalars, strings, byte strings and lists of strings."""
    if not isinstance(tr, dict) or len(tr) > MAX_TERMS:
        raise _Bad("wrong_type", f"{where}: not a map of at most {MAX_TERMS} fields")
    size = 0
    for k, v in tr.items():
        if not isinstance(k, str) or len(k) > 64:
            raise _Bad("wrong_type", f"{where} has a bad field name")
        if isinstance(v, bytes | str):
            size += len(v)
        elif isinstance(v, list):
            if len(v) > 64 or not all(isinstance(x, str) and len(x) <= 64 for x in v):
                raise _Bad("wrong_type", f"{where}.{k}: a list of at most 64 short strings")
        elif isinstance(v, float) and not math.isfinite(v):
            raise _Bad("non_finite", f"{where}.{k} is not finite")
        elif not isinstance(v, int | float | bool):
            raise _Bad("wrong_type", f"{where}.{k}: unsupported {type(v).__name__}")
    if size > MAX_TRACE_BYTES:
        raise _Bad("oversized", f"{where}: {size} bytes > {MAX_TRACE_BYTES}")


def _check_info(info: Any, where: str) -> None:
    if not isinstance(info, dict) or len(info) > MAX_INFO:
        raise _Bad("wrong_type", f"{where}: not a map of at most {MAX_INFO} entries")
    for k, v in info.items():
        if not isinstance(k, str) or len(k) > 64:
            raise _Bad("wrong_type", f"{where} has a bad key")
        if isinstance(v, str):
            if len(v) > 256:
                raise _Bad("too_long", f"{where}.{k}: longer than 256 characters")
        elif isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise _Bad("wrong_type", f"{where}.{k}: a short string or a finite number")


def _check_estop(msg: dict) -> None:
    for k in ("run", "robot"):
        _ident(msg, k, msg["t"])
    _str(msg, "by", msg["t"], 128)
    if msg["t"] == "estop":
        _str(msg, "reason", "estop", 512)


def _check_nack(msg: dict) -> None:
    w = "eval_nack"
    for k in ("run", "coord", "worker"):
        _ident(msg, k, w)
    if msg.get("leaving") is True and msg.get("items") == []:
        return  # "I am leaving", with nothing to hand back
    for i, it in enumerate(_items(msg, w)):
        wi = f"{w}.items[{i}]"
        _int(it, "eval_id", wi)
        _int(it, "attempt", wi, 1, 1000)
        _str(it, "reason", wi)
    if "leaving" in msg and not isinstance(msg["leaving"], bool):
        raise _Bad("wrong_type", f"{w}.leaving is not a bool")


def _check_config(msg: dict) -> None:
    h = _need(msg, "hash", str, "config")
    exp = _need(msg, "experiment", dict, "config")
    if config_hash(exp) != h:
        raise _Bad("hash_mismatch", "config: content does not match its hash")


def _check_migrants(msg: dict) -> None:
    w = "migrants"
    _ident(msg, "run", w)
    _ident(msg, "coord", w)
    _int(msg, "src_island", w, 0, 1_000_000)
    _int(msg, "dst_island", w, 0, 1_000_000)
    ms = _need(msg, "migrants", list, w)
    if len(ms) > MAX_ITEMS:
        raise _Bad("too_many", f"{w}: {len(ms)} migrants")
    for i, m in enumerate(ms):
        if not isinstance(m, dict):
            raise _Bad("wrong_type", f"{w}.migrants[{i}] is not a map")
        _float(m, "fitness", f"{w}.migrants[{i}]", allow_neg_inf=True)
        g = _need(m, "genome", (dict, list), f"{w}.migrants[{i}]")
        if not _depth_ok(g, 0):
            raise _Bad("bad_genome", f"{w}.migrants[{i}].genome nested too deep")


_CHECKERS = {
    "eval_req": _check_req,
    "eval_res": _check_res,
    "eval_nack": _check_nack,
    "config": _check_config,
    "migrants": _check_migrants,
    "estop": _check_estop,
    "gate": _check_estop,
}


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
            raise _Bad("malformed", f"message is a {type(msg).__name__}, not a map")
        v = msg.get("v")
        if (not isinstance(v, list) or len(v) != 2
                or not all(isinstance(x, int) and not isinstance(x, bool) for x in v)):
            raise _Bad("malformed", "message has no protocol version 'v': [major, minor]")
        if v[0] != PROTOCOL_MAJOR:
            raise _Bad("version", f"peer speaks protocol {v[0]}.{v[1]}, we speak "
                       f"{PROTOCOL_MAJOR}.{PROTOCOL_MINOR}: message refused")
        t = msg.get("t")
        if t not in expected:
            raise _Bad("wrong_type", f"message type {str(t)[:40]!r} not expected here "
                       f"(expected {'/'.join(expected)})")
        _CHECKERS[t](msg)
        if run is not None and "run" in msg and msg["run"] != run:
            raise _Bad("wrong_run", f"message for run {msg['run']!r}, this is run {run!r}")
        return msg
    except _Bad as e:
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
