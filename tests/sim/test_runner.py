"""The sim evaluator of genomes: batched equals one at a time; config errors are clear."""

from __future__ import annotations

import numpy as np
import pytest

from sgoce_dist.core.experiment import ExperimentError, parse_experiment
from sgoce_dist.core.runner import experiment_spec
from sgoce_dist.sim.runner import evaluate_genome, evaluate_genomes, plan_from_evaluator

TEXT = """
[experiment]
name = "loco-short"
[setup]
builder = "locomotion"
[evaluator]
kind = "sim"
fitness = "locomotion"
duration_cycles = 60
epsilon = 0.004
"""


def test_batch_equals_single_bit_for_bit() -> None:
    d = parse_experiment(TEXT)
    rng = np.random.default_rng(4)
    gs = [experiment_spec(d).genome_spec.random_genome(rng) for _ in range(3)]
    batch = evaluate_genomes(d, gs, [7, 8, 9])
    single = [evaluate_genome(d, g, s) for g, s in zip(gs, [7, 8, 9], strict=True)]
    assert batch == single
    for r in batch:
        assert set(r.terms) == {"x", "motion"}
        assert r.fitness == r.terms["x"] + 0.004 * r.terms["motion"]


def test_environments_and_schedule_are_parsed() -> None:
    plan = plan_from_evaluator({"kind": "sim", "fitness": "goal", "duration_cycles": 5,
                                "schedule": [[0, 1.0, 0.0], [3, 0.0, 1.0]],
                                "environments": [{"source": [1, 0]},
                                                 {"source": [0, 1], "circles": [[0.5, 0.5, 0.1]],
                                                  "walls": [2, 2]}]})
    assert len(plan.envs) == 2 and plan.envs[0].sources[0].x == 1.0
    assert len(plan.envs[1].obstacles) > 1
    assert plan.schedule.table(5)[4].tolist() == [0.0, 1.0]
    rough = plan_from_evaluator({"kind": "sim", "environment": "rough", "terrain_seed": 3})
    assert rough.envs[0].terrain.seed == 3


@pytest.mark.parametrize("ev, needle", [
    ({"kind": "sim", "fitnes": "x"}, "fitnes"),
    ({"kind": "sim", "fitness": "dance"}, "dance"),
    ({"kind": "sim", "environment": "moon"}, "moon"),
    ({"kind": "sim", "body": {"legs": 7}}, "legs"),
])
def test_bad_evaluator_tables_name_the_problem(ev: dict, needle: str) -> None:
    with pytest.raises(ExperimentError) as info:
        plan_from_evaluator(ev)
    assert needle in str(info.value)
