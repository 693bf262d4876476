"""Seconds per evaluation of a stage experiment (every arena, full duration) by batch size.

Usage: .venv/bin/python bench/bench_stage_eval.py [EXP.toml] [GENOME] [--batch 8 32]
       [--repeats 2]

Evaluates ``GENOME`` (default: the obstacle champion) ``B`` times in one batch, on noise
seeds 1..B, as a worker does with a request of ``B`` items, and prints the best of
``--repeats`` timings per batch size, with the fitnesses' digest (the same for every
tree that simulates the same thing: compare a worktree with ``PYTHONPATH=WORKTREE``).
Batches interleave, so a noisy host slows every size alike.
"""

from __future__ import annotations

import argparse
import hashlib
import struct
import time
from pathlib import Path

from sgoce_dist.config import load_experiment
from sgoce_dist.core.grammar import parse_genome
from sgoce_dist.sim.runner import evaluate_genomes


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("experiment", nargs="?", default="experiments/obstacle_avoidance_circles.toml")
    ap.add_argument("genome", nargs="?",
                    default="experiments/champions/obstacle_closest_seed0.genome")
    ap.add_argument("--batch", type=int, nargs="+", default=[8, 32])
    ap.add_argument("--repeats", type=int, default=2)
    a = ap.parse_args()
    exp = load_experiment(a.experiment, {})
    g = parse_genome(Path(a.genome).read_text())
    evaluate_genomes(exp, [g], [1])   # models compiled, caches warm
    best = {b: float("inf") for b in a.batch}
    digest = {}
    for _ in range(a.repeats):
        for b in a.batch:
            t = time.perf_counter()
            res = evaluate_genomes(exp, [g] * b, list(range(1, b + 1)))
            best[b] = min(best[b], time.perf_counter() - t)
            digest[b] = hashlib.sha256(b"".join(struct.pack("<d", r.fitness)
                                                for r in res)).hexdigest()[:12]
    for b in a.batch:
        print(f"batch {b:3d}: {best[b] / b:.3f} s per evaluation ({best[b]:.2f} s a batch), "
              f"fitness digest {digest[b]}")


if __name__ == "__main__":
    main()
