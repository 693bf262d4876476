"""Run the locomotion experiment (paper §5.1) over several seeds and report the gaits.

Each seed runs in its own process (one per core): the ordered-mode Evolver with window
W, offspring evaluated in batches by the simulator in-process. Ordered mode makes the
run a pure function of (experiment, seed, W), so ``sgoce evolve`` over Zenoh with the
same W reaches the same population. Per seed it writes ``OUT/seed<S>/``: champion
genome, network (JSON), summary (JSON), gait raster PNG, distance and trajectory PNGs,
and a progress log; at the end it prints one line per seed.

    .venv/bin/python experiments/locomotion_seeds.py --seeds 0 1 2 3 4 --budget 8000
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def run_seed(args: tuple) -> dict:
    exp_path, seed, budget, window, batch, out = args
    from sgoce_dist.config import load_experiment
    from sgoce_dist.core.experiment import evolver_from_experiment
    from sgoce_dist.core.runner import experiment_spec
    from sgoce_dist.sim import figures, gait
    from sgoce_dist.sim.runner import evaluate_genomes, simulate_genomes

    d = load_experiment(exp_path, {"evolution": {"seed": seed, "budget": budget,
                                                  "window": window}})
    ev = evolver_from_experiment(d, seed=seed, budget=budget)
    out = Path(out) / f"seed{seed}"
    out.mkdir(parents=True, exist_ok=True)
    log = (out / "progress.log").open("w")
    t0, n, next_report = time.time(), 0, 0
    while not ev.done:
        tasks = []
        while len(tasks) < batch:
            t = ev.ask()
            if t is None:
                break
            tasks.append(t)
        for t, r in zip(tasks, evaluate_genomes(d, [t.genome for t in tasks],
                                                [t.seed for t in tasks]), strict=True):
            ev.tell(t.eval_id, r)
        n += len(tasks)
        if n >= next_report:
            st = ev.stats()
            log.write(f"{n} evals {time.time() - t0:.0f}s best {st['best']:.4f} "
                      f"median {st['median']:.4f}\n")
            log.flush()
            next_report += 500
    wall = time.time() - t0
    genome, fit = ev.champion()
    spec = experiment_spec(d)
    dev = spec.develop(genome)
    res = simulate_genomes(d, [genome], [0])[0][0]
    g = gait.analyse(res.trace)
    cls = gait.classify(res.trace)
    title = (f"seed {seed}: x = {res.terms.get('x', float('nan')):.2f} m, {cls.label}, "
             f"stable {g.stable_fraction:.0%}")
    figures.gait_raster(res.trace, out / "gait_raster.png", title)
    figures.distance_plot(res.trace, out / "distance.png")
    figures.trajectory_plot(res.trace, out / "trajectory.png")
    (out / "champion.genome").write_text(genome.to_text() + "\n")
    (out / "champion.network.json").write_text(json.dumps(dev.network.to_wire()))
    summary = {"seed": seed, "budget": budget, "window": window,
               "evaluations": ev.integrated, "wall_s": round(wall, 1), "fitness": fit,
               "terms": dict(res.terms), "distance": g.distance, "speed": g.speed,
               "stable_fraction": g.stable_fraction, "falls": g.falls, "tripod": g.tripod,
               "gait": cls.label, "period_s": None if cls.period != cls.period else cls.period,
               "phases": {k: None if v != v else v for k, v in cls.phases.items()},
               "interneurons": dev.sizes.interneurons_after,
               "connections": dev.sizes.connections_after, "digest": ev.state_digest()}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--experiment", default=str(ROOT / "experiments" / "locomotion.toml"))
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    p.add_argument("--budget", type=int, default=8000)
    p.add_argument("--window", type=int, default=32)
    p.add_argument("--batch", type=int, default=32)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--out", default=str(ROOT / "runs" / "locomotion"))
    a = p.parse_args()
    jobs = [(a.experiment, s, a.budget, a.window, a.batch, a.out) for s in a.seeds]
    with mp.get_context("spawn").Pool(a.jobs) as pool:
        for s in pool.imap_unordered(run_seed, jobs):
            print(f"seed {s['seed']}: fitness {s['fitness']:.3f} distance {s['distance']:.3f} m "
                  f"stable {s['stable_fraction']:.2f} falls {s['falls']} gait {s['gait']}"
                  f" evals {s['evaluations']} wall {s['wall_s']:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
