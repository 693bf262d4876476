"""How well the physics-free leg model (``sgoce_dist/core/legloop.py``) follows MuJoCo.

Each walker runs in the real closed loop (``experiments/locomotion_stable.toml``, slung
body, ``fast`` physics, noise seed 1001); every cycle the swing angles and the PS/RS
controls are recorded. The leg model is then fed those controls and its angles are
compared with the simulated ones, after the first 2 s, for several time constants:
RMS error (normalised angle units, the sensor's [0, 1]) and the mean per-leg correlation.

    .venv/bin/python experiments/leg_model.py [GENOME ...] [--tau-cycles 1 2 3 5]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = ("experiments/champions/locomotion_seed3.genome",
           "experiments/champions/locomotion_stance_seed1.genome",
           "experiments/champions/locomotion_seed1.genome",
           "experiments/champions/locomotion_seed4.genome",
           "experiments/champions/locomotion_seed0.genome")


def main() -> None:
    from sgoce_dist.config import load_experiment
    from sgoce_dist.core.grammar import parse_genome
    from sgoce_dist.core.legloop import LegLoop
    from sgoce_dist.core.runner import experiment_spec
    from sgoce_dist.sim.environment import Environment
    from sgoce_dist.sim.evaluate import evaluate_batch
    from sgoce_dist.sim.model import LEGS
    from sgoce_dist.sim.reference import tripod_cpg
    from sgoce_dist.sim.runner import sim_plan

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("genomes", nargs="*", default=list(DEFAULT))
    p.add_argument("--tau-cycles", type=float, nargs="+", default=[1.0, 2.0, 3.0, 5.0])
    p.add_argument("--seed", type=int, default=1001)
    a = p.parse_args()
    d = load_experiment(ROOT / "experiments" / "locomotion_stable.toml", {})
    plan, spec_of = sim_plan(d), experiment_spec(d)
    rng = plan.config.body.swing_range
    walkers = [("hand-written tripod", tripod_cpg())] + [
        (Path(g).stem, spec_of.develop(parse_genome((ROOT / g).read_text())).network)
        for g in a.genomes]
    print(f"{'walker':28} {'tau (cycles)':>12} {'rmse':>6} {'corr':>6}  angle range")
    for name, spec in walkers:
        rows = []

        def observe(data, rows=rows):
            ctrl = {data.model.actuator(i).name: data.ctrl[i] for i in range(data.model.nu)}
            rows.append(([data.joint(f"swing.{g}").qpos[0] for g in LEGS],
                         [ctrl[f"{m}.{g}"] for g in LEGS for m in ("PS", "RS")]))

        evaluate_batch([spec], Environment(), plan.schedule, plan.duration, [a.seed],
                       plan.config, observer=observe)
        x = (np.array([r[0] for r in rows]) + rng) / (2 * rng)
        u = np.array([r[1] for r in rows])         # columns PS.L1, RS.L1, PS.L2, ...
        pairs = tuple((2 * i, 2 * i + 1) for i in range(len(LEGS)))
        keep = slice(200, None)
        for tc in a.tau_cycles:
            model = LegLoop(np.arange(len(LEGS)), pairs, min(0.5, 1.0 / tc))
            xm, cur = [list(x[0])], list(x[0])
            for t in range(1, len(x)):
                cur = model.advance(cur, u[t])
                xm.append(cur)
            xm = np.array(xm)
            err = float(np.sqrt(np.mean((xm[keep] - x[keep]) ** 2)))
            corr = [np.corrcoef(xm[keep, i], x[keep, i])[0, 1] for i in range(len(LEGS))
                    if x[keep, i].std() > 1e-9 and xm[keep, i].std() > 1e-9]
            c = float(np.mean(corr)) if corr else float("nan")
            print(f"{name:28} {tc:12g} {err:6.3f} {c:6.3f}  "
                  f"{x[keep].min():.2f}-{x[keep].max():.2f}", flush=True)


if __name__ == "__main__":
    main()
