"""``sgoce worker --connect ENDPOINT [--slots K] [--run RUN]``: a stateless evaluation worker."""

from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import sys

from ..clihelp import parser


def build_parser() -> argparse.ArgumentParser:
    p = parser("sgoce worker", __doc__)
    p.add_argument("--connect", action="append", default=[],
                   help="Zenoh endpoint of a coordinator or router (repeatable), "
                        "e.g. tcp/127.0.0.1:7447 or tls/host:7447")
    p.add_argument("--listen", action="append", default=None,
                   help="also listen on this endpoint (default: none)")
    p.add_argument("--slots", type=int, default=1, help="evaluations run concurrently")
    p.add_argument("--run", default=None, help="serve only this run (key prefix "
                   "sgoce/<run>); default: every run whose coordinator it sees")
    p.add_argument("--id", dest="wid", default=None,
                   help="worker label (default w-<host>-<pid>); the worker's address adds "
                        "'.' and 8 hex digits of its session, so each process is its own worker")
    p.add_argument("--kind", default="sim", help="worker kind announced in liveliness")
    p.add_argument("--pool", choices=["auto", "inline", "thread", "process"], default="auto",
                   help="how slots run evaluations (auto: processes for CPU-bound kinds)")
    p.add_argument("--lease-ms", type=int, default=None,
                   help="Zenoh transport lease (a hung peer is detected after it)")
    p.add_argument("--zenoh-config", default=None,
                   help="json5 Zenoh config file (auth, TLS...) applied before the flags")
    p.add_argument("--zenoh-set", action="append", default=[], metavar="PATH=JSON",
                   help="extra Zenoh config value, e.g. transport/auth/usrpwd/user='\"w\"'")
    p.add_argument("--parent-pid", type=int, default=None,
                   help="exit when this parent process is gone (embedded mode)")
    p.add_argument("--drain-s", type=float, default=10.0,
                   help="on SIGTERM/SIGINT: seconds running evaluations may take to finish "
                        "(queued ones are handed back at once; a second signal exits now)")
    p.add_argument("--coalesce-ms", type=float, default=2.0,
                   help="results finishing within this many ms of each other go in one "
                        "message (0 = each at once)")
    p.add_argument("--log-level", default="INFO")
    return p


def zenoh_extra(pairs: list[str]) -> dict:
    """``--zenoh-set PATH=JSON`` values as a dict; ValueError (one line) if malformed."""
    extra = {}
    for kv in pairs:
        k, eq, v = kv.partition("=")
        if not eq:
            raise ValueError(f"--zenoh-set {kv!r}: expected PATH=JSON")
        try:
            extra[k] = json.loads(v)
        except ValueError:
            raise ValueError(f"--zenoh-set {kv!r}: the value is not JSON "
                             "(strings need quotes: PATH='\"text\"')") from None
    return extra


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), stream=sys.stderr,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    from .. import protocol as P
    from .node import Worker

    try:
        P.check_endpoints(args.connect, args.listen)
        extra = zenoh_extra(args.zenoh_set)
    except ValueError as exc:
        print(f"sgoce worker: {exc}", file=sys.stderr)
        return 2
    try:
        w = Worker(run=args.run, connect=args.connect or None, listen=args.listen,
                   slots=args.slots, wid=args.wid, kind=args.kind, pool=args.pool,
                   lease_ms=args.lease_ms, zenoh_config_file=args.zenoh_config,
                   zenoh_extra=extra, parent_pid=args.parent_pid, drain_s=args.drain_s,
                   coalesce_s=args.coalesce_ms / 1000.0)
    except ValueError as exc:
        print(f"sgoce worker: {exc}", file=sys.stderr)
        return 2

    def stop(signum, frame):  # noqa: ARG001
        w.stop()  # the first signal leaves gracefully, a second one at once

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    rc = w.serve()
    # Everything is sent and the session is closed. An evaluation still running after the
    # drain (a hung evaluator) must not hold the process at interpreter exit, which joins
    # executor threads: leave now.
    logging.shutdown()
    sys.stderr.flush()
    os._exit(rc)


if __name__ == "__main__":
    sys.exit(main())
