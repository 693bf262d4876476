"""Worker-side evaluation of genomes without physics (the ``oscillation`` evaluator).

``evaluate_genome(experiment, genome, seed)`` develops the genome on the experiment's
setup and scores its motoneurons' tripod oscillation (:mod:`.oscillation`). Built
experiments are cached by content hash, so a worker pays the setup cost once.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from typing import Any

import msgpack

from .evolve import EvalResult
from .experiment import ExperimentSpec, build_experiment, canonical
from .oscillation import tripod_oscillation_fitness
from .tree import Genome

_OSC_KEYS = ("steps", "dt", "noise", "transient", "input_value", "init_spread",
             "forward_weight", "stance_weight", "stance_level")


@functools.lru_cache(maxsize=16)
def _built(packed: bytes) -> ExperimentSpec:
    return build_experiment(msgpack.unpackb(packed, raw=False))


def experiment_spec(experiment: Mapping[str, Any]) -> ExperimentSpec:
    """The built (and cached) :class:`ExperimentSpec` of an experiment dict."""
    return _built(msgpack.packb(canonical(experiment), use_bin_type=True))


def oscillation_options(spec: ExperimentSpec) -> dict[str, Any]:
    """The keyword arguments of :func:`.oscillation.tripod_oscillation_fitness` that the
    experiment's ``[evaluator]`` table sets (the rest keep the function's defaults)."""
    return {k: spec.evaluator[k] for k in _OSC_KEYS if k in spec.evaluator}


def evaluate_genome(experiment: Mapping[str, Any], genome: Genome, seed: int) -> EvalResult:
    """Develop ``genome`` and score its tripod oscillation (terms + total)."""
    spec = experiment_spec(experiment)
    dev = spec.develop(genome)
    opts = oscillation_options(spec)
    terms = tripod_oscillation_fitness(dev.network, seed=seed, **opts)
    total = float(terms.pop("total"))
    return EvalResult(total, {k: float(v) for k, v in terms.items()})
