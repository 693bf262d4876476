"""Where and when the obstacle stage's collisions happen.

Re-simulates a genome in an experiment's arenas and, for every run that ends on a
collision, prints which part of the torso met the obstacle (front edge, rear edge, or a
flank, with how far along it, left or right) and what the antennae knew: whether one
touched an obstacle at that moment, how long before the collision an antenna last
touched one, and how long after the run's first touch. The contact and collision tests
are the simulator's own (``obstacle_contacts``, on each cycle's sensor frame); nothing
is rescored.

    .venv/bin/python experiments/collision_probe.py GENOME --experiment EXP.toml
        [--envs training|FILE.toml] [--set SECTION.KEY=VALUE ...] [--seeds 1001 ...]

A summary line ends the output: collisions by torso part, how many came with an antenna
touching, and the median time since the last touch of the others (``never``: no touch
in that run before the collision).
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

import numpy as np


class SensorRecorder:
    """Observer of an evaluation: each MjData's sensor rows, the start and every cycle."""

    def __init__(self) -> None:
        self.runs: list[list[np.ndarray]] = []
        self.models: list[object] = []
        self._by_data: dict[int, list[np.ndarray]] = {}

    def __call__(self, d) -> None:
        rows = self._by_data.get(id(d))
        if rows is None:
            rows = self._by_data[id(d)] = []
            self.runs.append(rows)
            self.models.append(d.model)
        rows.append(d.sensordata.copy())


def torso_part(a: float, b: float, hx: float) -> str:
    """A torso outline point's name from its torso-frame coordinates (a forward, b left)."""
    side = "left" if b > 0 else "right" if b < 0 else "centre"
    if a >= hx - 1e-9:
        return f"front edge ({side})" if side != "centre" else "front edge"
    if a <= -hx + 1e-9:
        return f"rear edge ({side})" if side != "centre" else "rear edge"
    return f"{side} flank at {a:+.3f} m"


def probe(experiment: dict, genome, seeds: list[int]) -> list[dict]:
    """One row per run that ends on a collision (see the module docstring)."""
    from sgoce_dist.sim.model import SensorLayout
    from sgoce_dist.sim.runner import sim_plan, simulate_genomes
    from sgoce_dist.sim.sensing import Frame, obstacle_contacts

    plan = sim_plan(experiment)
    cfg, hx = plan.config, plan.config.body.torso_size[0] / 2
    rows = []
    for seed in seeds:
        rec = SensorRecorder()
        results = simulate_genomes(experiment, [genome], [seed], rec)[0]
        envs = [e for e in plan.arenas(seed) for _ in range(plan.repeats)]
        for env, res, sd, model in zip(envs, results, rec.runs, rec.models, strict=True):
            if not res.terms.get("collided"):
                continue
            f = Frame(np.stack(sd), SensorLayout.of(model), cfg.body, cfg.contact_threshold,
                      cfg.leg_up_height)
            touch, hit = obstacle_contacts(f, env)
            t = int(np.flatnonzero(hit)[0])
            fwd = f.heading[t]
            left = np.array([-fwd[1], fwd[0]])
            pts = f.torso_points()[t]
            inside = env.inside_obstacle(pts)
            parts = [torso_part(float(p @ fwd), float(p @ left), hx)
                     for p in pts[inside] - f.torso[t, :2]]
            before = np.flatnonzero(touch[:t + 1].any(axis=1))
            dt = cfg.control_dt
            rows.append({"seed": seed, "arena": env.name, "t": t * dt, "parts": parts,
                         "touching": bool(touch[t].any()),
                         "since_last": None if not before.size else (t - before[-1]) * dt,
                         "since_first": None if not before.size else (t - before[0]) * dt})
    return rows


def summary(rows: list[dict]) -> str:
    """The closing line: collisions by part, touching or not, time since the last touch."""
    by = Counter(r["parts"][0].split(" at ")[0] for r in rows)
    blind = [r["since_last"] for r in rows if not r["touching"]]
    timed = [s for s in blind if s is not None]
    med = (f", last touched a median {float(np.median(timed)):.2f} s before" if timed
           else "")
    return (f"{len(rows)} collisions; first torso point: "
            + ", ".join(f"{k} {v}" for k, v in by.most_common())
            + f"; an antenna touching at the collision in {len(rows) - len(blind)}; "
            f"none touching in {len(blind)}{med}, never touched before in "
            f"{len(blind) - len(timed)}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("genome", type=Path)
    p.add_argument("--experiment", type=Path, required=True)
    p.add_argument("--envs", default="training",
                   help="'training' (the experiment's arenas) or an arena file")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    p.add_argument("--seeds", type=int, nargs="+", default=list(range(1001, 1011)))
    args = p.parse_args(argv)
    from sgoce_dist.config import load_experiment, parse_sets
    from sgoce_dist.core.experiment import ExperimentError, with_overrides
    from sgoce_dist.core.grammar import GrammarError, parse_genome
    from sgoce_dist.tools.cli_test import read_arenas

    try:
        exp = load_experiment(args.experiment, parse_sets(args.set) if args.set else None)
        if args.envs != "training":
            arenas, duration = read_arenas(Path(args.envs))
            exp = with_overrides(exp, {"evaluator": {"environments": arenas} | (
                {"duration_cycles": duration} if duration else {})})
        genome = parse_genome(args.genome.read_text())
    except (ExperimentError, GrammarError, OSError, ValueError) as exc:
        print(f"collision_probe: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    rows = probe(exp, genome, args.seeds)
    for r in rows:
        last = "never" if r["since_last"] is None else f"{r['since_last']:.2f} s before"
        first = "" if r["since_first"] is None else f", first {r['since_first']:.2f} s before"
        print(f"seed {r['seed']} {r['arena']}: collided at {r['t']:.2f} s, "
              f"{', '.join(r['parts'])}; antenna touching: {'yes' if r['touching'] else 'no'}"
              f"; last touch {last}{first}")
    print(summary(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
