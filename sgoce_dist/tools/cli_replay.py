"""``sgoce replay RUN.mcap --eval ID|champion [--rerun SPEC] [--png DIR]``.

Re-simulates one logged evaluation from its ``/request`` record (genome, seed) and the
``/run`` header's experiment, checks that the fitness equals the logged ``/result``
fitness bit for bit, and shows it: in Rerun (``--rerun save:PATH.rrd | grpc[:URL] |
serve[:ADDR]``; the champion views of the monitor: body in 3-D, gait raster, network,
genome) and/or as PNG figures (``--png DIR``: gait raster as in the paper's Figure 9,
distance over time, trajectory from above). ``--eval champion`` takes the best logged
result. Exit status: 0 identical, 3 different (both values and this machine's library
versions are printed: another MuJoCo or numpy gives other numbers), 2 bad arguments or
an evaluation the log does not hold.

Replay needs the simulator, so it lives in :mod:`sgoce_dist.tools` (the coordinator
and ``inspect`` never import it); ``sgoce_dist.sim`` is imported lazily, inside
:func:`main`, so that ``--help`` works without MuJoCo.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..clihelp import parser
from ..coordinator.monitor_champion import same_bits
from ..coordinator.viz_records import EvalRecord, LogSummary, ScanProgress, scan


class ReplayError(Exception):
    """An evaluation that cannot be replayed (message for the user)."""


def load_eval(path: str, which: str) -> tuple[LogSummary, EvalRecord]:
    """The log's summary and the record of eval ``which`` (an id or ``champion``)."""
    want: int | str = "champion" if which == "champion" else int(which)
    prog = ScanProgress("read log")
    try:
        s = scan(path, want=want, progress=prog)
    except FileNotFoundError as exc:
        raise ReplayError(f"no such file: {path}") from exc
    prog.finish(s)
    if s.header is None:
        raise ReplayError(f"{path}: no /run header (not a sgoce run log?)")
    rec = s.wanted
    if rec is None:
        raise ReplayError(f"{path}: no successful result logged, so no champion")
    if rec.request is None or "genome" not in rec.request:
        raise ReplayError(f"{path}: eval {rec.eval_id} has no /request record with a genome"
                          " (never requested, or the log was cut before it)")
    return s, rec


def logged_fitness(rec: EvalRecord) -> float | None:
    if rec.result is not None:
        return float(rec.result["fitness"])
    if rec.failure is not None:
        return float("-inf")
    return None


def resimulate(header: dict, rec: EvalRecord, poses: bool = True) -> dict:
    """Re-run the evaluation (imports the simulator)."""
    from ..sim.resim import resimulate as run

    return run(header["experiment"], rec.request["genome"], int(rec.request["seed"]),
               poses=poses)


def check(rec: EvalRecord, res: dict) -> tuple[bool, str]:
    """Compare the re-simulated fitness with the logged one; (identical, message)."""
    logged = logged_fitness(rec)
    got = float(res["fitness"])
    if logged is None:
        return True, (f"eval {rec.eval_id}: no result in the log (cut before it); "
                      f"re-simulated fitness {got!r}")
    if same_bits(got, logged):
        return True, f"eval {rec.eval_id}: fitness {got!r} reproduced bit for bit"
    lines = [f"eval {rec.eval_id}: re-simulated fitness differs from the log",
             f"  logged:        {logged!r} ({logged.hex()})",
             f"  re-simulated:  {got!r} ({got.hex()})"]
    lt = dict((rec.result or {}).get("terms", {}))
    for k in sorted(set(lt) | set(res.get("terms", {}))):
        a, b = lt.get(k), res.get("terms", {}).get(k)
        if a != b:
            lines.append(f"  term {k}: logged {a!r}, re-simulated {b!r}")
    if res.get("failed"):
        lines.append(f"  re-simulation failed: {res.get('reason')}")
    v = res.get("versions", {})
    lines.append("  library versions here: " + ", ".join(f"{k} {x}" for k, x in v.items()))
    lines.append("  (a different MuJoCo, numpy or CPU than the worker's gives other numbers;"
                 f" the result was computed by worker {(rec.result or {}).get('worker')})")
    return False, "\n".join(lines)


def write_pngs(res: dict, experiment: dict, out: Path, prefix: str, title: str) -> list[Path]:
    """Gait raster, distance over time and trajectory PNGs (first environment)."""
    from ..sim import figures
    from ..sim.resim import environment_of, trace_of

    if not res.get("envs"):
        raise ReplayError(f"nothing to draw: {res.get('reason') or 'no trace'}")
    trace = trace_of(res["envs"][0])
    env = environment_of(experiment, 0, int(res.get("seed", 0)))
    out.mkdir(parents=True, exist_ok=True)
    return [figures.gait_raster(trace, out / f"{prefix}raster.png", title=f"{title}: gait"),
            figures.distance_plot(trace, out / f"{prefix}distance.png",
                                  title=f"{title}: distance"),
            figures.trajectory_plot(trace, out / f"{prefix}trajectory.png", env=env,
                                    title=f"{title}: trajectory")]


def network_of(experiment: dict, genome_wire: dict) -> Any:
    """The developed network (core only) or None if the experiment does not build."""
    from ..core.runner import experiment_spec
    from ..core.tree import Genome

    return experiment_spec(experiment).develop(Genome.from_wire(genome_wire)).network


def show_rerun(spec: str, s: LogSummary, rec: EvalRecord, res: dict, identical: bool) -> None:
    """Log the champion views of one evaluation to a Rerun sink."""
    import numpy as np

    from ..coordinator import viz_champion as C
    from ..coordinator import viz_rerun as V
    from ..core.tree import Genome

    h = s.header or {}
    sink = V.Sink(spec, recording_id=f"{h.get('run')}-eval{rec.eval_id}",
                  blueprint=V.blueprint(champion=True, run=False), outlive=True)
    try:
        r = sink.rec
        r.set_time("event", sequence=rec.eval_id)
        r.set_time("cycle", sequence=0)
        r.set_time("time", timestamp=np.datetime64(0, "ns"))
        info = {"eval_id": rec.eval_id, "island": rec.request.get("island"),
                "fitness": logged_fitness(rec), "resim_fitness": res["fitness"],
                "identical": identical, "terms": res.get("terms", {}),
                "genome_text": Genome.from_wire(rec.request["genome"]).to_text()}
        if res.get("network"):
            net = res["network"]
            info["network_size"] = (f"{len(net['tau'])} neurons, {len(net['input_names'])} "
                                    f"sensors, {len(net['weight'])} connections")
            C.log_network(r, net)
        C.log_champion_info(r, info)
        envs = res.get("envs") or []
        if envs:
            C.log_raster(r, envs[0]["trace"])
            if "poses" in envs[0] and "body" in res:
                C.log_body(r, envs[0], res["body"], {"event": rec.eval_id, "time": 0})
    finally:
        sink.close(keep_server=True)
    if sink.server is not None:
        print(f"rerun server left running (pid {sink.server.pid}) at {sink.url}",
              file=sys.stderr)


def add_eval_args(p: argparse.ArgumentParser) -> None:
    """The ``LOG --eval ID|champion`` arguments shared by replay and export."""
    p.add_argument("log", help="MCAP run log (run.mcap)")
    p.add_argument("--eval", dest="eval_id", required=True,
                   help="eval id, or 'champion' (best logged result)")


def load_eval_arg(args: argparse.Namespace, prog: str) -> tuple[LogSummary, EvalRecord] | None:
    """Load the evaluation ``args`` names; print the problem and return None if it can't."""
    if args.eval_id != "champion" and not args.eval_id.lstrip("-").isdigit():
        print(f"{prog}: --eval takes an eval id or 'champion'", file=sys.stderr)
        return None
    try:
        return load_eval(args.log, args.eval_id)
    except ReplayError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return None


def build_parser() -> argparse.ArgumentParser:
    p = parser("sgoce replay", __doc__)
    add_eval_args(p)
    p.add_argument("--rerun", default=None, metavar="SPEC",
                   help="save:PATH.rrd | grpc[:URL] | serve[:ADDR] (serve binds 127.0.0.1 "
                        "by default)")
    p.add_argument("--png", default=None, metavar="DIR", help="write PNG figures into DIR")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    loaded = load_eval_arg(args, "sgoce replay")
    if loaded is None:
        return 2
    s, rec = loaded
    try:
        res = resimulate(s.header, rec, poses=bool(args.rerun))
        identical, msg = check(rec, res)
        print(msg, file=sys.stdout if identical else sys.stderr)
        if args.png:
            h = s.header or {}
            name = ((h.get("experiment") or {}).get("experiment") or {}).get("name", "?")
            title = f"{h.get('run', '')} ({name}) eval {rec.eval_id} (fitness {res['fitness']:.4g})"
            for p in write_pngs(res, s.header["experiment"], Path(args.png),
                                f"eval{rec.eval_id}_", title):
                print(f"wrote {p}")
        if args.rerun:
            show_rerun(args.rerun, s, rec, res, identical)
            print(f"rerun: eval {rec.eval_id} logged to {args.rerun}")
    except ReplayError as exc:
        print(f"sgoce replay: {exc}", file=sys.stderr)
        return 2
    return 0 if identical else 3


if __name__ == "__main__":
    sys.exit(main())
