"""``sgoce export RUN.mcap --eval ID|champion [--out DIR]``: one evaluation as files.

Writes into ``DIR`` (default ``<log dir>/export-eval<ID>``):

* ``genome.txt`` (text form, one subprogram per line) and ``genome.json`` (wire form);
* ``network.json`` (``NetworkSpec.to_wire()``: loads back with ``NetworkSpec.from_wire``)
  and ``network.dot`` (Graphviz: cells at their substrate positions, ``neato -n2 -Tpng``
  draws it; excitatory connections red, inhibitory blue; sensors are boxes,
  motoneurons double circles);
* ``raster.png`` (gait raster, the paper's Figure 9), ``distance.png`` (distance over
  time), ``trajectory.png`` (from above), drawn by :mod:`sgoce_dist.sim.figures` from a
  re-simulation (needs MuJoCo; without it the figures are skipped with a message);
* ``eval.json``: eval id, island, seed, logged and re-simulated fitness, terms, whether
  they are bit-identical, library versions, and ``gait`` (first environment: class by
  relative phase, period, phases, steps, distance, stable fraction, falls).

``--eval champion`` takes the best logged result. Like ``replay``, this command imports
the simulator lazily (figures need it); the genome and network files need only ``core``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from ..clihelp import parser
from ..coordinator.viz_data import dot_text
from .cli_replay import (
    ReplayError,
    add_eval_args,
    check,
    load_eval_arg,
    logged_fitness,
    network_of,
    resimulate,
    write_pngs,
)


def _json_num(v: float | None) -> float | str | None:
    if v is None or math.isfinite(v):
        return v
    return str(v)


def gait_summary(env_result: dict) -> dict:
    """Gait of one re-simulated environment (JSON-ready; needs the simulator)."""
    from ..sim.gait import analyse, classify
    from ..sim.resim import trace_of

    trace = trace_of(env_result)
    c, a = classify(trace), analyse(trace)
    return {"class": c.label, "period_s": c.period if math.isfinite(c.period) else None,
            "phases": {k: v if math.isfinite(v) else None for k, v in c.phases.items()},
            "steps": c.steps, "distance": a.distance, "stable_fraction": a.stable_fraction,
            "falls": a.falls}


def build_parser() -> argparse.ArgumentParser:
    p = parser("sgoce export", __doc__)
    add_eval_args(p)
    p.add_argument("--out", default=None, help="output directory")
    p.add_argument("--no-figures", action="store_true", help="genome and network only")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    loaded = load_eval_arg(args, "sgoce export")
    if loaded is None:
        return 2
    s, rec = loaded
    from ..core.tree import Genome

    exp = s.header["experiment"]
    out = Path(args.out) if args.out else Path(args.log).parent / f"export-eval{rec.eval_id}"
    out.mkdir(parents=True, exist_ok=True)
    gw = rec.request["genome"]
    genome = Genome.from_wire(gw)
    written = [out / "genome.txt", out / "genome.json"]
    written[0].write_text(genome.to_text() + "\n")
    written[1].write_text(json.dumps(gw, indent=1))
    meta = {"eval_id": rec.eval_id, "island": rec.request.get("island"),
            "seed": rec.request.get("seed"), "run": s.header.get("run"),
            "config_hash": s.header.get("config_hash"),
            "logged_fitness": _json_num(logged_fitness(rec)),
            "logged_terms": (rec.result or {}).get("terms"),
            "worker": (rec.result or {}).get("worker")}
    try:
        net = network_of(exp, gw)
    except Exception as exc:
        print(f"sgoce export: no network (the experiment does not develop here: {exc})",
              file=sys.stderr)
        net = None
    if net is not None:
        wire = net.to_wire()
        (out / "network.json").write_text(json.dumps(wire, indent=1))
        (out / "network.dot").write_text(dot_text(wire, f"eval{rec.eval_id}"))
        written += [out / "network.json", out / "network.dot"]
        meta["network"] = {"neurons": net.n_neurons, "sensors": net.n_inputs,
                           "connections": net.n_connections}
    rc = 0
    if not args.no_figures and (exp.get("evaluator") or {}).get("kind") == "sim":
        try:
            res = resimulate(s.header, rec, poses=False)
        except ImportError as exc:
            print(f"sgoce export: figures skipped, no simulator here ({exc})",
                  file=sys.stderr)
        else:
            identical, msg = check(rec, res)
            print(msg, file=sys.stdout if identical else sys.stderr)
            rc = 0 if identical else 3
            meta.update(resim_fitness=_json_num(res["fitness"]), identical=identical,
                        resim_terms=res.get("terms"), versions=res.get("versions"))
            h = s.header or {}
            name = ((h.get("experiment") or {}).get("experiment") or {}).get("name", "?")
            run_id = f"{h.get('run', '')} ({name})"
            title = f"{run_id} eval {rec.eval_id} (fitness {res['fitness']:.4g})"
            if res.get("envs"):
                meta["gait"] = gait_summary(res["envs"][0])
                g = meta["gait"]
                title = (f"{run_id} eval {rec.eval_id}: fitness {res['fitness']:.4g}, "
                         f"{g['class']}, {g['distance']:.2f} m, stable "
                         f"{g['stable_fraction']:.0%}")
            try:
                pngs = write_pngs(res, exp, out, "", title)
                written += pngs
            except ReplayError as exc:
                print(f"sgoce export: figures skipped: {exc}", file=sys.stderr)
    (out / "eval.json").write_text(json.dumps(meta, indent=1, default=str))
    written.append(out / "eval.json")
    for p in written:
        print(f"wrote {p}")
    return rc


if __name__ == "__main__":
    sys.exit(main())
