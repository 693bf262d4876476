"""Building the Evolver for an experiment (the coordinator's side of the ask/tell seam).

``make_evolver(experiment, seed, budget, mode, window) -> (evolver, result_cls)`` builds a
:class:`sgoce_dist.core.evolve.Evolver` from ``[evolution]`` (every key that
:class:`~sgoce_dist.core.evolve.EAConfig` knows; ``budget`` and ``seed`` are the run's, and
``mode``/``window`` given here override ``ordered``/``window``) and a genome spec from
``[setup]`` (``core.experiment.genome_spec(experiment)`` when the experiment module
provides it, else one subprogram under ``[setup].grammar``, default GRAM1).

The environment variable ``SGOCE_EVOLVER_FACTORY=module:function`` substitutes another
factory with the same signature (used by the runtime's tests to drive the scheduler with
a tiny deterministic task source).
"""

from __future__ import annotations

import importlib
import os
from dataclasses import fields
from typing import Any


def genome_spec(experiment: dict) -> Any:
    try:
        from ..core import experiment as cexp

        fn = getattr(cexp, "genome_spec", None)
    except ImportError:  # pragma: no cover
        fn = None
    if fn is not None:
        return fn(experiment)
    from ..core.grammar import grammar_by_name
    from ..core.operators import GenomeSpec

    return GenomeSpec.single(grammar_by_name(experiment.get("setup", {}).get("grammar", "GRAM1")))


def make_evolver(experiment: dict, *, seed: int, budget: int, mode: str = "ordered",
                 window: int = 0) -> tuple[Any, Any]:
    spec = os.environ.get("SGOCE_EVOLVER_FACTORY")
    if spec:
        mod, _, fn = spec.partition(":")
        return getattr(importlib.import_module(mod), fn)(experiment, seed=seed, budget=budget,
                                                          mode=mode, window=window)
    from ..core.evolve import EAConfig, EvalResult, Evolver

    known = {f.name for f in fields(EAConfig)}
    params = {k: v for k, v in experiment.get("evolution", {}).items() if k in known}
    params["ordered"] = mode == "ordered"
    if window:
        params["window"] = int(window)
    return Evolver(EAConfig(**params), genome_spec(experiment), int(seed), int(budget)), EvalResult
