"""Re-evaluate `sgoce demo` champions on fresh noise seeds, and in the simulator.

    python experiments/demo_robustness.py runs/demo50k/seed0 runs/demo50k/seed1 ...

Per run directory (as written by ``sgoce demo``): the first successful event, the
champion's fitness, its success rate and mean/min total over 20 fresh noise seeds
(1000-1019), its correlations and sizes; with ``--physics`` also the champion dropped
unchanged into ``experiments/locomotion.toml`` (x, distance, stable fraction, falls and
tripod score over 10 s).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from sgoce_dist.config import load_experiment
from sgoce_dist.core.grammar import parse_genome
from sgoce_dist.core.runner import evaluate_genome

ROOT = Path(__file__).resolve().parent


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", help="sgoce demo output directories")
    p.add_argument("--experiment", default=str(ROOT / "demo_oscillation.toml"))
    p.add_argument("--seeds", type=int, default=20, help="fresh noise seeds (from 1000)")
    p.add_argument("--physics", action="store_true", help="also run the MuJoCo locomotion")
    args = p.parse_args()
    d = load_experiment(args.experiment)
    loco = load_experiment(ROOT / "locomotion.toml") if args.physics else None
    for run in map(Path, args.runs):
        g = parse_genome((run / "champion.genome").read_text())
        sm = json.loads((run / "summary.json").read_text())
        rs = [evaluate_genome(d, g, k) for k in range(1000, 1000 + args.seeds)]
        tot = [r.fitness for r in rs]
        t = sm["terms"]
        print(f"{run}: first success at event {sm['first_success_event']}, champion "
              f"{sm['fitness']:.4f}; fresh seeds: success {sum(r.terms['success'] for r in rs):.0f}"
              f"/{len(rs)}, total mean {np.mean(tot):.3f} min {min(tot):.3f}; corr within "
              f"{t['corr_within']:.3f} between {t['corr_between']:.3f} PS/RS "
              f"{t['corr_ps_rs']:.3f}, min cycles {t['min_cycles']:.1f}; "
              f"{sm['sizes']['interneurons_after']} interneurons, "
              f"{sm['sizes']['connections_after']} connections")
        if loco is not None:
            from sgoce_dist.sim.gait import analyse
            from sgoce_dist.sim.runner import simulate_genomes

            res = simulate_genomes(loco, [g], [0])[0][0]
            s = analyse(res.trace)
            print(f"  physics: x {res.terms['x']:+.3f} m, distance {s.distance:.3f} m, "
                  f"stable {s.stable_fraction:.2f}, falls {s.falls}, tripod {s.tripod:.2f}")


if __name__ == "__main__":
    main()
