"""``sgoce demo``: evolve tripod oscillations in-process, without physics.

Runs the sequential driver :func:`sgoce_dist.core.evolve.evolve` (the same decisions
as the distributed runtime in ordered mode with W = 1) on
``experiments/demo_oscillation.toml`` (or another experiment with an ``oscillation``
evaluator), shows a progress line and writes the champion's genome and network.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from .config import load_experiment
from .core.evolve import EvalTask, evolve
from .core.runner import evaluate_genome, experiment_spec
from .progress import ProgressLine

DEFAULT = Path(__file__).resolve().parent.parent / "experiments" / "demo_oscillation.toml"


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``sgoce demo``."""
    p = argparse.ArgumentParser(prog="sgoce demo", description=__doc__.splitlines()[0])
    p.add_argument("experiment", nargs="?", default=str(DEFAULT))
    p.add_argument("--budget", type=int, help="offspring events (default: the file's)")
    p.add_argument("--seed", type=int, help="run seed (default: the file's)")
    p.add_argument("--pop", type=int, help="population size (default: the file's)")
    p.add_argument("--out", default="runs/demo", help="output directory")
    args = p.parse_args(argv)
    evo = {k: v for k, v in (("budget", args.budget), ("seed", args.seed),
                             ("pop_size", args.pop)) if v is not None}
    d = load_experiment(args.experiment, {"evolution": evo} if evo else None)
    spec = experiment_spec(d)
    bar = ProgressLine(spec.budget, "demo")
    state: dict = {"evaluations": 0, "first_success": None}

    def evaluate(task: EvalTask):
        r = evaluate_genome(d, task.genome, task.seed)
        state["evaluations"] += 1
        if state["first_success"] is None and r.terms.get("success", 0.0) >= 1.0:
            # offspring event number (0: a member of the initial population)
            state["first_success"] = max(0, state["evaluations"] - spec.ea.pop_size)
        return r

    def progress(rec: dict) -> None:
        bar.update(int(rec["events"]), float(rec["best"]),
                   f"median {rec.get('median', float('nan')):.3g}")

    res = evolve(spec.genome_spec, evaluate, spec.budget, spec.seed, spec.ea, progress)
    bar.update(spec.budget, res.fitness, final=True)
    champ = evaluate_genome(d, res.genome, 0)
    dev = spec.develop(res.genome)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "champion.genome").write_text(res.genome.to_text() + "\n")
    (out / "champion.network.json").write_text(json.dumps(dev.network.to_wire()))
    summary = {"experiment": spec.name, "seed": spec.seed, "budget": spec.budget,
               "evaluations": res.evaluations, "fitness": res.fitness,
               "terms": dict(champ.terms), "sizes": vars(dev.sizes), "digest": res.digest,
               "first_success_event": state["first_success"]}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    ok = "yes" if champ.terms.get("success", 0.0) >= 1.0 else "no"
    first = state["first_success"]
    when = "no network succeeded" if first is None else f"first success at event {first}"
    print(f"champion fitness {res.fitness:.4f} (success: {ok}; {when}) after "
          f"{res.evaluations} evaluations; {dev.sizes.interneurons_after} interneurons, "
          f"{dev.sizes.connections_after} connections after pruning; written to {out}/")
    return 0
