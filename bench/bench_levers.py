"""Solver and model levers, each on its own, against a physics profile. Prints the figures.

Usage: .venv/bin/python bench/bench_levers.py [--profile fast] [--genomes 64] [--repeats 2]

A batch of random GRAM1 genomes of the locomotion setup plus the hand-written tripod is
evaluated (batches of 16, one thread, noise 0.1) under the profile and under each lever
applied to the compiled model's options. Per lever: evaluations/s and its ratio to the
profile (best of ``repeats``, measured in this run), Spearman's rho of fitness against
the profile, and the tripod's distance. Profile-level levers (timestep, contact time
constants) are measured with selection on the fixed panel by ``bench/bench_fidelity.py``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_fidelity import spearman  # noqa: E402

from sgoce_dist.config import load_experiment  # noqa: E402
from sgoce_dist.core.runner import experiment_spec  # noqa: E402
from sgoce_dist.sim.environment import Environment  # noqa: E402
from sgoce_dist.sim.model import SensorLayout, build_spec  # noqa: E402
from sgoce_dist.sim.profiles import profile_config  # noqa: E402
from sgoce_dist.sim.reference import tripod_cpg  # noqa: E402
from sgoce_dist.sim.schedule import InputSchedule  # noqa: E402

evaluate = importlib.import_module("sgoce_dist.sim.evaluate")
D, I = mujoco.mjtDisableBit, mujoco.mjtIntegrator


def opt(**kw):
    def tweak(m: mujoco.MjModel) -> None:
        for k, v in kw.items():
            setattr(m.opt, k, v)
    return tweak


def flag(bit, on: bool):
    def tweak(m: mujoco.MjModel) -> None:
        m.opt.disableflags = (m.opt.disableflags | int(bit)) if on else (
            m.opt.disableflags & ~int(bit))
    return tweak


def ground_pairs_only(m: mujoco.MjModel) -> None:
    """Feet and torso collide with the ground only (not with each other)."""
    for i in range(m.ngeom):
        if m.geom(i).name == "ground":
            m.geom_contype[i], m.geom_conaffinity[i] = 1, 2
        elif m.geom_contype[i]:
            m.geom_contype[i], m.geom_conaffinity[i] = 2, 1


def arena(nbytes: int):
    """A spec lever: the MjData arena size (MuJoCo's default here: 14 MB)."""
    def tweak(spec: mujoco.MjSpec) -> None:
        spec.memory = nbytes
    return tweak


SPEC_LEVERS = {"MjData arena 64 kB": arena(1 << 16)}
LEVERS = {
    "Newton, tolerance 1e-6": opt(tolerance=1e-6),
    "Newton, tolerance 1e-4": opt(tolerance=1e-4),
    "Newton, 5 iterations": opt(iterations=5),
    "line search 10 iterations": opt(ls_iterations=10),
    "CG solver": opt(solver=mujoco.mjtSolver.mjSOL_CG),
    "PGS solver": opt(solver=mujoco.mjtSolver.mjSOL_PGS),
    "elliptic friction cone": opt(cone=mujoco.mjtCone.mjCONE_ELLIPTIC),
    "Euler integrator": opt(integrator=I.mjINT_EULER),
    "warmstart on": flag(D.mjDSBL_WARMSTART, False),
    "contact pairs: ground only": ground_pairs_only,
    "sensors off (timing only)": flag(D.mjDSBL_SENSOR, True),
}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--profile", default="fast")
    ap.add_argument("--genomes", type=int, default=64)
    ap.add_argument("--repeats", type=int, default=2)
    a = ap.parse_args()
    spec = experiment_spec(load_experiment("experiments/locomotion.toml", {}))
    rng = np.random.Generator(np.random.PCG64(1))
    nets = [tripod_cpg()] + [spec.develop(spec.genome_spec.random_genome(rng)).network
                             for _ in range(a.genomes - 1)]
    cfg = profile_config(a.profile, noise=0.1)
    env, sched = Environment(), InputSchedule()
    real = evaluate.compiled

    def run(tweak, spec_tweak=None) -> tuple[np.ndarray, float, float]:
        sp = build_spec(env, cfg.body)
        if spec_tweak:
            spec_tweak(sp)
        m = sp.compile()
        tweak(m)
        lay = SensorLayout.of(m)
        evaluate.compiled = lambda e, b: (m, lay)
        best, res = float("inf"), []
        try:
            for _ in range(a.repeats):
                t, res = time.perf_counter(), []
                for i in range(0, len(nets), 16):
                    res += evaluate.evaluate_batch(nets[i:i + 16], env, sched, 1000,
                                                   list(range(i, i + len(nets[i:i + 16]))),
                                                   cfg)
                best = min(best, time.perf_counter() - t)
        finally:
            evaluate.compiled = real
        return np.array([r.total for r in res]), len(nets) / best, res[0].trace.distance

    base, r0, d0 = run(lambda m: None)
    print(f"profile {a.profile}: {r0:.2f} evaluations/s ({len(nets)} networks, batches of 16, "
          f"best of {a.repeats}); tripod {d0:.3f} m")
    levers = [(n, t, None) for n, t in LEVERS.items()] + [
        (n, lambda m: None, t) for n, t in SPEC_LEVERS.items()]
    for name, tweak, spec_tweak in levers:
        f, r, d = run(tweak, spec_tweak)
        rho = spearman(base, f) if np.ptp(f) > 0 else float("nan")
        print(f"  {name:28s} {r:6.2f}/s  x{r / r0:.3f}  rho {rho:.4f}  "
              f"tripod {d:.3f} m", flush=True)


if __name__ == "__main__":
    main()
