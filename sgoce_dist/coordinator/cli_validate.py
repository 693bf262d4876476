"""``sgoce validate EXP.toml [--set SECTION.KEY=VALUE ...] [--seed S] [--budget N]``.

Checks an experiment (or a pipeline) completely, exactly as ``sgoce evolve`` does before
it starts anything: the file, its overrides, the referenced genome files, the setup, the
evolution parameters and the evaluator (a simulation evaluator is checked by the
simulator, in a child process). Prints what the run would be and exits 0, or prints one
line saying what is wrong and exits 2. Nothing is written.
"""

from __future__ import annotations

import argparse
import sys

from ..clihelp import parser


def build_parser() -> argparse.ArgumentParser:
    p = parser("sgoce validate", __doc__, first_line=True)
    p.add_argument("experiment", help="experiment or pipeline TOML file")
    p.add_argument("--set", dest="sets", action="append", default=[],
                   metavar="SECTION.KEY=VALUE", help="override one experiment key")
    p.add_argument("--seed", type=int, default=None, help="run seed (default: the file's)")
    p.add_argument("--budget", type=int, default=None,
                   help="offspring events (default: the file's)")
    p.add_argument("--window", type=int, default=None, help="ordered-mode window W")
    p.add_argument("--init", nargs="+", default=None, metavar="GENOME",
                   help="genome files that take the first slots of the initial population")
    return p


def _evaluations(experiment: dict, budget: int) -> int:
    from ..core.evolve import EAConfig

    evo = experiment.get("evolution", {})
    cfg = EAConfig.from_dict({k: v for k, v in evo.items() if k in EAConfig.__dataclass_fields__})
    return budget + cfg.pop_size * cfg.n_islands


def describe(experiment: dict, seed: int, budget: int, window: int | None) -> str:
    """One line: what a run of this experiment would do."""
    name = (experiment.get("experiment") or {}).get("name", "?")
    setup = (experiment.get("setup") or {}).get("builder", "?")
    ev = experiment.get("evaluator") or {}
    what = ev.get("kind", "?") + (f" ({ev['fitness']})" if "fitness" in ev else "")
    w = f", window {window}" if window is not None else ""
    return (f"experiment {name}: setup {setup}, evaluator {what}, seed {seed}, budget "
            f"{budget} offspring events = {_evaluations(experiment, budget)} evaluations{w}")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from ..core.experiment import ExperimentError
    from .checks import UsageError, resolve
    from .cli_pipeline import checked_pipeline, is_pipeline

    try:
        if is_pipeline(args.experiment):
            if args.sets or args.budget is not None or args.init or args.window is not None:
                raise UsageError("--set, --budget, --window and --init cannot be used with "
                                 "a pipeline (set them per stage in the pipeline file)")
            plan = checked_pipeline(args.experiment, args.seed or 0)
            print(f"{args.experiment}: valid pipeline {plan['name']}, "
                  f"{len(plan['stages'])} stages")
            for k, st in enumerate(plan["stages"], 1):
                print(f"  stage {k} ({st['name']}): "
                      + describe(st["experiment"], plan["seed"], st["budget"], st["window"]))
            return 0
        experiment, seed, budget, window = resolve(args)
    except (UsageError, ExperimentError) as exc:
        print(f"sgoce validate: {exc}", file=sys.stderr)
        return 2
    print(f"{args.experiment}: valid {describe(experiment, seed, budget, window)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
