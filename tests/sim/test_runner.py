"""The sim evaluator of genomes: batched equals one at a time; config errors are clear."""

from __future__ import annotations

import numpy as np
import pytest

from sgoce_dist.core.experiment import ExperimentError, parse_experiment
from sgoce_dist.core.runner import experiment_spec
from sgoce_dist.sim.runner import (
    evaluate_genome,
    evaluate_genomes,
    plan_from_evaluator,
    repeat_seeds,
    simulate_genomes,
)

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


@pytest.mark.parametrize("how", ["mean", "min"])
def test_repeats_simulate_each_genome_on_several_noise_seeds(how: str) -> None:
    """repeats = 3: three simulations per genome, the first on the evaluation's own seed
    (the plain evaluation, bit for bit), the total their mean or min."""
    noisy = TEXT.replace("epsilon = 0.004", "epsilon = 0.004\nnoise = 0.1")
    plain = parse_experiment(noisy)
    rep = parse_experiment(noisy.replace("noise = 0.1",
                                         f'noise = 0.1\nrepeats = 3\nrepeat_score = "{how}"'))
    rng = np.random.default_rng(5)
    gs = [experiment_spec(plain).genome_spec.random_genome(rng) for _ in range(2)]
    seeds = repeat_seeds(11, 3)
    assert seeds[0] == 11 and len(set(seeds)) == 3 and repeat_seeds(11, 1) == [11]
    runs = simulate_genomes(rep, gs, [11, 12])
    assert [len(r) for r in runs] == [3, 3]
    for g, seed, rs in zip(gs, [11, 12], runs, strict=True):
        alone = [evaluate_genome(plain, g, s) for s in repeat_seeds(seed, 3)]
        assert [r.total for r in rs] == [a.fitness for a in alone]
    batch = evaluate_genomes(rep, gs, [11, 12])
    for r, rs in zip(batch, runs, strict=True):
        totals = [x.total for x in rs]
        want = min(totals) if how == "min" else sum(totals) / 3
        assert r.fitness == pytest.approx(want)
        assert [r.terms[f"env0.rep{j}.total"] for j in range(3)] == totals
        assert r.terms["x"] == pytest.approx(sum(x.terms["x"] for x in rs) / 3)
    assert evaluate_genome(rep, gs[0], 11) == batch[0]


def test_repeats_that_reach_different_phases_combine_their_terms() -> None:
    """Two noise seeds of a transient-stimuli evaluation may end in different phases, so
    one reports terms the other lacks: each term is the mean over those reporting it,
    the total the min (or mean) of the totals."""
    from sgoce_dist.sim.runner import _mean
    from sgoce_dist.sim.trace import SimResult

    a = SimResult({"walk": 1.0, "stage": 2.0, "c2": 0.5}, 1.5, False, "", None)
    b = SimResult({"walk": 2.0, "stage": 3.0, "c2": 0.9, "c3": 1.0}, 3.0, False, "", None)
    r = _mean([a, b], repeats=2, how="min")
    assert r.fitness == 1.5 and not r.failed
    assert r.terms["walk"] == 1.5 and r.terms["stage"] == 2.5 and r.terms["c2"] == 0.7
    assert r.terms["c3"] == 1.0
    assert r.terms["env0.rep0.total"] == 1.5 and r.terms["env0.rep1.total"] == 3.0
    assert _mean([a, b], repeats=2, how="mean").fitness == 2.25


@pytest.mark.parametrize("ev, needle", [
    ({"kind": "sim", "repeats": 0}, "repeats"),
    ({"kind": "sim", "repeats": 1.5}, "repeats"),
    ({"kind": "sim", "repeat_score": "max"}, "repeat_score"),
])
def test_bad_repeats_name_the_problem(ev: dict, needle: str) -> None:
    with pytest.raises(ExperimentError, match=needle):
        plan_from_evaluator(ev)
