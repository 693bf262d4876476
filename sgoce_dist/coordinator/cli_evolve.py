"""``sgoce evolve EXPERIMENT.toml``: run an experiment on this machine (embedded default).

Starts the coordinator and ``--workers N`` local worker processes (default: one per core,
``sgoce worker`` subprocesses) connected over loopback Zenoh (``tcp/127.0.0.1:<free
port>``, no router, no multicast scouting), prints a progress line, writes the MCAP log
(``run.mcap``) and the champion (``champion.json``) into ``--out``, and stops its workers
on exit or Ctrl-C. ``--listen`` / ``--connect`` open it to remote workers or coordinators
(see docs/runtime.md and docs/security.md before listening on anything but loopback).
A pipeline file (``[[stage]]`` tables) runs its stages one after another, each seeded
with the previous stage's champion (:mod:`sgoce_dist.coordinator.cli_pipeline`).
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import json
import logging
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from .. import protocol as P
from ..clihelp import parser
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


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def endpoint_free(endpoint: str) -> bool:
    """False when a ``tcp/HOST:PORT`` endpoint's address is already bound here (other
    endpoint forms are left to Zenoh)."""
    proto, _, addr = endpoint.partition("/")
    host, _, port = addr.rpartition(":")
    if proto != "tcp" or not port.isdigit() or int(port) == 0:
        return True
    host = host.strip("[]") or "0.0.0.0"
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as Zenoh: TIME_WAIT is free
        try:
            s.bind((host, int(port)))
        except OSError as exc:
            return exc.errno != errno.EADDRINUSE
    return True


def load_experiment_file(path: str, sets: list[str] | None = None) -> dict:
    """The experiment file with ``--set`` overrides applied (validated)."""
    from ..config import load_experiment, parse_sets

    return load_experiment(path, parse_sets(sets or []))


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


def build_parser() -> argparse.ArgumentParser:
    p = parser("sgoce evolve", __doc__)
    p.add_argument("experiment", help="experiment TOML file")
    p.add_argument("--budget", type=int, default=None, help="offspring events (overrides file)")
    p.add_argument("--set", dest="sets", action="append", default=None,
                   metavar="SECTION.KEY=VALUE",
                   help="override one experiment key, e.g. --set evaluator.body_model=upright "
                        "(repeatable; VALUE is a TOML value)")
    p.add_argument("--seed", type=int, default=None, help="run seed (overrides file)")
    p.add_argument("--init", nargs="+", action="extend", default=None, metavar="GENOME",
                   help="genome files (e.g. an earlier champion.genome) that take the first "
                        "slots of the initial population")
    p.add_argument("--out", default=None, help="output directory (default runs/<run>)")
    p.add_argument("--unordered", action="store_true",
                   help="integrate results as they arrive (not reproducible)")
    p.add_argument("--window", type=int, default=None,
                   help="ordered-mode window W (default [evolution].window or 64)")
    add_runtime_args(p)
    return p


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


def spawn_workers(n: int, endpoint: str, run: str, slots: int, lease_ms: int | None,
                  zenoh_config: str | None, log_level: str,
                  extra: list[str] | None = None) -> list[subprocess.Popen]:
    procs = []
    for i in range(n):
        cmd = [sys.executable, "-m", "sgoce_dist.cli", "worker", "--connect", endpoint,
               "--run", run, "--slots", str(slots), "--id", f"{run[:40]}-w{i}-{os.getpid()}",
               "--parent-pid", str(os.getpid()), "--log-level", log_level]
        if lease_ms:
            cmd += ["--lease-ms", str(lease_ms)]
        if zenoh_config:
            cmd += ["--zenoh-config", zenoh_config]
        cmd += extra or []
        procs.append(subprocess.Popen(cmd, stdin=subprocess.DEVNULL, start_new_session=True))
    return procs


def stop_workers(procs: list[subprocess.Popen], grace: float = 3.0) -> None:
    for p in procs:
        if p.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                p.send_signal(signal.SIGTERM)
    t_end = time.monotonic() + grace
    for p in procs:
        try:
            p.wait(timeout=max(0.05, t_end - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def sanitize(name: str) -> str:
    s = "".join(c if c.isalnum() or c in "-_." else "-" for c in name)[:64]
    return s or "run"


def _terminate(signum: int, frame: Any) -> None:  # noqa: ARG001
    raise KeyboardInterrupt


def launch(args: argparse.Namespace, experiment: dict, *, seed: int, budget: int, mode: str,
           window: int, out: Path, run: str, replay: Any = None, snapshot: Any = None,
           header_extra: dict | None = None, log_name: str = "run.mcap") -> int:
    """Start local workers + coordinator; shared by ``evolve`` and ``resume``."""
    # A process started in the background by a non-interactive shell inherits SIGINT
    # ignored, and Python then never raises KeyboardInterrupt: restore it, so Ctrl-C (or
    # kill -INT) always stops the run cleanly with a resumable log.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _terminate)  # batch schedulers' stop: as Ctrl-C
    from .evolver import make_evolver
    from .log import RunLog
    from .node import Coordinator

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
    try:
        genome, fitness = evolver.champion()
        champ = {"fitness": float(fitness), "evaluations": evolver.champion_evaluations(),
                 "genome": genome.to_wire(),
                 "text": genome.to_text() if hasattr(genome, "to_text") else None,
                 "run": run, "seed": seed, "budget": budget}
        (out / "champion.json").write_text(json.dumps(champ, indent=1, default=str))
        (out / "champion.genome").write_text(genome.to_text() + "\n")
        write_population(evolver, out / "population.json")
        write_champion_network(experiment, genome, out / "champion.network.json")
    except Exception as e:
        log.warning("no champion written: %s", e)
    is_sim = (experiment.get("evaluator") or {}).get("kind") == "sim"
    if is_sim and summary.get("done") and not getattr(args, "no_figures", False):
        champion_figures(log_path, out / "champion")
        with contextlib.suppress(OSError, ValueError, KeyError):
            summary["champion_gait"] = json.loads((out / "champion" / "eval.json")
                                                  .read_text())["gait"]
    summary = {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
               for k, v in summary.items()}
    summary["budget"] = int(budget)  # offspring events; evaluations: "integrated"
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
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


def check_experiment(experiment: dict) -> str | None:
    """Why the experiment cannot run (None: it can): its setup, genome files, evolution
    and development parameters are built by the core, its evaluator checked."""
    from ..core.experiment import ExperimentError, build_experiment
    from .robots import RobotPlan, RobotPlanError

    try:
        build_experiment(experiment)
        RobotPlan.of(experiment)
    except (ExperimentError, RobotPlanError) as exc:
        return str(exc).splitlines()[0]
    return check_evaluator(experiment)


def check_evaluator(experiment: dict) -> str | None:
    """Why the simulator would refuse the experiment's ``[evaluator]`` (None: it accepts
    it), asked of a child process so that the coordinator never imports MuJoCo; a run whose
    every evaluation would fail is refused before it starts."""
    ev = experiment.get("evaluator") or {}
    if ev.get("kind") in ("sect", "robot"):
        from ..core.experiment import ROBOT_EVALUATOR_KEYS

        bad = sorted(set(ev) - {"kind", *ROBOT_EVALUATOR_KEYS})
        if bad:
            return (f"unknown [evaluator] key(s) {bad} for kind {ev['kind']!r}; known: "
                    f"{sorted(ROBOT_EVALUATOR_KEYS)}")
        return None
    if ev.get("kind") == "oscillation":
        from ..core.runner import check_evaluator as check_oscillation

        try:
            check_oscillation(ev)
        except ValueError as exc:
            return str(exc).splitlines()[0]
        return None
    if ev.get("kind") != "sim":
        return None
    try:
        r = subprocess.run([sys.executable, "-m", "sgoce_dist.sim.runner"], input=json.dumps(ev),
                           capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"cannot check the [evaluator] table: {exc}"
    if r.returncode == 0:
        return None
    said = r.stdout.strip() or (r.stderr.strip().splitlines() or ["no reason given"])[-1]
    return said.splitlines()[0]


def frozen_modules(experiment: dict) -> dict[str, str]:
    """sha256 of each frozen module of the experiment's setup ({} for a first stage)."""
    if "setup" not in experiment:
        return {}
    from ..core.experiment import frozen_hashes

    return frozen_hashes(experiment)


def write_population(evolver: Any, path: Path) -> None:
    """The final population, best first: ``{format, individuals: [{island, slot,
    fitness, evaluations, genome}]}`` (text form; failed individuals have fitness null;
    ``fitness`` is the mean of ``evaluations``)."""
    rows = [{"island": i, "slot": j, "fitness": f if math.isfinite(f) else None,
             "evaluations": n, "genome": g.to_text()}
            for i, ring in enumerate(evolver.rings)
            for j, (g, f, n) in enumerate(zip(ring.genomes, ring.fitness, ring.evaluations,
                                              strict=True))
            if g is not None]
    rows.sort(key=lambda r: (-(r["fitness"] if r["fitness"] is not None else -math.inf),
                             r["island"], r["slot"]))
    path.write_text(json.dumps({"format": "sgoce-population/1", "individuals": rows}))


def write_champion_network(experiment: dict, genome: Any, path: Path) -> None:
    """Develop the champion (core only, no simulator) and write its network spec."""
    from ..core.runner import experiment_spec

    dev = experiment_spec(experiment).develop(genome)
    path.write_text(json.dumps({"network": dev.network.to_wire(),
                                "sizes": vars(dev.sizes), "outcome": dev.outcome}))


def champion_figures(log_path: Path, out: Path) -> None:
    """Gait raster and other figures of the champion, by ``sgoce export`` in a child process
    (it re-simulates, so it needs MuJoCo; the coordinator itself never imports it)."""
    cmd = [sys.executable, "-m", "sgoce_dist.cli", "export", str(log_path), "--eval",
           "champion", "--out", str(out)]
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    except (OSError, subprocess.TimeoutExpired) as e:
        print(f"champion figures not made: {e}", file=sys.stderr)
        return
    if r.returncode == 0:
        print(f"champion figures (gait raster, distance, trajectory) in {out}/", file=sys.stderr)
    else:
        print(f"champion figures not made (sgoce export exited {r.returncode}): "
              f"{r.stderr.strip()[-300:]}", file=sys.stderr)


class UsageError(Exception):
    """A mistake in the experiment or the command line (one line, exit status 2)."""


def resolve(args: argparse.Namespace) -> tuple[dict, int, int, int]:
    """The experiment (file, ``--set``, ``--init``) checked completely, evaluator included,
    and the run's seed, budget (offspring events) and window; UsageError says what is
    wrong. ``evolve`` and ``validate`` both go through here."""
    from ..core.experiment import ExperimentError

    try:
        experiment = load_experiment_file(args.experiment, args.sets)
        if getattr(args, "init", None):
            from ..config import add_initial_genomes

            experiment = add_initial_genomes(experiment, args.init)
    except ExperimentError as exc:
        raise UsageError(str(exc)) from None
    evo = experiment.get("evolution", {})
    seed = args.seed if args.seed is not None else evo.get("seed", 0)
    budget = args.budget if args.budget is not None else evo.get("budget", 1000)
    window = args.window if args.window is not None else evo.get("window", 64)
    for key, v, lo in (("seed", seed, 0), ("budget", budget, 0), ("window", window, 1)):
        if not isinstance(v, int) or isinstance(v, bool) or v < lo:
            where = "the command line" if getattr(args, key) is not None else "[evolution]"
            raise UsageError(f"{key} must be an integer >= {lo}, got {v!r} (from {where})")
    problem = check_experiment(experiment)
    if problem:
        raise UsageError(f"{args.experiment}: {problem}")
    return experiment, seed, budget, window


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from .cli_pipeline import is_pipeline, pipeline_main

    if args.rerun and args.rerun != "off":
        from .viz_rerun import SinkError, parse_sink

        try:
            parse_sink(args.rerun)
        except SinkError as exc:
            print(f"sgoce evolve: {exc}", file=sys.stderr)
            return 2

    if is_pipeline(args.experiment):
        return pipeline_main(args, Path(args.out) if args.out else None)
    try:
        experiment, seed, budget, window = resolve(args)
    except UsageError as exc:
        print(f"sgoce evolve: {exc}", file=sys.stderr)
        return 2
    mode = "unordered" if args.unordered else "ordered"
    name = experiment.get("experiment", {}).get("name", Path(args.experiment).stem)
    run = sanitize(args.run or f"{name}-s{seed}")
    out = Path(args.out or f"runs/{run}-{time.strftime('%Y%m%d-%H%M%S')}")
    if (out / "run.mcap").exists():
        print(f"sgoce evolve: {out} already holds a run ({out / 'run.mcap'}); choose another "
              f"--out, or continue it with: sgoce resume {out / 'run.mcap'}", file=sys.stderr)
        return 2
    return launch(args, experiment, seed=seed, budget=budget, mode=mode, window=window,
                  out=out, run=run)


if __name__ == "__main__":
    sys.exit(main())
