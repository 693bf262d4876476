"""Benchmark of the batched CTRNN (a script, not a test): prints steps/s.

Usage: ``python bench/bench_ctrnn.py [--seconds S] [--batch B] [--noise D]``

Figures: one network of 50 neurons / 200 connections (+ 12 inputs, 18 motors) stepped
alone; a batch of B (64) such networks stepped together; the ratio of the batch's
network-steps/s to the single network's steps/s.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from sgoce_dist.core.ctrnn import CTRNN
from sgoce_dist.core.network import NetworkSpec


def random_spec(rng: np.random.Generator, n: int = 50, n_in: int = 12, n_conn: int = 200,
                n_mot: int = 18) -> NetworkSpec:
    """A random network of the benchmark's size."""
    return NetworkSpec(
        tau=rng.uniform(0.05, 2.0, n), bias=rng.normal(0.0, 1.0, n),
        pre=rng.integers(0, n + n_in, n_conn), post=rng.integers(0, n, n_conn),
        weight=rng.normal(0.0, 2.0, n_conn), input_names=tuple(f"in{i}" for i in range(n_in)),
        motor_names=tuple(f"m{i}" for i in range(n_mot)), motor_index=np.arange(n_mot))


def steps_per_second(net: CTRNN, seconds: float) -> float:
    """Control steps per second of ``net`` (each step advances the whole batch)."""
    rng = np.random.default_rng(0)
    inputs = rng.uniform(0.0, 1.0, (net.batch_size, net.max_inputs))
    out = np.zeros((net.batch_size, net.max_motors))
    for _ in range(200):  # warm-up
        net.step(inputs, out=out)
    n, t0 = 0, time.perf_counter()
    while True:
        for _ in range(500):
            net.step(inputs, out=out)
        n += 500
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return n / dt


def main() -> None:
    """Run the benchmark and print its figures."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--noise", type=float, default=0.1)
    args = ap.parse_args()
    rng = np.random.default_rng(1)
    specs = [random_spec(rng) for _ in range(args.batch)]
    single = steps_per_second(CTRNN(specs[:1], 0.01, args.noise, [0]), args.seconds)
    batch = steps_per_second(CTRNN(specs, 0.01, args.noise, list(range(args.batch))),
                             args.seconds)
    print(f"CTRNN benchmark (50 neurons, 200 connections, 12 inputs, 18 motors, "
          f"noise delta={args.noise})")
    print(f"  single network : {single:12,.0f} steps/s  ({1e6 / single:7.2f} us/step)")
    print(f"  batch of {args.batch:<5d}  : {batch:12,.0f} batch-steps/s "
          f"({1e6 / batch:7.2f} us/step) = {batch * args.batch:12,.0f} network-steps/s")
    print(f"  ratio batch network-steps/s / single steps/s: {batch * args.batch / single:.1f}x")


if __name__ == "__main__":
    main()
