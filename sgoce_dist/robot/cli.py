"""``sgoce robot``: the SECT robot endpoint, and the operator's commands for it.

    sgoce robot --driver sim-sect --connect tcp/HOST:7447 --run RUN
    sgoce robot --driver serial --port /dev/ttyUSB0 --baud 230400 --calibration robot.toml \\
        --realtime-priority 50 --connect tcp/HOST:7447 --run RUN
    sgoce robot estop ROBOT_ID --connect tcp/HOST:7447 --run RUN --reason "leg caught"
    sgoce robot clear ROBOT_ID ...      # an operator clears a latched e-stop
    sgoce robot ready ROBOT_ID ...      # an operator confirms the start pose (--gate bus)

Signals: SIGINT/SIGTERM stop the endpoint (safe pose first), SIGUSR1 trips the e-stop.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys

from ..clihelp import parser

ACTIONS = ("estop", "clear", "ready")


def _bus_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--connect", action="append", default=[],
                   help="Zenoh endpoint of a router or coordinator (repeatable)")
    p.add_argument("--listen", action="append", default=None,
                   help="also listen on this endpoint (default: none)")
    p.add_argument("--run", default="default", help="run namespace (key prefix sgoce/<run>)")
    p.add_argument("--zenoh-config", default=None,
                   help="json5 Zenoh config file (credentials, TLS) applied before the flags")
    p.add_argument("--zenoh-set", action="append", default=[], metavar="PATH=JSON",
                   help="extra Zenoh config value")
    p.add_argument("--log-level", default="INFO")


def serve_parser() -> argparse.ArgumentParser:
    p = parser("sgoce robot", __doc__)
    p.add_argument("--driver", choices=["sim-sect", "serial"], default="sim-sect",
                   help="sim-sect: the MuJoCo SECT-like model with the robot's perturbations; "
                        "serial: an SSC-32 style servo controller (default: %(default)s)")
    p.add_argument("--port", default=None, help="serial port of the servo controller")
    p.add_argument("--baud", type=int, default=115200,
                   help="serial speed (default: %(default)s; a 10 ms period needs 230400)")
    p.add_argument("--calibration", default=None,
                   help="calibration TOML (servo channels, centres, limits; docs/robot.md)")
    p.add_argument("--world", choices=["robot", "training"], default="robot",
                   help="sim-sect only: the perturbed robot world or the clean training one")
    p.add_argument("--lockstep", action="store_true",
                   help="sim-sect only: no wall clock (one control period of physics per "
                        "command, as fast as the CPU goes, deterministic): quick checks")
    p.add_argument("--gate", choices=["auto", "console", "bus"], default=None,
                   help="how each trial's start pose is confirmed (default: auto for sim-sect, "
                        "console for serial)")
    p.add_argument("--position", choices=["ground-truth", "operator"], default=None,
                   help="distance source (default: ground-truth for sim-sect, operator for "
                        "serial)")
    p.add_argument("--id", dest="wid", default=None,
                   help="robot label (default robot-<host>; the address adds its session id)")
    p.add_argument("--lease-ms", type=int, default=None, help="Zenoh transport lease")
    p.add_argument("--realtime-priority", type=int, default=0, metavar="N",
                   help="run the endpoint under SCHED_FIFO at priority N (1-99; needs "
                        "CAP_SYS_NICE) so a busy host does not delay its ticks (default: off)")
    _bus_args(p)
    return p


def action_parser() -> argparse.ArgumentParser:
    p = parser("sgoce robot ACTION", "operator commands: estop, clear, ready")
    p.add_argument("action", choices=ACTIONS)
    p.add_argument("robot", help="the robot's address (its log's 'ready' line)")
    p.add_argument("--by", default=os.environ.get("USER", "operator"),
                   help="who (logged by the robot)")
    p.add_argument("--reason", default="", help="why (estop)")
    _bus_args(p)
    return p


def _zenoh(args: argparse.Namespace) -> dict:
    from .. import protocol as P
    from ..worker.cli import zenoh_extra

    P.check_endpoints(args.connect, args.listen)
    return zenoh_extra(args.zenoh_set)


def _act(args: argparse.Namespace) -> int:
    import zenoh

    from .. import protocol as P

    extra = _zenoh(args)
    P.check_id(args.robot, "robot id")
    mode = "client" if args.connect and not args.listen else "peer"
    cfg = P.zenoh_config(listen=args.listen, connect=args.connect or None, mode=mode,
                         config_file=args.zenoh_config, extra=extra)
    if args.action == "ready":
        key, msg = P.key_robot_gate(args.run, args.robot), P.make_gate(args.run, args.robot,
                                                                      args.by)
    else:
        key = (P.key_robot_estop if args.action == "estop" else P.key_robot_estop_clear)(
            args.run, args.robot)
        msg = P.make_estop(args.run, args.robot, args.by, args.reason)
    with zenoh.open(cfg) as s:
        robots = [str(r.ok.key_expr) for r in s.liveliness().get(
            P.key_alive_workers(args.run), timeout=3.0) if r.ok is not None]
        if not any(f"/{args.robot}/robot/" in k for k in robots):
            print(f"sgoce robot: no robot {args.robot!r} in run {args.run!r} (robots seen: "
                  f"{[k.split('/')[4] for k in robots if '/robot/' in k] or 'none'})",
                  file=sys.stderr)
            return 1
        s.put(key, P.pack(msg), congestion_control=zenoh.CongestionControl.BLOCK)
    print(f"sent {args.action} to robot {args.robot} (run {args.run})")
    return 0


def _driver(args: argparse.Namespace):
    from .calibration import Calibration

    cal = Calibration.load(args.calibration) if args.calibration else Calibration()
    if args.driver == "serial":
        if not args.port:
            raise ValueError("--driver serial needs --port (e.g. /dev/ttyUSB0)")
        from .driver import SerialDriver

        return SerialDriver(args.port, cal, baud=args.baud)
    from .simsect import ROBOT, TRAINING, SimSectDriver

    return SimSectDriver(cal, world=ROBOT if args.world == "robot" else TRAINING,
                         realtime=not args.lockstep)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    acting = bool(argv) and argv[0] in ACTIONS
    args = (action_parser() if acting else serve_parser()).parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), stream=sys.stderr,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    from .calibration import CalibrationError
    from .driver import DriverError

    try:
        if acting:
            return _act(args)
        extra = _zenoh(args)
        driver = _driver(args)
        from .endpoint import RobotEndpoint
        from .position import OperatorEntry

        serial_ = args.driver == "serial"
        gate = args.gate or ("console" if serial_ else "auto")
        position = args.position or ("operator" if serial_ else "ground-truth")
        source = OperatorEntry() if position == "operator" else None
        if position == "ground-truth" and serial_:
            raise ValueError("a real robot has no ground truth: use --position operator")
        if args.lockstep and serial_:
            raise ValueError("--lockstep is for sim-sect only: a real robot keeps the clock")
        ep = RobotEndpoint(driver, gate=gate, source=source, realtime=not args.lockstep,
                           run=args.run,
                           connect=args.connect or None, listen=args.listen, wid=args.wid,
                           lease_ms=args.lease_ms, zenoh_config_file=args.zenoh_config,
                           zenoh_extra=extra)
        if args.realtime_priority:
            from .endpoint import realtime_priority

            logging.getLogger("sgoce.robot").info(realtime_priority(args.realtime_priority))
        try:
            driver.open()  # after every argument is checked
        except DriverError:
            ep.close()
            raise
    except (ValueError, CalibrationError, DriverError) as exc:
        print(f"sgoce robot: {exc}", file=sys.stderr)
        return 2

    signal.signal(signal.SIGTERM, lambda *_: ep.stop())
    signal.signal(signal.SIGINT, lambda *_: ep.stop())
    signal.signal(signal.SIGUSR1, lambda *_: ep.estop.trip("SIGUSR1 (local)"))
    try:
        rc = ep.serve()
    finally:
        ep.close()
    logging.shutdown()
    sys.stderr.flush()
    os._exit(rc)


if __name__ == "__main__":
    sys.exit(main())
