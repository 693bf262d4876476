"""Benchmark: development of random GRAM1 genomes on the Figure-1 locomotion setup.

Usage: ``.venv/bin/python bench/bench_development.py [--n 1000] [--seed 0] [--repeat 3]``

Prints ms/genome (best of ``--repeat`` passes over freshly built genomes, so no compiled
block is reused across passes; pruning on) and the
mean network sizes before / after pruning. Target: <= 1 ms per genome.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from sgoce_dist.core.development import develop
from sgoce_dist.core.setups import locomotion_setup


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    setup, template = locomotion_setup()
    develop(template.random_genome(np.random.default_rng(args.seed + 1)), setup)  # setup cache
    best = float("inf")
    devs = []
    for _ in range(args.repeat):
        # fresh tree objects every pass (same content): development caches compiled blocks
        # on the trees, and a new offspring's evolved tree is always cold
        rng = np.random.default_rng(args.seed)
        genomes = [template.random_genome(rng) for _ in range(args.n)]
        t0 = time.perf_counter()
        devs = [develop(g, setup) for g in genomes]
        best = min(best, time.perf_counter() - t0)
    s = np.array([[d.sizes.interneurons_before, d.sizes.connections_before,
                   d.sizes.interneurons_after, d.sizes.connections_after] for d in devs])
    outcomes = {o: sum(d.outcome == o for d in devs) for o in {d.outcome for d in devs}}
    print(f"development: {1e3 * best / args.n:.3f} ms/genome over {args.n} random GRAM1 "
          f"genomes (best of {args.repeat})")
    print(f"before pruning: {s[:, 0].mean():.1f} interneurons, {s[:, 1].mean():.1f} "
          f"connections (max {s[:, 0].max()}, {s[:, 1].max()})")
    print(f"after pruning:  {s[:, 2].mean():.1f} interneurons, {s[:, 3].mean():.1f} "
          f"connections (max {s[:, 2].max()}, {s[:, 3].max()})")
    print(f"steps: {np.mean([d.steps for d in devs]):.2f}; outcomes: {outcomes}")


if __name__ == "__main__":
    main()
