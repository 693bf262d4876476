"""Message encoding: msgpack with pre-packed genomes spliced in, content hashes, envelopes."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Any

import msgpack

from .base import PROTOCOL_MAJOR, PROTOCOL_MINOR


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
        from ..core.experiment import experiment_hash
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
