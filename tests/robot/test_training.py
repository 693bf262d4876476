"""The ``sect`` evaluator: the robot's trial in the training model, deterministic."""

from __future__ import annotations

import numpy as np

from sgoce_dist.core.runner import experiment_spec
from sgoce_dist.worker.evaluators import make_evaluator

EXP = {"experiment": {"name": "s"}, "setup": {"builder": "sect"},
       "evaluator": {"kind": "sect", "duration_cycles": 200, "noise": 0.1}}


def test_sect_evaluations_are_pure_functions_of_genome_and_seed():
    spec = experiment_spec(EXP)
    ev = make_evaluator(EXP)
    rng = np.random.default_rng(5)
    genomes = [spec.template.random_genome(rng) for _ in range(3)]
    a = [ev(g, 11) for g in genomes]
    b = [ev(g.to_wire(), 11) for g in genomes]
    assert a == b
    for r in a:
        assert not r["failed"] and r["terms"]["ticks"] == 200
        assert set(r["terms"]) == {"ticks", "distance", "stable_fraction", "tripod"}
        assert r["fitness"] == r["terms"]["distance"]


def test_unknown_sect_keys_fail_clearly():
    ev = make_evaluator({**EXP, "evaluator": {"kind": "sect", "duration_cycle": 5}})
    spec = experiment_spec(EXP)
    r = ev(spec.template.random_genome(np.random.default_rng(0)), 1)
    assert r["failed"] and "unknown [evaluator] key(s) ['duration_cycle'] for kind 'sect'" in \
        r["reason"]
