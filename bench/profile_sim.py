"""Where the time of a batch of locomotion evaluations goes. Prints the breakdown.

Usage: .venv/bin/python bench/profile_sim.py [--profile fast] [--batch 32] [--cycles 1000]

The batch is the hand-written tripod plus random GRAM1 genomes of the locomotion setup
(seeded), evaluated by ``evaluate_batch`` in one thread. Parts are timed by wrapping
the functions the loop calls (so each call pays a wrapper of ~0.2 us): MuJoCo's
``mj_step``, the CTRNN step, the sensory channels, and the per-network result (stability,
speed and fitness from the recorded rows); "loop overhead" is what is left of the wall
time. MuJoCo's own split of ``mj_step`` (collision, constraint solver, ...) comes from
its internal timers (``mjcb_time``) in a second, separate run, and is scaled to the
physics time of the first.
"""

from __future__ import annotations

import argparse
import importlib
import time

import mujoco
import numpy as np

from sgoce_dist.config import load_experiment
from sgoce_dist.core.ctrnn import CTRNN
from sgoce_dist.core.runner import experiment_spec
from sgoce_dist.sim.environment import Environment
from sgoce_dist.sim.profiles import profile_config
from sgoce_dist.sim.reference import tripod_cpg
from sgoce_dist.sim.schedule import InputSchedule

loop = importlib.import_module("sgoce_dist.sim.loop")
evaluate = importlib.import_module("sgoce_dist.sim.evaluate")
T = mujoco.mjtTimer
PARTS = {  # MuJoCo timer -> label (stage timers; POS_* are inside POSITION)
    T.mjTIMER_POS_KINEMATICS: "kinematics", T.mjTIMER_POS_INERTIA: "inertia",
    T.mjTIMER_POS_COLLISION: "collision (broad+narrow)", T.mjTIMER_POS_MAKE:
    "constraint rows", T.mjTIMER_POS_PROJECT: "constraint projection",
    T.mjTIMER_VELOCITY: "velocity stage", T.mjTIMER_ACTUATION: "actuation",
    T.mjTIMER_CONSTRAINT: "constraint solver", T.mjTIMER_ADVANCE: "integration",
}


def timed(acc: dict, key: str, fn):
    def wrapper(*a, **k):
        t = time.perf_counter()
        try:
            return fn(*a, **k)
        finally:
            acc[key] = acc.get(key, 0.0) + time.perf_counter() - t
    return wrapper


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--profile", default="fast")
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--cycles", type=int, default=1000)
    a = ap.parse_args()
    spec = experiment_spec(load_experiment("experiments/locomotion.toml", {}))
    rng = np.random.Generator(np.random.PCG64(1))
    nets = [tripod_cpg()] + [spec.develop(spec.genome_spec.random_genome(rng)).network
                             for _ in range(a.batch - 1)]
    cfg = profile_config(a.profile, noise=0.1)
    env, sched, seeds = Environment(), InputSchedule(), list(range(a.batch))
    evaluate.evaluate_batch(nets, env, sched, 20, seeds, cfg)  # warm caches

    acc: dict[str, float] = {}
    real = (mujoco.mj_step, CTRNN.step, loop.channels, evaluate._result)
    mujoco.mj_step = timed(acc, "physics (mj_step)", real[0])
    CTRNN.step = timed(acc, "CTRNN step", real[1])
    loop.channels = timed(acc, "sensory channels", real[2])
    evaluate._result = timed(acc, "results (stability, fitness, trace)", real[3])
    try:
        t0 = time.perf_counter()
        evaluate.evaluate_batch(nets, env, sched, a.cycles, seeds, cfg)
        wall = time.perf_counter() - t0
    finally:
        mujoco.mj_step, CTRNN.step, loop.channels, evaluate._result = real
    acc["loop overhead (Python, numpy glue)"] = wall - sum(acc.values())

    datas = []
    start = evaluate._start
    evaluate._start = lambda *x: datas.append(start(*x)) or datas[-1]
    mujoco.set_mjcb_time(time.perf_counter)
    try:
        evaluate.evaluate_batch(nets, env, sched, a.cycles, seeds, cfg)
    finally:
        mujoco.set_mjcb_time(None)
        evaluate._start = start
    step_t = sum(d.timer[T.mjTIMER_STEP].duration for d in datas)
    parts = {lab: sum(d.timer[k].duration for d in datas) / step_t for k, lab in PARTS.items()}
    parts["other (sensors, passive, checks)"] = 1.0 - sum(parts.values())

    n_steps = a.batch * a.cycles * cfg.substeps
    print(f"profile {a.profile}: {cfg.body.timestep * 1e3:g} ms x {cfg.substeps} substeps; "
          f"batch {a.batch} x {a.cycles} cycles = {n_steps} physics steps; wall {wall:.2f} s "
          f"({a.batch / wall:.2f} evaluations/s)")
    phys = acc["physics (mj_step)"]
    for k, v in sorted(acc.items(), key=lambda kv: -kv[1]):
        print(f"  {k:38s} {v:7.3f} s  {100 * v / wall:5.1f} %")
        if k.startswith("physics"):
            for lab, f in sorted(parts.items(), key=lambda kv: -kv[1]):
                print(f"      {lab:34s} {f * phys:7.3f} s  {100 * f * phys / wall:5.1f} %")
    print(f"  physics per step {phys / n_steps * 1e6:.2f} us")


if __name__ == "__main__":
    main()
