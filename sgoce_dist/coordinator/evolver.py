"""Building the Evolver for an experiment (the coordinator's side of the ask/tell seam).

``make_evolver(experiment, seed, budget, mode, window) -> (evolver, result_cls)`` is
:func:`sgoce_dist.core.experiment.evolver_from_experiment` (``[setup]`` gives the genome
spec, ``[evolution]`` the EA; the run's ``seed``/``budget`` and ``mode``/``window`` given
here override the file) plus the result class the Evolver's ``tell`` takes.

The environment variable ``SGOCE_EVOLVER_FACTORY=module:function`` substitutes another
factory with the same signature (used by the runtime's tests to drive the scheduler with
a tiny deterministic task source).
"""

from __future__ import annotations

import importlib
import os
from typing import Any


def make_evolver(experiment: dict, *, seed: int, budget: int, mode: str = "ordered",
                 window: int = 0) -> tuple[Any, Any]:
    spec = os.environ.get("SGOCE_EVOLVER_FACTORY")
    if spec:
        mod, _, fn = spec.partition(":")
        return getattr(importlib.import_module(mod), fn)(experiment, seed=seed, budget=budget,
                                                          mode=mode, window=window)
    from ..core.evolve import EvalResult
    from ..core.experiment import evolver_from_experiment

    return evolver_from_experiment(experiment, seed=int(seed), budget=int(budget), mode=mode,
                                   window=int(window)), EvalResult
