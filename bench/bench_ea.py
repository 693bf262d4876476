"""Throughput of the EA's ask/tell loop with a null (instant) evaluator.

Prints offspring events/s for GRAM1 genomes (one evolved subprogram, ~70 nodes) with
W = 1 (sequential) and W = 64 (results told in reverse order within each window).

    .venv/bin/python bench/bench_ea.py [--events 20000] [--profile]
"""

from __future__ import annotations

import argparse
import time

from sgoce_dist.core.evolve import EAConfig, EvalResult, Evolver
from sgoce_dist.core.grammar import GRAM1
from sgoce_dist.core.operators import GenomeSpec


def null_fitness(task) -> EvalResult:
    """Instant evaluation: fitness = sum of the evolved tree's SETBIAS parameters."""
    t = task.genome.subprograms[0]
    return EvalResult(sum(p[0] for op, p in zip(t.ops, t.params, strict=True)
                          if op == "SETBIAS"))


def run(window: int, events: int, seed: int = 1) -> tuple[float, float, str]:
    spec = GenomeSpec.single(GRAM1)
    ev = Evolver(EAConfig(window=window), spec, seed, events)
    # initial population (not timed)
    while ev.integrated < ev.n_initial:
        batch = []
        while (t := ev.ask()) is not None:
            batch.append(t)
        for t in batch:
            ev.tell(t.eval_id, null_fitness(t))
    results = {}
    t0 = time.perf_counter()
    eval_time = 0.0
    while not ev.done:
        batch = []
        while (t := ev.ask()) is not None:
            batch.append(t)
        e0 = time.perf_counter()
        for t in batch:
            results[t.eval_id] = null_fitness(t)
        eval_time += time.perf_counter() - e0
        for t in reversed(batch):  # worst arrival order for the reorder buffer
            ev.tell(t.eval_id, results.pop(t.eval_id))
    dt = time.perf_counter() - t0 - eval_time
    return events / dt, dt / events * 1e6, ev.state_digest()[:12]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--events", type=int, default=20000)
    ap.add_argument("--profile", action="store_true")
    args = ap.parse_args()
    if args.profile:
        import cProfile
        import pstats
        cProfile.runctx("run(1, args.events)", globals(), {"run": run, "args": args},
                        "/tmp/bench_ea.prof")
        pstats.Stats("/tmp/bench_ea.prof").sort_stats("cumulative").print_stats(25)
        return
    for w in (1, 64):
        rate, us, dig = run(w, args.events)
        print(f"GRAM1 W={w:<3d} {args.events} offspring events: {rate:8.0f} events/s "
              f"({us:6.1f} us/event ask+tell, null evaluator excluded) digest {dig}")


if __name__ == "__main__":
    main()
