"""Pick a run's most robust genome on validation noise seeds, not its luckiest.

A steady-state run's champion is the genome whose logged evaluation (or mean of
evaluations) scored best, and one noise seed (and, in the transient-stimuli stage, one
draw of the stimulus times) flatters some genomes more than others. This re-evaluates the
``--top`` best distinct genomes of the run's final population (``population.json``), and
with ``--champion`` the logged champion first (it may have left the population), with the
experiment the run logged, on validation noise seeds, and keeps the one whose ``--score``
(mean or min) over them is best.

A fitness with a ceiling (the transient-stimuli stage's 3.0) ties many candidates on a few
seeds; ``--tie-rounds R`` then evaluates the tied ones on the next block of as many seeds
(2006-2010 after 2001-2005, and so on), up to R times, so a tie is broken by more evidence
rather than by the logged fitness; only a tie that outlasts every round falls back to the
better logged rank. ``--tie-tol TOL`` counts scores within TOL x |best| of the best as
tied (the margins by which two genomes fail one seed are noise, not robustness).

The validation seeds must not be the test seeds (1001-1013 by convention here): the pick
is then tested on those as any champion (``sgoce test RUN/robust.genome --experiment
EXP.toml``, ``switch_phases.py --genome``).

``--set SECTION.KEY=VALUE`` changes the logged experiment for the validation only (as
``sgoce evolve --set``): e.g. ``--set evaluator.miss_cost=3.0`` scores every missed goal
so that reaching it counts more than passing close, when the run itself was not scored so.
``--envs FILE.toml`` validates in the arenas of an arena file (``[[environment]]`` tables
and an optional ``duration_cycles``, as ``sgoce test --envs``) instead of the run's
training environments: e.g. a goal seeker picked for the sources of a later stage.

``--by reached`` scores each validation evaluation by the share of its arenas reached
without a collision (the goal and obstacle stages' ``reached`` term, what their bar
counts) instead of its fitness; counts tie often, so give it ``--tie-rounds``.

Writes ``RUN/robust.genome`` and ``RUN/robust.json`` (every candidate's logged fitness
and validation fitnesses, the pick); prints one line per candidate.

    .venv/bin/python experiments/pick_robust.py runs/obstasym/s1_6k [--top 20]
        [--seeds 2001 2002 2003] [--score mean|min] [--champion] [--tie-rounds R]
        [--tie-tol TOL] [--set evaluator.miss_cost=3.0] [--envs FILE.toml]
        [--by fitness|reached]
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from champion_report import logged_run  # noqa: E402

TEST_SEEDS = range(1001, 1014)

Evaluate = Callable[[list[int], list[int]], list[list[float]]]


class MissingTerm(Exception):
    """``--by reached`` on a fitness without a ``reached`` term."""


def seed_blocks(seeds: Sequence[int], rounds: int) -> list[list[int]]:
    """The first block and ``rounds`` more, each shifted on by the block's length."""
    return [[s + r * len(seeds) for s in seeds] for r in range(rounds + 1)]


def successive_pick(n: int, evaluate: Evaluate, blocks: list[list[int]],
                    score: str = "mean", tol: float = 0.0) -> tuple[int, list[list[float]]]:
    """The best of ``n`` candidates (index 0 = the best logged) and every fitness each got.

    All are scored on ``blocks[0]``; while several tie at the best score (within ``tol``
    of it, relative: a score s ties the best b when s >= b - tol |b|), only those are
    scored on the next block too, over all their seeds. ``evaluate(indices, seeds)`` gives
    one list of fitnesses (one per seed) per index. After the last block the best score
    wins, a tie going to the lowest index.
    """
    agg = np.mean if score == "mean" else np.min
    fits: list[list[float]] = [[] for _ in range(n)]
    alive = list(range(n))
    for r, block in enumerate(blocks):
        for j, f in zip(alive, evaluate(alive, block), strict=True):
            fits[j].extend(f)
        scores = [float(agg(fits[j])) for j in alive]
        best = max(scores)
        cut = best if r == len(blocks) - 1 else best - tol * abs(best)
        alive = [j for j, s in zip(alive, scores, strict=True) if s >= cut]
        if len(alive) == 1:
            break
    return alive[0], fits


def candidates(run: Path, top: int, champion: bool) -> list[dict]:
    """The ``top`` best distinct finite genomes of the final population, best first; with
    ``champion``, the logged champion first and the ``top`` best others after it."""
    pop = json.loads((run / "population.json").read_text())["individuals"]
    ranked, seen = [], set()
    if champion:
        logged = json.loads((run / "champion.json").read_text())
        ranked.append({"slot": None, "fitness": logged["fitness"],
                       "genome": (run / "champion.genome").read_text(), "champion": True})
    for ind in sorted(pop, key=lambda i: -i["fitness"]):
        if len(ranked) == top + champion:
            break
        if ind["genome"] not in seen and np.isfinite(ind["fitness"]):
            seen.add(ind["genome"])
            if champion and ind["genome"].strip() == ranked[0]["genome"].strip():
                ranked[0] = ranked[0] | {"slot": ind["slot"]}
                continue
            ranked.append(ind)
    return ranked


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run", type=Path)
    p.add_argument("--top", type=int, default=20)
    p.add_argument("--seeds", type=int, nargs="+", default=[2001, 2002, 2003])
    p.add_argument("--score", choices=("mean", "min"), default="mean")
    p.add_argument("--champion", action="store_true",
                   help="the logged champion is a candidate too")
    p.add_argument("--tie-rounds", type=int, default=0, metavar="R")
    p.add_argument("--tie-tol", type=float, default=0.0, metavar="TOL",
                   help="scores within TOL x |best| of the best tie (default 0: equal)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="change the logged experiment for the validation (repeatable)")
    p.add_argument("--envs", type=Path, default=None, metavar="FILE.toml",
                   help="validate in these arenas, not the run's training environments")
    p.add_argument("--by", choices=("fitness", "reached"), default="fitness",
                   help="score an evaluation by its fitness or its share of arenas reached")
    args = p.parse_args(argv)
    need = ["population.json"] + ["champion.json", "champion.genome"] * args.champion
    if missing := [f for f in need if not (args.run / f).is_file()]:
        print(f"pick_robust: {args.run} has no {', '.join(missing)}", file=sys.stderr)
        return 2
    blocks = seed_blocks(args.seeds, args.tie_rounds)
    if clash := sorted({s for b in blocks for s in b} & set(TEST_SEEDS)):
        print(f"pick_robust: validation seeds {clash} are test seeds (1001-1013)",
              file=sys.stderr)
        return 2
    from sgoce_dist.config import parse_sets
    from sgoce_dist.core.experiment import ExperimentError, with_overrides
    from sgoce_dist.core.grammar import parse_genome
    from sgoce_dist.sim.runner import evaluate_genomes, evaluator_problem
    from sgoce_dist.tools.cli_test import read_arenas

    exp, _wall = logged_run(args.run)
    try:
        exp = with_overrides(exp, parse_sets(args.set))
        if args.envs:
            arenas, duration = read_arenas(args.envs)
            exp = with_overrides(exp, {"evaluator": {"environments": arenas} | (
                {"duration_cycles": duration} if duration else {})})
    except (ExperimentError, OSError, ValueError) as exc:
        print(f"pick_robust: {exc}", file=sys.stderr)
        return 2
    if (args.set or args.envs) and (problem := evaluator_problem(exp["evaluator"])):
        what = "/".join(o for o, v in (("--set", args.set), ("--envs", args.envs)) if v)
        print(f"pick_robust: {what}: {problem}", file=sys.stderr)
        return 2
    ranked = candidates(args.run, args.top, args.champion)
    genomes = [parse_genome(i["genome"]) for i in ranked]

    def value(r) -> float:
        if args.by == "fitness":
            return r.fitness
        if "reached" not in r.terms:
            raise MissingTerm(f"--by reached: the run's fitness has no 'reached' term "
                           f"(terms: {', '.join(sorted(r.terms)) or 'none'})")
        return float(r.terms["reached"])

    def evaluate(idx: list[int], seeds: list[int]) -> list[list[float]]:
        res = evaluate_genomes(exp, [genomes[j] for j in idx for _ in seeds],
                               [s for _ in idx for s in seeds])
        k = len(seeds)
        return [[value(r) for r in res[i * k:(i + 1) * k]] for i in range(len(idx))]

    try:
        best, fits = successive_pick(len(ranked), evaluate, blocks, args.score, args.tie_tol)
    except MissingTerm as exc:
        print(f"pick_robust: {exc}", file=sys.stderr)
        return 2
    agg = np.mean if args.score == "mean" else np.min
    rows = []
    for j, ind in enumerate(ranked):
        score = float(agg(fits[j]))
        rows.append({"rank": j, "slot": ind["slot"], "logged": ind["fitness"],
                     "validation": fits[j], "score": score}
                    | ({"champion": True} if ind.get("champion") else {}))
        name = "champion" if ind.get("champion") else f"slot {ind['slot']:3d}"
        print(f"#{j:2d} {name}: logged {ind['fitness']:.4f}, validation "
              + ", ".join(f"{f:.4f}" for f in fits[j]) + f" -> {args.score} {score:.4f}")
    (args.run / "robust.genome").write_text(ranked[best]["genome"])
    (args.run / "robust.json").write_text(json.dumps(
        {"seeds": args.seeds, "score": args.score, "by": args.by, "top": args.top,
         "set": args.set,
         "envs": str(args.envs) if args.envs else None,
         "champion": args.champion, "tie_rounds": args.tie_rounds, "tie_tol": args.tie_tol,
         "pick": rows[best], "candidates": rows}, indent=1))
    name = "the logged champion" if ranked[best].get("champion") else f"slot {rows[best]['slot']}"
    print(f"picked #{best} ({name}): {args.score} {rows[best]['score']:.4f} on "
          f"{len(fits[best])} seeds from {args.seeds[0]}; wrote {args.run / 'robust.genome'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
