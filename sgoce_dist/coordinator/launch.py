"""Starting a run on this machine: local workers, the coordinator, its log and outputs.

Shared by ``sgoce evolve``, ``sgoce resume`` and pipelines: the runtime flags
(:func:`add_runtime_args`), the coordinator's start line and progress line, and
:func:`launch`, which holds the run folder (one coordinator writes into it at a time),
spawns the workers before any Zenoh session opens, serves the run and stops the workers
on every way out.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any

from .. import protocol as P
from .checks import frozen_modules
from .folder_lock import FolderBusy, FolderLock
from .local import endpoint_free, free_port, spawn_workers, stop_workers
from .outputs import write_champion, write_summary
from .settings import DEFAULTS as RT
from .settings import RuntimeConfig

log = logging.getLogger("sgoce.evolve")


def join_line(run: str, cid: str, listen: list[str], n_local: int,
              connect: list[str] | None = None) -> str:
    """What the coordinator says at start: where it listens, its run, how to join it."""
    if not listen:  # a client of a router: everything goes through it
        return (f"coordinator {cid} of run {run} connected to {', '.join(connect or [])} "
                f"(a client of that router, listening nowhere); join with: sgoce worker "
                f"--connect {(connect or ['ROUTER'])[0]} --run {run}")
    ep = listen[0]
    proto, _, addr = ep.partition("/")
    host, _, port = addr.rpartition(":")
    remote = ep if host not in ("0.0.0.0", "[::]") else f"{proto}/<this-host>:{port}"
    where = ("loopback only: add --listen tcp/0.0.0.0:PORT for other machines"
             if host in ("127.0.0.1", "localhost", "[::1]") else "")
    return (f"coordinator {cid} of run {run} listening on {', '.join(listen)}"
            f" ({n_local} local worker{'s' if n_local != 1 else ''}"
            + (f"; {where}" if where else "") + f"); join with: sgoce worker --connect "
            f"{remote} --run {run}")


def add_runtime_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--workers", type=int, default=None,
                   help="local worker processes (default: one per core; 0: none)")
    p.add_argument("--slots", type=int, default=1, help="slots per local worker")
    p.add_argument("--listen", action="append", default=None,
                   help="Zenoh endpoint to listen on (default tcp/127.0.0.1:<free port>)")
    p.add_argument("--connect", action="append", default=None,
                   help="Zenoh endpoint to connect to (router, other coordinators)")
    p.add_argument("--run", default=None, help="run namespace (default from experiment name)")
    p.add_argument("--id", dest="cid", default="c0", help="coordinator id")
    p.add_argument("--deadline", type=float, default=RT.deadline_s,
                   help="seconds before an attempt is re-issued")
    p.add_argument("--max-attempts", type=int, default=RT.max_attempts,
                   help="attempts per evaluation before it is recorded as failed")
    p.add_argument("--depth", type=int, default=RT.depth,
                   help="evaluations in flight per slot (a worker evaluates a request's "
                        "items as one batch: deeper = bigger simulator batches)")
    p.add_argument("--min-workers", type=int, default=RT.min_workers,
                   help="wait for that many workers before dispatching the first evaluation")
    p.add_argument("--batch", type=int, default=RT.batch_max,
                   help="max evaluations per request message")
    p.add_argument("--topup", type=float, default=RT.topup,
                   help="top a busy worker up once this share of its credits is free "
                        "(0 = at every freed credit)")
    p.add_argument("--lease-ms", type=int, default=RT.lease_ms,
                   help="Zenoh transport lease (hung peers are detected after it)")
    p.add_argument("--zenoh-config", default=None, help="json5 Zenoh config (auth, TLS, ACL)")
    p.add_argument("--worker-zenoh-config", default=None,
                   help="json5 Zenoh config for the local workers")
    p.add_argument("--snapshot-s", type=float, default=RT.snapshot_s,
                   help="population snapshot period")
    p.add_argument("--snapshot-every", type=int, default=RT.snapshot_every,
                   help="results between two snapshots at most (a resume replays at most "
                        "this many)")
    p.add_argument("--flush-s", type=float, default=RT.flush_s,
                   help="log flush period: at most this much of the log is lost to a crash")
    p.add_argument("--island-base", type=int, default=0,
                   help="global number of this coordinator's first island (multi-coordinator)")
    p.add_argument("--migrate-to", type=int, default=None,
                   help="global island that receives this coordinator's emigrants")
    p.add_argument("--migrate-every", type=int, default=0,
                   help="offspring events between two emigrations to --migrate-to")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.add_argument("--no-figures", action="store_true",
                   help="skip the champion's figures (sgoce export after the run)")
    p.add_argument("--rerun", default=None, metavar="SPEC",
                   help="live Rerun view: save:PATH.rrd | grpc[:URL] | serve[:ADDR] (serve "
                        "binds 127.0.0.1 unless ADDR says otherwise); see docs/monitoring.md")
    p.add_argument("--log-level", default="WARNING")


_FLAGS = {"deadline": "--deadline", "max_attempts": "--max-attempts", "depth": "--depth",
          "batch_max": "--batch", "topup": "--topup", "min_workers": "--min-workers",
          "lease_ms": "--lease-ms",
          "snapshot_s": "--snapshot-s", "snapshot_every": "--snapshot-every",
          "flush_s": "--flush-s"}


def runtime_config(args: argparse.Namespace) -> RuntimeConfig:
    """The :class:`RuntimeConfig` of :func:`add_runtime_args`' flags (a ValueError names
    the bad flag)."""
    try:
        return RuntimeConfig(deadline_s=args.deadline, max_attempts=args.max_attempts,
                             depth=args.depth, batch_max=args.batch, topup=args.topup,
                             min_workers=args.min_workers, lease_ms=args.lease_ms,
                             snapshot_s=args.snapshot_s,
                             snapshot_every=args.snapshot_every, flush_s=args.flush_s)
    except ValueError as exc:
        field, _, rest = str(exc).partition(" ")
        raise ValueError(f"{_FLAGS.get(field, field)} {rest}") from None


def progress_printer(stream: Any = sys.stderr):
    """The coordinator's progress line (:class:`sgoce_dist.progress.ProgressLine`)."""
    from ..progress import ProgressLine

    bar: list[ProgressLine] = []

    def show(d: dict) -> None:
        if not bar:
            bar.append(ProgressLine(d["evaluations_planned"], "sgoce", stream))
        final = d["integrated"] >= d["evaluations_planned"]
        bar[0].update(d["integrated"], d["best"],
                      f"workers {d['workers']} in flight {d['in_flight']} failed "
                      f"{d['failures']} rejected {d['rejected']} reissued {d['reissued']}",
                      final=final)
    return show


def _terminate(signum: int, frame: Any) -> None:  # noqa: ARG001
    raise KeyboardInterrupt


def launch(args: argparse.Namespace, experiment: dict, *, seed: int, budget: int, mode: str,
           window: int, out: Path, run: str, replay: Any = None, snapshot: Any = None,
           header_extra: dict | None = None, log_name: str = "run.mcap") -> int:
    """Start local workers + coordinator; shared by ``evolve``, ``resume`` and pipelines."""
    # A process started in the background by a non-interactive shell inherits SIGINT
    # ignored, and Python then never raises KeyboardInterrupt: restore it, so Ctrl-C (or
    # kill -INT) always stops the run cleanly with a resumable log.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _terminate)  # batch schedulers' stop: as Ctrl-C
    logging.basicConfig(level=args.log_level.upper(), stream=sys.stderr,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    if args.listen is None and args.connect and args.workers == 0:
        listen = []  # only a router to reach: a Zenoh client of it (it routes for us)
    else:
        listen = args.listen or [f"tcp/127.0.0.1:{free_port()}"]
    try:
        runtime = runtime_config(args)
        P.check_endpoints(listen, args.connect)
    except ValueError as exc:
        print(f"sgoce evolve: {exc}", file=sys.stderr)
        return 2
    busy = [ep for ep in listen if not endpoint_free(ep)]
    if busy:
        print(f"sgoce evolve: cannot listen on {busy[0]}: the address is in use (another "
              "run?); choose another --listen port", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    try:
        lock = FolderLock(out)  # one coordinator writes into a run folder at a time
    except FolderBusy as exc:
        print(f"sgoce: {exc}", file=sys.stderr)
        return 2
    with lock:
        return _serve(args, experiment, listen=listen, runtime=runtime, seed=seed,
                      budget=budget, mode=mode, window=window, out=out, run=run,
                      replay=replay, snapshot=snapshot, header_extra=header_extra,
                      log_name=log_name)


def _serve(args: argparse.Namespace, experiment: dict, *, listen: list[str],
           runtime: RuntimeConfig, seed: int, budget: int, mode: str, window: int,
           out: Path, run: str, replay: Any, snapshot: Any, header_extra: dict | None,
           log_name: str) -> int:
    """The run itself, in a folder this process holds: workers, coordinator, outputs."""
    from .evolver import make_evolver
    from .log import RunLog
    from .node import Coordinator

    n_workers = (os.cpu_count() or 1) if args.workers is None else args.workers
    evolver, result_cls = make_evolver(experiment, seed=seed, budget=budget, mode=mode,
                                       window=window)
    frozen = frozen_modules(experiment)
    if frozen:  # what the evolved module is built on, by content (the header has the text)
        header_extra = {**(header_extra or {}), "frozen": frozen}
    log_path = out / log_name
    # a resumed run copies the old log first: under a temporary name until that is done
    partial = log_path.with_name(log_path.name + ".partial") if replay is not None else None
    runlog: Any = RunLog(partial or log_path, flush_s=runtime.flush_s, final_path=log_path)
    progress = None if args.quiet else progress_printer()
    monitor = None
    if getattr(args, "rerun", None) and args.rerun != "off":
        # the monitor sees every log record (docs/monitoring.md); never imports the sim
        from .monitor import Monitor

        monitor = Monitor(args.rerun)
        monitor.prestart(experiment)  # its re-simulation child, before Zenoh opens
        runlog = monitor.wrap(runlog)
        progress = monitor.chain_progress(progress)
    coord = Coordinator(
        experiment, evolver, run=run, cid=args.cid, seed=seed, budget=budget, mode=mode,
        window=window, runlog=runlog, listen=listen, connect=args.connect,
        runtime=runtime, zenoh_config_file=args.zenoh_config, progress=progress,
        result_cls=result_cls, header_extra=header_extra, island_base=args.island_base,
        migrate_to=args.migrate_to, migrate_every=args.migrate_every,
        accept_kinds=("sim",))  # simulation workers only: a robot endpoint never joins
                                # a run that did not ask for it
    # spawn the workers before the coordinator opens its Zenoh session (never fork after
    # a session is open); they retry connecting until it listens
    endpoint = listen[0].replace("0.0.0.0", "127.0.0.1") if listen else ""
    procs = spawn_workers(n_workers, endpoint, run, args.slots, args.lease_ms,
                          args.worker_zenoh_config, args.log_level)
    if not args.quiet:
        print(join_line(run, args.cid, listen, n_workers, args.connect), file=sys.stderr)
    interrupted = False
    summary: dict = {}
    t_started = time.monotonic()
    try:
        summary = coord.serve(replay=replay, snapshot=snapshot)
    except KeyboardInterrupt:
        interrupted = True
        if monitor is not None:  # stopping: no waiting (up to a minute) for the last
            monitor.close_timeout = min(monitor.close_timeout, 2.0)  # champion's replay
    finally:
        stop_workers(procs)
        runlog.close()
    if not args.quiet:
        sys.stderr.write("\n")
    if interrupted:
        kept = log_path if log_path.exists() else (header_extra or {}).get("continues",
                                                                            log_path)
        print(f"interrupted; log in {kept} (continue with: sgoce resume {kept})",
              file=sys.stderr)
        return 130
    write_champion(evolver, experiment, out, run=run, seed=seed, budget=budget)
    summary = write_summary(summary, experiment, log_path, out, budget=budget,
                            figures=not getattr(args, "no_figures", False))
    try:  # the person's view of the run: never a reason for a finished run to fail
        from .report import report

        _, lines = report(log_path, out, time.monotonic() - t_started,
                          int(summary.get("integrated") or 0))
        lines.insert(1, f"history: {out / 'history.csv'}, {out / 'history.png'}")
    except Exception as e:  # noqa: BLE001
        log.warning("no run report: %s", e)
        lines = [f"done: {summary.get('integrated')} evaluations, best "
                 f"{summary.get('best')}, log {log_path}"]
    print("\n".join(lines), file=sys.stderr)
    if summary.get("all_failed"):
        print(f"sgoce evolve: stopped: {summary['all_failed']} (log: {log_path})",
              file=sys.stderr)
        return 1
    return 0 if summary.get("done") else 1
