"""Benchmarks of the closed-loop SWAN evaluation. Prints ratios measured in one run.

Usage: .venv/bin/python bench/bench_sim.py [--cycles 1000] [--batch 16] [--repeats 3]

For the ``reference`` (2 ms x 5) and the ``fast`` (5 ms x 2, the default) physics
profiles (:mod:`sgoce_dist.sim.profiles`), in the same process:

1. closed-loop physics steps/s versus MuJoCo's open-loop ``mujoco.rollout`` on the same
   model, the same number of steps and the *same* control sequence (recorded from the
   closed loop, so contacts and solver work are identical), single thread;
2. evaluations/s per core (single and batched), and fast / reference;
3. cost growth with network size (20, 50, 200 neurons), fast profile.
Timings are best-of-``repeats`` (the machine may be shared).
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np
from mujoco import rollout

from sgoce_dist.sim.environment import Environment
from sgoce_dist.sim.evaluate import SimConfig, _start, compiled, evaluate, evaluate_batch
from sgoce_dist.sim.profiles import profile_config
from sgoce_dist.sim.reference import sized_network, tripod_cpg
from sgoce_dist.sim.schedule import InputSchedule


def best(fn, repeats: int) -> float:
    """Best wall time of ``repeats`` calls of ``fn``."""
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return min(out)


def recorded_controls(env: Environment, cfg: SimConfig, cycles: int) -> np.ndarray:
    """The ctrl sequence the reference tripod produces in closed loop, per physics step."""
    from sgoce_dist.core.ctrnn import CTRNN
    from sgoce_dist.sim.sensing import CHANNEL_INDEX, CHANNELS, Frame, channels

    model, lay = compiled(env, cfg.body)
    d = _start(model, env, cfg.body)
    spec = tripod_cpg()
    net = CTRNN([spec], cfg.neural_dt)
    sd = d.sensordata[None].copy()
    fr = Frame(sd, lay, cfg.body, cfg.contact_threshold, cfg.leg_up_height)
    ch = np.zeros((1, len(CHANNELS)))
    idx = [CHANNEL_INDEX[n] for n in spec.input_names]
    act = [model.actuator(n).id for n in spec.motor_names]
    out = np.zeros((cycles, model.nu))
    for t in range(cycles):
        channels(fr, env, np.zeros(2), cfg.odour_ref, ch)
        d.ctrl[act] = net.step(ch[:, idx])[0]
        out[t] = d.ctrl
        mujoco.mj_step(model, d, nstep=cfg.substeps)
        sd[0] = d.sensordata
    return np.repeat(out, cfg.substeps, axis=0)


def measure(name: str, cfg: SimConfig, a: argparse.Namespace) -> dict:
    """Rollout and closed-loop rates of one profile (prints them, returns them)."""
    env, sched = Environment(), InputSchedule()
    model, _ = compiled(env, cfg.body)
    steps = a.cycles * cfg.substeps
    ctrl = recorded_controls(env, cfg, a.cycles)
    d = _start(model, env, cfg.body)
    spec_state = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros(mujoco.mj_stateSize(model, spec_state))
    mujoco.mj_getState(model, d, state, spec_state)
    batch_ctrl = np.repeat(ctrl[None], a.batch, axis=0)
    batch_state = np.repeat(state[None], a.batch, axis=0)
    rollout.rollout(model, d, state[None], ctrl[None])  # warm-up
    specs = [tripod_cpg()] * a.batch
    seeds = list(range(a.batch))
    t_roll = best(lambda: rollout.rollout(model, d, state[None], ctrl[None]), a.repeats)
    t_roll_b = best(lambda: rollout.rollout(model, d, batch_state, batch_ctrl), a.repeats)
    t_one = best(lambda: evaluate(tripod_cpg(), env, sched, a.cycles, 0, cfg), a.repeats)
    t_bat = best(lambda: evaluate_batch(specs, env, sched, a.cycles, seeds, cfg), a.repeats)
    r1, rb = steps / t_roll, a.batch * steps / t_roll_b
    c1, cb = steps / t_one, a.batch * steps / t_bat
    print(f"[{name}] {cfg.body.timestep * 1e3:g} ms x {cfg.substeps}: {steps} physics steps "
          f"({a.cycles} cycles), best of {a.repeats}, single thread; model nq={model.nq} "
          f"nv={model.nv} nu={model.nu}")
    print(f"  open-loop rollout, 1 trajectory       : {r1:10.0f} steps/s")
    print(f"  open-loop rollout, {a.batch} trajectories   : {rb:10.0f} steps/s")
    print(f"  closed-loop evaluate, 1 network       : {c1:10.0f} steps/s  ratio {c1 / r1:.3f}")
    print(f"  closed-loop evaluate_batch, {a.batch} nets  : {cb:10.0f} steps/s  "
          f"ratio {cb / rb:.3f} (vs batched rollout), {cb / r1:.3f} (vs 1 trajectory)")
    print(f"  evaluations/s per core ({a.cycles} cycles): single {1 / t_one:.2f}, "
          f"batched {a.batch / t_bat:.2f}")
    return {"single": 1 / t_one, "batched": a.batch / t_bat}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cycles", type=int, default=1000)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    ref = measure("reference", profile_config("reference"), a)
    fast = measure("fast", profile_config("fast"), a)
    print(f"fast / reference, evaluations/s per core: single x{fast['single'] / ref['single']:.2f}"
          f", batched x{fast['batched'] / ref['batched']:.2f}")
    env, sched, cfg = Environment(), InputSchedule(), profile_config("fast")
    seeds = list(range(a.batch))
    base = None
    for n in (20, 50, 200):
        nets = [sized_network(n, i) for i in range(a.batch)]
        t = best(lambda nets=nets: evaluate_batch(nets, env, sched, a.cycles, seeds, cfg),
                 a.repeats)
        base = base or t
        print(f"[fast] network size {n:4d} neurons, batch {a.batch}: {a.batch / t:6.2f} evals/s, "
              f"cost x{t / base:.2f} of 20 neurons")


if __name__ == "__main__":
    main()
