"""``sgoce inspect RUN.mcap``: summarise a run log (also one cut by a crash).

Prints the run header, records per channel, evaluations (results, failed results,
failures given up, retries, duplicates dropped, rejections by reason), evaluations/s,
per worker (results, failed, deadlines, evaluations/s, mean evaluation time and round
trip), per island (results, failed, best, final ring best/median) and the champions over
time (each improvement of the best integrated fitness). ``--json`` prints the same as
JSON. ``--rerun SPEC`` (``save:PATH.rrd``, ``grpc[:URL]``, ``serve[:ADDR]``) rebuilds the
live monitor's view from the log (see docs/monitoring.md). A progress line is shown
while a long log is read.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

import numpy as np

from ..clihelp import parser
from .viz_records import LogSummary, ScanProgress, scan


def _f(v: Any) -> str:
    if v is None:
        return "-"
    v = float(v)
    return f"{v:.6g}" if math.isfinite(v) else ("-inf" if v < 0 else str(v))


def as_dict(s: LogSummary, n_champions: int = 20) -> dict:
    """The summary as JSON-ready data."""
    h = s.header or {}
    exp = h.get("experiment") or {}
    workers = {}
    for wid, w in sorted(s.workers.items()):
        if not wid:
            continue
        workers[wid] = {"results": w.results, "failed": w.failed, "deadlines": w.deadlines,
                        "evals_per_s": _num(w.rate()),
                        "mean_eval_s": _num(w.eval_s / w.results) if w.results else None,
                        "mean_round_trip_s": _num(w.latency_s / w.results) if w.results
                        else None, "events": w.events}
    islands = {}
    for isl, st in sorted(s.islands.items()):
        ring = st.ring if st.ring is not None else np.zeros(0)
        ring = np.where(np.isnan(ring), -np.inf, ring)  # a slot never filled: as failed
        fin = ring[np.isfinite(ring)]
        islands[str(isl)] = {"results": st.results, "failed": st.failed,
                             "best_result": _num(st.best),
                             "ring_best": _num(fin.max()) if fin.size else None,
                             "ring_median": _num(np.median(ring)) if ring.size else None,
                             "ring_failed": int((~np.isfinite(ring)).sum())}
    champs = s.champions if len(s.champions) <= n_champions else (
        s.champions[: n_champions // 2] + s.champions[-(n_champions - n_champions // 2):])
    return {
        "path": s.path, "bytes": s.size, "truncated": s.truncated,
        "file_problem": None if s.problem is None else {
            "kind": s.problem.kind, "offset": s.problem.offset, "detail": s.problem.detail},
        "run": h.get("run"), "coordinator": h.get("coordinator"),
        "experiment": (exp.get("experiment") or {}).get("name"),
        "evaluator": (exp.get("evaluator") or {}).get("kind"),
        "config_hash": h.get("config_hash"), "seed": h.get("seed"), "budget": h.get("budget"),
        "mode": h.get("mode"), "window": h.get("window"), "continues": h.get("continues"),
        "duration_s": (s.last_ns - s.first_ns) / 1e9, "records": dict(s.topics),
        "evaluations": {"expected": s.total, "requested": s.requested,
                        "results": s.results, "failed_results": s.failed_results,
                        "failures": s.failures, "integrated": s.integrated,
                        "retries": s.retries, "dropped": s.dropped,
                        "rejections": dict(s.rejections),
                        "evals_per_s": _num(s.rate())},
        "workers": workers, "islands": islands, "migrations": dict(s.migrations),
        "champions": champs, "n_champions": len(s.champions),
        "robot": [{"eval_id": r.get("eval_id"), "robot": r.get("robot"),
                   "sim_fitness": _num((r.get("sim") or {}).get("fitness", math.nan)),
                   "fitness": _num(r.get("fitness", math.nan)), "gap": r.get("gap"),
                   "failed": r.get("failed"), "reason": r.get("reason", ""),
                   "gait": (r.get("info") or {}).get("gait"),
                   "jitter_rms_ms": (r.get("terms") or {}).get("jitter_rms_ms"),
                   "missed_deadlines": (r.get("terms") or {}).get("missed_deadlines")}
                  for r in s.robot],
        "summary": s.summary,
    }


def _num(v: Any) -> Any:
    v = float(v)
    return v if math.isfinite(v) else None


def format_text(d: dict) -> str:
    ev = d["evaluations"]
    out = [f"log {d['path']} ({d['bytes'] / 1e6:.2f} MB, {d['duration_s']:.1f} s of records)"]
    fp = d.get("file_problem")
    if fp:
        out.append(f"  WARNING: the file is {fp['kind']} at byte {fp['offset']}"
                   + (f" ({fp['detail']})" if fp["kind"] == "corrupt" else "")
                   + ": what follows is read up to there")
    if d["truncated"]:
        out.append("  NOTE: no /summary record: the log was cut (coordinator killed?) or "
                   "the run is still going; continue it with `sgoce resume`")
    out.append(f"run {d['run']} (coordinator {d['coordinator']}), experiment "
               f"{d['experiment']} [{d['evaluator']}], config {str(d['config_hash'])[:12]}, "
               f"seed {d['seed']}, budget {d['budget']} offspring events, {d['mode']} mode, "
               f"window {d['window']}" + (f", continues {d['continues']}"
                                          if d["continues"] else ""))
    out.append("records: " + ", ".join(f"{k} {v}" for k, v in sorted(d["records"].items())))
    out.append(f"evaluations: {ev['results'] + ev['failures']}/{ev['expected']} done "
               f"({ev['results']} results, {ev['failed_results']} of them failed; "
               f"{ev['failures']} given up), {ev['integrated']} integrated, "
               f"{ev['requested']} requested, {ev['retries']} retries, "
               f"{ev['dropped']} duplicates dropped, {_f(ev['evals_per_s'])} evals/s")
    rej = ev["rejections"]
    out.append("rejections: " + (", ".join(f"{k} {v}" for k, v in sorted(rej.items()))
                                 if rej else "none"))
    if d["workers"]:
        out.append(f"workers ({len(d['workers'])}):")
        out.append(f"  {'worker':<32} {'results':>8} {'failed':>7} {'deadl.':>6} "
                   f"{'evals/s':>8} {'eval s':>8} {'rtt s':>8}  events")
        for wid, w in d["workers"].items():
            out.append(f"  {wid[:32]:<32} {w['results']:>8} {w['failed']:>7} "
                       f"{w['deadlines']:>6} {_f(w['evals_per_s']):>8} "
                       f"{_f(w['mean_eval_s']):>8} {_f(w['mean_round_trip_s']):>8}  "
                       f"{' '.join(w['events'])}")
    if d["islands"]:
        out.append("islands:")
        out.append(f"  {'island':>6} {'results':>8} {'failed':>7} {'best':>12} "
                   f"{'ring best':>12} {'ring median':>12} {'ring failed':>11}")
        for isl, st in d["islands"].items():
            out.append(f"  {isl:>6} {st['results']:>8} {st['failed']:>7} "
                       f"{_f(st['best_result']):>12} {_f(st['ring_best']):>12} "
                       f"{_f(st['ring_median']):>12} {st['ring_failed']:>11}")
    if d["migrations"]:
        out.append("migrations: " + ", ".join(f"{k} {v}" for k, v in d["migrations"].items()))
    out.append(f"champions over time ({d['n_champions']} improvements"
               + (", first and last shown" if d["n_champions"] > len(d["champions"]) else "")
               + "):")
    means = any(c.get("evaluations", 1) > 1 for c in d["champions"])  # re-evaluation
    out.append(f"  {'t (s)':>8} {'integrated':>10} {'eval id':>8} {'island':>6} "
               f"{'fitness':>14}" + (f" {'evals':>5}" if means else ""))
    for c in d["champions"]:
        out.append(f"  {c['t_s']:>8.1f} {c['integrated']:>10} {c['eval_id']:>8} "
                   f"{c['island']:>6} {_f(c['fitness']):>14}"
                   + (f" {c.get('evaluations', 1):>5}" if means else ""))
    if d.get("robot"):
        out.append(f"robot trials ({len(d['robot'])}; gap = robot - simulated fitness):")
        out.append(f"  {'eval id':>8} {'simulated':>10} {'robot':>10} {'gap':>9} "
                   f"{'gait':>9} {'jitter ms':>9} {'missed':>6}  robot")
        for r in d["robot"]:
            out.append(f"  {r['eval_id']:>8} {_f(r['sim_fitness']):>10} {_f(r['fitness']):>10} "
                       f"{_f(r['gap']):>9} {str(r['gait'] or '-'):>9} "
                       f"{_f(r['jitter_rms_ms']):>9} {_f(r['missed_deadlines']):>6}  "
                       f"{r['robot']}" + (f"  FAILED: {r['reason']}" if r["failed"] else ""))
    return "\n".join(out)


def build_parser() -> argparse.ArgumentParser:
    p = parser("sgoce inspect", __doc__)
    p.add_argument("log", help="MCAP run log (run.mcap)")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.add_argument("--champions", type=int, default=20,
                   help="champion improvements to list (first and last halves)")
    p.add_argument("--rerun", default=None, metavar="SPEC",
                   help="also rebuild the monitor view: save:PATH.rrd | grpc[:URL] | "
                        "serve[:ADDR] (serve binds 127.0.0.1 by default)")
    p.add_argument("--no-resim", action="store_true",
                   help="with --rerun: do not re-simulate champions (no body/raster)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        prog = ScanProgress("inspect")
        s = scan(args.log, progress=prog)
        prog.finish(s)
    except FileNotFoundError:
        print(f"sgoce inspect: no such file: {args.log}", file=sys.stderr)
        return 2
    if s.header is None:
        print(f"sgoce inspect: {args.log}: no /run header (not a sgoce run log, or cut "
              "before its first chunk)", file=sys.stderr)
        return 2
    d = as_dict(s, args.champions)
    print(json.dumps(d, indent=1, default=str) if args.json else format_text(d))
    if args.rerun:
        from .monitor import Monitor
        from .teelog import feed_log

        mon = Monitor(args.rerun, resim=not args.no_resim, interval_s=1.0)
        try:
            feed_log(mon, args.log)
        finally:
            mon.close()
        print(f"rerun view written ({args.rerun})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
