"""What ``evolve``, ``validate`` and the pipeline check before a run: the experiment file with
its ``--set`` overrides, built by the core, its evaluator asked of the simulator (in a child
process: the coordinator never imports MuJoCo), and the run's seed, budget and window."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys


def load_experiment_file(path: str, sets: list[str] | None = None) -> dict:
    """The experiment file with ``--set`` overrides applied (validated)."""
    from ..config import load_experiment, parse_sets

    return load_experiment(path, parse_sets(sets or []))


class UsageError(Exception):
    """A mistake in the experiment or the command line (one line, exit status 2)."""


def resolve(args: argparse.Namespace) -> tuple[dict, int, int, int]:
    """The experiment (file, ``--set``, ``--init``) checked completely, evaluator included,
    and the run's seed, budget (offspring events) and window; UsageError says what is
    wrong. ``evolve`` and ``validate`` both go through here."""
    from ..core.experiment import ExperimentError

    try:
        experiment = load_experiment_file(args.experiment, args.sets)
        if getattr(args, "init", None):
            from ..config import add_initial_genomes

            experiment = add_initial_genomes(experiment, args.init)
    except ExperimentError as exc:
        raise UsageError(str(exc)) from None
    evo = experiment.get("evolution", {})
    seed = args.seed if args.seed is not None else evo.get("seed", 0)
    budget = args.budget if args.budget is not None else evo.get("budget", 1000)
    window = args.window if args.window is not None else evo.get("window", 64)
    for key, v, lo in (("seed", seed, 0), ("budget", budget, 0), ("window", window, 1)):
        if not isinstance(v, int) or isinstance(v, bool) or v < lo:
            where = "the command line" if getattr(args, key) is not None else "[evolution]"
            raise UsageError(f"{key} must be an integer >= {lo}, got {v!r} (from {where})")
    problem = check_experiment(experiment)
    if problem:
        raise UsageError(f"{args.experiment}: {problem}")
    return experiment, seed, budget, window


def check_experiment(experiment: dict) -> str | None:
    """Why the experiment cannot run (None: it can): its setup, genome files, evolution
    and development parameters are built by the core, its evaluator checked."""
    from ..core.experiment import ExperimentError, build_experiment
    from .robots import RobotPlan, RobotPlanError

    try:
        build_experiment(experiment)
        RobotPlan.of(experiment)
    except (ExperimentError, RobotPlanError) as exc:
        return str(exc).splitlines()[0]
    return check_evaluator(experiment)


def check_evaluator(experiment: dict) -> str | None:
    """Why the simulator would refuse the experiment's ``[evaluator]`` (None: it accepts
    it), asked of a child process so that the coordinator never imports MuJoCo; a run whose
    every evaluation would fail is refused before it starts."""
    ev = experiment.get("evaluator") or {}
    if ev.get("kind") in ("sect", "robot"):
        from ..core.experiment import ROBOT_EVALUATOR_KEYS

        bad = sorted(set(ev) - {"kind", *ROBOT_EVALUATOR_KEYS})
        if bad:
            return (f"unknown [evaluator] key(s) {bad} for kind {ev['kind']!r}; known: "
                    f"{sorted(ROBOT_EVALUATOR_KEYS)}")
        return None
    if ev.get("kind") == "oscillation":
        from ..core.runner import check_evaluator as check_oscillation

        try:
            check_oscillation(ev)
        except ValueError as exc:
            return str(exc).splitlines()[0]
        return None
    if ev.get("kind") != "sim":
        return None
    return ask_simulator(ev)


def ask_simulator(ev: dict) -> str | None:
    """The simulator's answer on a ``sim`` evaluator table (None: accepted), from a child
    process (:func:`sgoce_dist.sim.runner.evaluator_problem` there)."""
    try:
        r = subprocess.run([sys.executable, "-m", "sgoce_dist.sim.runner"], input=json.dumps(ev),
                           capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"cannot check the [evaluator] table: {exc}"
    if r.returncode == 0:
        return None
    said = r.stdout.strip() or (r.stderr.strip().splitlines() or ["no reason given"])[-1]
    return said.splitlines()[0]


def frozen_modules(experiment: dict) -> dict[str, str]:
    """sha256 of each frozen module of the experiment's setup ({} for a first stage)."""
    if "setup" not in experiment:
        return {}
    from ..core.experiment import frozen_hashes

    return frozen_hashes(experiment)
