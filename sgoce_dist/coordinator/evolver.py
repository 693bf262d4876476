"""Building the Evolver for an experiment (the coordinator's side of the ask/tell seam).

``make_evolver(experiment, seed, budget, mode, window) -> (evolver, result_cls)`` is
:func:`sgoce_dist.core.experiment.evolver_from_experiment` (``[setup]`` gives the genome
spec, ``[evolution]`` the EA; the run's ``seed``/``budget`` and ``mode``/``window`` given
here override the file) plus the result class the Evolver's ``tell`` takes. There is no
way to substitute another factory from outside (an environment variable naming a module
to import would be a code-injection path); tests pass their evolver to the coordinator
in-process.
"""

from __future__ import annotations

from typing import Any


def make_evolver(experiment: dict, *, seed: int, budget: int, mode: str = "ordered",
                 window: int = 0) -> tuple[Any, Any]:
    from ..core.evolve import EvalResult
    from ..core.experiment import evolver_from_experiment

    return evolver_from_experiment(experiment, seed=int(seed), budget=int(budget), mode=mode,
                                   window=int(window)), EvalResult
