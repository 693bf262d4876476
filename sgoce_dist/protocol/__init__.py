"""The sgoce wire protocol: message types, key expressions, versions, limits, validation.

Every side (coordinator, worker, robot endpoint) imports this one package. It has no
dependency on Zenoh at import time (``zenoh_config`` imports it lazily) and none on
``sim``. Its parts: :mod:`.base` (versions, limits, rejections), :mod:`.keys` (key
expressions), :mod:`.encoding` (msgpack, hashes, message constructors), :mod:`.messages`
(fields, checks, :func:`decode`), :mod:`.transport` (Zenoh configuration).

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

from .base import (
    MAX_ANY_BYTES,
    MAX_CONFIG_BYTES,
    MAX_GENOME_DEPTH,
    MAX_INFO,
    MAX_ITEMS,
    MAX_MIGRANTS_BYTES,
    MAX_REQUEST_BYTES,
    MAX_RESULT_BYTES,
    MAX_TERMS,
    MAX_TRACE_BYTES,
    MSG_LIMITS,
    PROTOCOL_MAJOR,
    PROTOCOL_MINOR,
    VERSION,
    Rejection,
    RejectionCounter,
)
from .encoding import (
    Packed,
    canonical_packb,
    config_hash,
    make_config,
    make_estop,
    make_eval_nack,
    make_eval_request,
    make_eval_result,
    make_gate,
    make_migrants,
    pack,
)
from .keys import (
    WorkerToken,
    check_id,
    key_alive_coordinator,
    key_alive_worker,
    key_alive_workers,
    key_config,
    key_config_all,
    key_migrants,
    key_results,
    key_robot_estop,
    key_robot_estop_clear,
    key_robot_gate,
    key_worker_eval,
    parse_worker_token,
)
from .messages import (
    ATTEMPT,
    EVAL_ID,
    FIELD_TABLES,
    GENOME,
    MESSAGES,
    MIGRANT,
    NACK_ITEM,
    REQUEST_ITEM,
    RESULT_ITEM,
    check_result_item,
    decode,
)
from .transport import ENDPOINT_PROTOCOLS, check_endpoint, check_endpoints, zenoh_config

__all__ = [
    "ATTEMPT", "ENDPOINT_PROTOCOLS", "EVAL_ID", "FIELD_TABLES", "GENOME", "MAX_ANY_BYTES",
    "MAX_CONFIG_BYTES", "MAX_GENOME_DEPTH", "MAX_INFO", "MAX_ITEMS", "MAX_MIGRANTS_BYTES",
    "MAX_REQUEST_BYTES", "MAX_RESULT_BYTES", "MAX_TERMS", "MAX_TRACE_BYTES", "MESSAGES",
    "MIGRANT", "MSG_LIMITS", "NACK_ITEM", "PROTOCOL_MAJOR", "PROTOCOL_MINOR", "REQUEST_ITEM",
    "RESULT_ITEM", "VERSION", "Packed", "Rejection", "RejectionCounter", "WorkerToken",
    "canonical_packb", "check_endpoint", "check_endpoints",
    "check_id", "check_result_item", "config_hash", "decode", "key_alive_coordinator",
    "key_alive_worker", "key_alive_workers", "key_config", "key_config_all", "key_migrants",
    "key_results", "key_robot_estop", "key_robot_estop_clear", "key_robot_gate",
    "key_worker_eval", "make_config", "make_estop", "make_eval_nack", "make_eval_request",
    "make_eval_result", "make_gate", "make_migrants", "pack", "parse_worker_token",
    "zenoh_config",
]
