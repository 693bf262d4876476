"""Key expressions of every topic and the worker liveliness token (see the package doc)."""

from __future__ import annotations

from dataclasses import dataclass

from ..schema import ID_RE
from .base import PROTOCOL_MAJOR, PROTOCOL_MINOR, VERSION, Rejection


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
