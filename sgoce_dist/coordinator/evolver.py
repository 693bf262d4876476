"""Building the Evolver for an experiment (the coordinator's side of the ask/tell seam).

``make_evolver(experiment, seed, budget, mode, window) -> (evolver, result_cls)``.

The environment variable ``SGOCE_EVOLVER_FACTORY=module:function`` substitutes another
factory with the same signature (used by the runtime's tests to drive the scheduler with
a tiny deterministic task source); by default it is :class:`sgoce_dist.core.evolve.Evolver`.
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
    from ..core import evolve

    helper = getattr(evolve, "evolver_from_experiment", None)
    if helper is not None:
        ev = helper(experiment, seed=seed, budget=budget, mode=mode, window=window)
        return ev, evolve.EvalResult
    raise RuntimeError("core.evolve provides no evolver_from_experiment()")
