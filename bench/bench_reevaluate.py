"""Re-evaluation on a noisy toy problem: does selecting on means give a better champion
than selecting on single draws, for the same number of evaluations?

True fitness = the sum of a GRAM1 tree's SETBIAS parameters (instant); each evaluation
adds Gaussian noise of sd ``--noise`` drawn from the evaluation's seed. For each
``reevaluate`` p and seed, one ordered run of ``--budget`` events (N = ``--pop``); prints
the champion's logged fitness, its true fitness (noise-free) and how many evaluations
its fitness is the mean of, and the mean true fitness of the final population's 10 best
by their (noisy) fitness (with ``--prior-evals k``, by the shrunk means the tournaments
compare). ``--confirm-top q`` values are tried with every p (``EAConfig.confirm_top``:
a ring's top q re-evaluated until they hold ``min-evals`` draws). Means and ranges over
the seeds.

``--kind ceiling`` models the obstacle stage instead, where every pass scores about the
same whatever the genome: an evaluation scores min(b + noise, ``--ceiling``), b the bias
sum, and the true fitness printed is the share of evaluations that reach the ceiling,
Φ((b − ceiling) / sd). One lucky draw of a genome that passes one time in ten scores
like the best.

    .venv/bin/python bench/bench_reevaluate.py [--kind gauss|ceiling] [--ceiling 28]
        [--noise 2] [--budget 4000] [--pop 50]
        [--p 0 0.1 0.2 0.4] [--min-evals 2 4] [--prior-evals 0 2] [--confirm-top 0 0.1]
        [--seeds 0 1 2 3 4]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from sgoce_dist.core.evolve import EAConfig, EvalResult, EvalTask, Evolver
from sgoce_dist.core.grammar import GRAM1
from sgoce_dist.core.operators import GenomeSpec
from sgoce_dist.core.population import shrunk
from sgoce_dist.core.tree import Genome


def bias_sum(genome: Genome) -> float:
    t = genome.subprograms[0]
    return float(sum(p[0] for op, p in zip(t.ops, t.params, strict=True) if op == "SETBIAS"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--kind", choices=("gauss", "ceiling"), default="gauss")
    ap.add_argument("--ceiling", type=float, default=28.0)
    ap.add_argument("--noise", type=float, default=2.0)
    ap.add_argument("--budget", type=int, default=4000)
    ap.add_argument("--pop", type=int, default=50)
    ap.add_argument("--p", type=float, nargs="+", default=[0.0, 0.1, 0.2, 0.4])
    ap.add_argument("--min-evals", type=int, nargs="+", default=[2],
                    help="champion_min_evals values tried with each p > 0")
    ap.add_argument("--prior-evals", type=float, nargs="+", default=[0.0],
                    help="EAConfig.prior_evals values tried with each p > 0")
    ap.add_argument("--confirm-top", type=float, nargs="+", default=[0.0],
                    help="EAConfig.confirm_top values tried with each p")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    args = ap.parse_args()
    spec = GenomeSpec.single(GRAM1)

    def true_fitness(genome: Genome) -> float:
        if args.kind == "gauss":
            return bias_sum(genome)
        z = (bias_sum(genome) - args.ceiling) / args.noise
        return 0.5 * (1.0 + math.erf(z / math.sqrt(2.0)))

    def noisy(task: EvalTask) -> EvalResult:
        f = bias_sum(task.genome) + float(np.random.default_rng(task.seed).normal(0.0, args.noise))
        return EvalResult(f if args.kind == "gauss" else min(f, args.ceiling))

    print(f"{args.kind} noise {args.noise}, budget {args.budget}, N {args.pop}, "
          f"seeds {args.seeds}")
    print(f"{'p':>5} {'q':>4} {'min':>3} {'k':>4} {'champion logged':>16} "
          f"{'champion true':>14} {'its evals':>9} {'top-10 true':>12} {'final best true':>12}"
          f" {'offspring':>9}")
    grid = [(p, c, m, k) for p in args.p for c in args.confirm_top
            for m in (args.min_evals if p or c else [1])
            for k in (args.prior_evals if p else [0.0])]
    for p, c, m, k in grid:
        rows = []
        for seed in args.seeds:
            cfg = EAConfig(pop_size=args.pop, reevaluate=p, champion_min_evals=m,
                           prior_evals=k, confirm_top=c)
            ev = Evolver(cfg, spec, seed, args.budget)
            bred = 0
            while not ev.done:
                t = ev.ask()
                bred += sum(e["type"] in ("replace", "discard")
                            for e in ev.tell(t.eval_id, noisy(t)))
            g, f = ev.champion()
            ring = ev.rings[0]
            med = float(np.median(ring.fitness))
            top = sorted(range(ring.size), key=lambda i: -shrunk(
                ring.fitness[i], ring.evaluations[i], med, k))[:10]
            ok = [i for i in range(ring.size) if ring.evaluations[i] >= m] or range(ring.size)
            now = max(ok, key=lambda i: ring.fitness[i])
            rows.append((f, true_fitness(g), ev.champion_evaluations(),
                         np.mean([true_fitness(ring.genomes[i]) for i in top]),
                         true_fitness(ring.genomes[now]), bred))
        a = np.asarray(rows)
        f = [f"{a[:, c].mean():.2f} ({a[:, c].min():.2f}-{a[:, c].max():.2f})"
             for c in range(5)]
        print(f"{p:>5} {c:>4g} {m:>3} {k:>4g} {f[0]:>16} {f[1]:>14} {a[:, 2].mean():>9.1f} "
              f"{f[3]:>12} {f[4]:>12} {a[:, 5].mean():>9.0f}")


if __name__ == "__main__":
    main()
