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
import numpy as np

from .evolve import EvalResult
from .experiment import ExperimentSpec, build_experiment, canonical
from .network import NetworkSpec
from .oscillation import LEGS, MOTOR_NAMES, tripod_oscillation_fitness
from .tree import Genome

_OSC_KEYS = ("steps", "dt", "noise", "transient", "input_value", "init_spread",
             "leg_tau", "forward_weight", "stance_weight", "stance_level", "stride_weight",
             "stride_ref")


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


def check_evaluator(evaluator: Mapping[str, Any]) -> None:
    """Raise ValueError (one line) unless every evaluation of an ``oscillation``
    ``[evaluator]`` table can run: no unknown key, every value accepted (it scores a
    silent 18-motoneuron network with the table's options)."""
    unknown = sorted(set(evaluator) - {"kind", *_OSC_KEYS})
    if unknown:
        raise ValueError(f"unknown [evaluator] key(s) {unknown} for kind 'oscillation'; "
                         f"known: {sorted(_OSC_KEYS)}")
    n = len(MOTOR_NAMES)
    silent = NetworkSpec(tau=np.ones(n), bias=np.zeros(n), pre=np.zeros(0, np.int32),
                         post=np.zeros(0, np.int32), weight=np.zeros(0),
                         input_names=tuple(f"angle.{leg}" for leg in LEGS),
                         motor_names=MOTOR_NAMES, motor_index=np.arange(n))
    try:
        tripod_oscillation_fitness(silent, **{k: evaluator[k] for k in _OSC_KEYS
                                              if k in evaluator})
    except (TypeError, ValueError) as exc:
        raise ValueError(f"[evaluator]: {exc}") from None


def evaluate_genome(experiment: Mapping[str, Any], genome: Genome, seed: int) -> EvalResult:
    """Develop ``genome`` and score its tripod oscillation (terms + total)."""
    spec = experiment_spec(experiment)
    dev = spec.develop(genome)
    opts = oscillation_options(spec)
    terms = tripod_oscillation_fitness(dev.network, seed=seed, **opts)
    total = float(terms.pop("total"))
    return EvalResult(total, {k: float(v) for k, v in terms.items()})
