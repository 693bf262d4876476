"""``sgoce router --listen tcp/0.0.0.0:7447 [--zenoh-config FILE]``: a Zenoh router.

For runs across machines: the coordinator (``sgoce evolve ... --connect tcp/ROUTER:7447``)
and the workers (``sgoce worker --connect tcp/ROUTER:7447 --run RUN``) each connect to the
router, which routes between them, so no machine needs to reach any other but the router.
It is Zenoh's own router (the router mode of the library the rest already uses), with
sgoce's defaults: no multicast scouting, explicit listen endpoints only. Authentication,
TLS and access control come from ``--zenoh-config`` (``deploy/zenoh/``,
``docs/security.md``). SIGINT or SIGTERM stops it.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading

from .clihelp import parser

log = logging.getLogger("sgoce.router")


def build_parser() -> argparse.ArgumentParser:
    p = parser("sgoce router", __doc__, first_line=True)
    p.add_argument("--listen", action="append", default=None,
                   help="endpoint to listen on (repeatable; default tcp/0.0.0.0:7447)")
    p.add_argument("--connect", action="append", default=None,
                   help="other routers to connect to (repeatable)")
    p.add_argument("--zenoh-config", default=None,
                   help="json5 Zenoh config (auth, TLS, ACL) applied before the flags")
    p.add_argument("--log-level", default="INFO")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), stream=sys.stderr,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    from . import protocol as P

    listen = args.listen or ["tcp/0.0.0.0:7447"]
    try:
        P.check_endpoints(listen, args.connect)
    except ValueError as exc:
        print(f"sgoce router: {exc}", file=sys.stderr)
        return 2
    import zenoh

    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    cfg = P.zenoh_config(listen=listen, connect=args.connect, mode="router",
                         config_file=args.zenoh_config)
    try:
        session = zenoh.open(cfg)
    except zenoh.ZError as exc:
        print(f"sgoce router: cannot start: {str(exc).split(' at ')[0]}", file=sys.stderr)
        return 1
    with session:
        log.info("router %s listening on %s; connect coordinators and workers with "
                 "--connect %s", str(session.info.zid())[:8], ", ".join(listen),
                 listen[0].replace("0.0.0.0", "<this-host>"))
        stop.wait()
    log.info("router stopped")
    return 0


if __name__ == "__main__":
    sys.exit(main())
