"""Zenoh endpoints and session configuration with sgoce's defaults (Zenoh imported lazily)."""

from __future__ import annotations

from typing import Any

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
