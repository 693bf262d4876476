"""Pick a run's most robust genome on validation noise seeds, not its luckiest.

A steady-state run never re-evaluates: its champion is the genome whose one evaluation
scored best, and one noise seed (and, in the transient-stimuli stage, one draw of the
stimulus times) flatters some genomes more than others. This re-evaluates the ``--top``
best distinct genomes of the run's final population (``population.json``) with the
experiment the run logged, on validation noise seeds, and keeps the one whose
``--score`` (mean or min) over them is best. The validation seeds must not be the test
seeds (1001-1013 by convention here): the pick is then tested on those as any champion
(``sgoce test RUN/robust.genome --experiment EXP.toml``, ``switch_phases.py --genome``).

Writes ``RUN/robust.genome`` and ``RUN/robust.json`` (every candidate's logged fitness
and validation fitnesses, the pick); prints one line per candidate.

    .venv/bin/python experiments/pick_robust.py runs/obstasym/s1_6k [--top 20]
        [--seeds 2001 2002 2003] [--score mean|min]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from champion_report import logged_run  # noqa: E402

TEST_SEEDS = range(1001, 1014)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run", type=Path)
    p.add_argument("--top", type=int, default=20)
    p.add_argument("--seeds", type=int, nargs="+", default=[2001, 2002, 2003])
    p.add_argument("--score", choices=("mean", "min"), default="mean")
    args = p.parse_args(argv)
    if clash := sorted(set(args.seeds) & set(TEST_SEEDS)):
        print(f"pick_robust: validation seeds {clash} are test seeds (1001-1013)",
              file=sys.stderr)
        return 2
    from sgoce_dist.core.grammar import parse_genome
    from sgoce_dist.sim.runner import evaluate_genomes

    exp, _wall = logged_run(args.run)
    pop = json.loads((args.run / "population.json").read_text())["individuals"]
    ranked, seen = [], set()
    for ind in sorted(pop, key=lambda i: -i["fitness"]):
        if ind["genome"] not in seen and np.isfinite(ind["fitness"]):
            seen.add(ind["genome"])
            ranked.append(ind)
        if len(ranked) == args.top:
            break
    genomes = [parse_genome(i["genome"]) for i in ranked]
    k = len(args.seeds)
    res = evaluate_genomes(exp, [g for g in genomes for _ in range(k)],
                           [s for _ in genomes for s in args.seeds])
    rows = []
    for j, ind in enumerate(ranked):
        fit = [r.fitness for r in res[j * k:(j + 1) * k]]
        score = float(np.mean(fit) if args.score == "mean" else np.min(fit))
        rows.append({"rank": j, "slot": ind["slot"], "logged": ind["fitness"],
                     "validation": fit, "score": score})
        print(f"#{j:2d} slot {ind['slot']:3d}: logged {ind['fitness']:.4f}, validation "
              + ", ".join(f"{f:.4f}" for f in fit) + f" -> {args.score} {score:.4f}")
    best = max(range(len(rows)), key=lambda j: (rows[j]["score"], -j))
    (args.run / "robust.genome").write_text(ranked[best]["genome"])
    (args.run / "robust.json").write_text(json.dumps(
        {"seeds": args.seeds, "score": args.score, "pick": rows[best], "candidates": rows},
        indent=1))
    print(f"picked #{best} (slot {rows[best]['slot']}): {args.score} {rows[best]['score']:.4f} "
          f"on seeds {args.seeds}; wrote {args.run / 'robust.genome'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
