"""``sgoce evolve EXPERIMENT.toml``: run an experiment on this machine (embedded default).

Starts the coordinator and ``--workers N`` local worker processes (default: one per core,
``sgoce worker`` subprocesses) connected over loopback Zenoh (``tcp/127.0.0.1:<free
port>``, no router, no multicast scouting), prints a progress line, writes the MCAP log
(``run.mcap``) and the champion (``champion.json``) into ``--out``, and stops its workers
on exit or Ctrl-C. ``--listen`` / ``--connect`` open it to remote workers or coordinators
(see docs/runtime.md and docs/security.md before listening on anything but loopback).
A pipeline file (``[[stage]]`` tables) runs its stages one after another, each seeded
with the previous stage's champion (:mod:`sgoce_dist.coordinator.cli_pipeline`).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..clihelp import parser
from .checks import UsageError, resolve
from .launch import add_runtime_args, launch


def build_parser() -> argparse.ArgumentParser:
    p = parser("sgoce evolve", __doc__)
    p.add_argument("experiment", help="experiment TOML file")
    p.add_argument("--budget", type=int, default=None, help="offspring events (overrides file)")
    p.add_argument("--set", dest="sets", action="append", default=None,
                   metavar="SECTION.KEY=VALUE",
                   help="override one experiment key, e.g. --set evaluator.body_model=upright "
                        "(repeatable; VALUE is a TOML value)")
    p.add_argument("--seed", type=int, default=None, help="run seed (overrides file)")
    p.add_argument("--init", nargs="+", action="extend", default=None, metavar="GENOME",
                   help="genome files (e.g. an earlier champion.genome) that take the first "
                        "slots of the initial population")
    p.add_argument("--out", default=None, help="output directory (default runs/<run>)")
    p.add_argument("--unordered", action="store_true",
                   help="integrate results as they arrive (not reproducible)")
    p.add_argument("--window", type=int, default=None,
                   help="ordered-mode window W (default [evolution].window or 64)")
    add_runtime_args(p)
    return p


def sanitize(name: str) -> str:
    s = "".join(c if c.isalnum() or c in "-_." else "-" for c in name)[:64]
    return s or "run"


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from .cli_pipeline import is_pipeline, pipeline_main

    if args.rerun and args.rerun != "off":
        from .viz_rerun import SinkError, parse_sink

        try:
            parse_sink(args.rerun)
        except SinkError as exc:
            print(f"sgoce evolve: {exc}", file=sys.stderr)
            return 2

    if is_pipeline(args.experiment):
        return pipeline_main(args, Path(args.out) if args.out else None)
    try:
        experiment, seed, budget, window = resolve(args)
    except UsageError as exc:
        print(f"sgoce evolve: {exc}", file=sys.stderr)
        return 2
    mode = "unordered" if args.unordered else "ordered"
    name = experiment.get("experiment", {}).get("name", Path(args.experiment).stem)
    run = sanitize(args.run or f"{name}-s{seed}")
    out = Path(args.out or f"runs/{run}-{time.strftime('%Y%m%d-%H%M%S')}")
    if (out / "run.mcap").exists():
        print(f"sgoce evolve: {out} already holds a run ({out / 'run.mcap'}); choose another "
              f"--out, or continue it with: sgoce resume {out / 'run.mcap'}", file=sys.stderr)
        return 2
    return launch(args, experiment, seed=seed, budget=budget, mode=mode, window=window,
                  out=out, run=run)


if __name__ == "__main__":
    sys.exit(main())
