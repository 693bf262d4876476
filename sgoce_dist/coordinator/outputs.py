"""What a finished run leaves beside its log: ``champion.json`` and ``champion.genome``, the
final population, the champion's developed network and its figures (``sgoce export`` in a
child process, which re-simulates), and ``summary.json``."""

from __future__ import annotations

import contextlib
import json
import logging
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

log = logging.getLogger("sgoce.evolve")


def write_champion(evolver: Any, experiment: dict, out: Path, *, run: str, seed: int,
                   budget: int) -> None:
    """``champion.json`` (fitness, its evaluation count, genome), ``champion.genome``, the
    final population and the champion's network; a warning, not an error, if it cannot."""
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


def write_summary(summary: dict, experiment: dict, log_path: Path, out: Path, *,
                  budget: int, figures: bool) -> dict:
    """The champion's figures (a simulated run that finished, unless ``figures`` is off) and
    ``summary.json`` (non-finite numbers as null, the budget in offspring events); returns
    the summary written."""
    is_sim = (experiment.get("evaluator") or {}).get("kind") == "sim"
    if is_sim and summary.get("done") and figures:
        champion_figures(log_path, out / "champion")
        with contextlib.suppress(OSError, ValueError, KeyError):
            summary["champion_gait"] = json.loads((out / "champion" / "eval.json")
                                                  .read_text())["gait"]
    summary = {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
               for k, v in summary.items()}
    summary["budget"] = int(budget)  # offspring events; evaluations: "integrated"
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary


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
