"""Phases 2 and 3 of the transient-stimuli evaluation: eight networks, each with its own
stimulus times, in one batch (one schedule per network) against one at a time, as before.
``python bench/bench_switch_batch.py``: prints three alternating pairs and their ratio."""

import time

from sgoce_dist.sim.environment import Environment
from sgoce_dist.sim.evaluate import SimConfig, evaluate_batch
from sgoce_dist.sim.reference import tripod_cpg
from sgoce_dist.sim.switch import schedules


def main() -> None:
    nets, cfg, env = [tripod_cpg()] * 8, SimConfig(noise=0.1), Environment()
    sch = [schedules(200 + 20 * i, 400 + 20 * i, 20)[2] for i in range(8)]
    for _ in range(3):
        t = time.perf_counter()
        evaluate_batch(nets, env, sch, 1000, list(range(8)), cfg)
        a = time.perf_counter() - t
        t = time.perf_counter()
        for i in range(8):
            evaluate_batch([nets[i]], env, sch[i], 1000, [i], cfg)
        b = time.perf_counter() - t
        print(f"batched {a:.2f} s, one at a time {b:.2f} s, ratio {b / a:.2f}")


if __name__ == "__main__":
    main()
