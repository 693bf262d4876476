"""Compare the body models on the hand-written tripod and on committed champions.

For each body model (``upright``, ``slung``; ``sgoce_dist/sim/profiles.py``) and each
walker, re-simulate on fresh noise seeds with the paper's locomotion experiment
(``experiments/locomotion.toml``, ``fast`` profile unless ``--profile``) and print
distance, stable fraction, falls and gait class. The walkers: the hand-written tripod
CPG (``sim/reference.py``) and the genome files given (default: the leaping and
bounding champions evolved on the upright body, in ``docs/figures/``).

    .venv/bin/python experiments/body_models.py [--seeds 1001 1002 1003] [GENOME ...]
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEFAULT = ("docs/figures/locomotion_seed0_20k_champion.genome",
           "docs/figures/locomotion_seed0_20k_fast_champion.genome",
           "docs/figures/locomotion_seed0_100k_fast_champion.genome")


def main() -> None:
    from sgoce_dist.config import load_experiment
    from sgoce_dist.core.grammar import parse_genome
    from sgoce_dist.sim import gait
    from sgoce_dist.sim.environment import Environment
    from sgoce_dist.sim.evaluate import evaluate
    from sgoce_dist.sim.profiles import BODY_MODELS
    from sgoce_dist.sim.reference import tripod_cpg
    from sgoce_dist.sim.resim import resimulate, trace_of
    from sgoce_dist.sim.runner import sim_plan

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("genomes", nargs="*", default=list(DEFAULT))
    p.add_argument("--seeds", type=int, nargs="+", default=[1001, 1002, 1003])
    p.add_argument("--profile", default="fast")
    p.add_argument("--models", nargs="+", default=sorted(BODY_MODELS, reverse=True))
    a = p.parse_args()
    print(f"{'body':8} {'walker':45} {'seed':>5} {'x (m)':>6} {'stable':>6} {'falls':>5}  class")
    for model in a.models:
        d = load_experiment(ROOT / "experiments" / "locomotion.toml",
                            {"evaluator": {"body_model": model, "profile": a.profile}})
        plan = sim_plan(d)
        walkers = [("hand-written tripod", None)] + [
            (g, parse_genome((ROOT / g).read_text())) for g in a.genomes]
        for name, genome in walkers:
            for s in a.seeds:
                if genome is None:
                    cfg = dataclasses.replace(plan.config)
                    tr = evaluate(tripod_cpg(), Environment(), plan.schedule, plan.duration,
                                  s, cfg).trace
                else:
                    tr = trace_of(resimulate(d, genome, s, poses=False)["envs"][0])
                st, gc = gait.analyse(tr), gait.classify(tr)
                print(f"{model:8} {Path(name).name:45} {s:5d} {st.distance:6.2f} "
                      f"{st.stable_fraction:6.2f} {st.falls:5d}  {gc.label}", flush=True)


if __name__ == "__main__":
    main()
