"""Arenas drawn per evaluation: mirror images and moved obstacles, from the seed alone."""

from __future__ import annotations

import numpy as np
import pytest

from sgoce_dist.core.experiment import ExperimentError, parse_experiment
from sgoce_dist.core.runner import experiment_spec
from sgoce_dist.sim.arena_draw import ArenaDraw, drawn_arena, drawn_arenas, mirrored
from sgoce_dist.sim.environment import Circle, Environment, OdourSource, box, polygon, triangle
from sgoce_dist.sim.evaluate import SimConfig, evaluate_arenas, evaluate_batch
from sgoce_dist.sim.reference import sized_network, tripod_cpg
from sgoce_dist.sim.resim import resimulate
from sgoce_dist.sim.runner import evaluate_genome, evaluate_genomes, plan_from_evaluator
from sgoce_dist.sim.schedule import InputSchedule

ARENA = Environment(
    sources=(OdourSource(1.6, 0.5, 0.7),),
    obstacles=(Circle(0.85, 0.25, 0.15), box(0.9, -0.15, 0.08, 0.7, 0.3),
               triangle(0.4, 0.6, 0.2, 0.1),
               *polygon([(-0.8, 0.3), (-0.2, 0.3), (-0.2, 0.9), (-0.5, 0.5), (-0.8, 0.9)])),
    start=(0.1, 0.2, 0.3), name="lopsided")


def test_a_mirror_image_is_the_arena_reflected_about_the_x_axis() -> None:
    m = mirrored(ARENA)  # polygons are re-checked convex and counter-clockwise on creation
    pts = np.random.Generator(np.random.PCG64(1)).uniform(-1.0, 1.5, size=(4000, 2))
    flip = pts * (1.0, -1.0)
    np.testing.assert_array_equal(m.inside_obstacle(flip), ARENA.inside_obstacle(pts))
    np.testing.assert_array_equal(m.odour(flip, 0.3), ARENA.odour(pts, 0.3))
    assert 0.02 < ARENA.inside_obstacle(pts).mean() < 0.5   # the shapes were hit
    assert m.sources == (OdourSource(1.6, -0.5, 0.7),) and m.start == (0.1, -0.2, -0.3)
    assert mirrored(m) == ARENA and m.name == ARENA.name


def test_the_draw_is_the_seeds_and_mirrors_half_the_arenas() -> None:
    draw = ArenaDraw(mirror=True)
    assert drawn_arena(ARENA, 5, 0, draw) == drawn_arena(ARENA, 5, 0, draw)
    flips = [drawn_arena(ARENA, s, i, draw) != ARENA for s in range(200) for i in range(2)]
    assert 0.4 < np.mean(flips) < 0.6            # p = 1/2: 4 standard errors either side
    assert flips[0::2] != flips[1::2]            # arenas of one evaluation drawn apart
    for s in range(20):
        assert drawn_arena(ARENA, s, 0, draw) in (ARENA, mirrored(ARENA))
    assert drawn_arena(ARENA, 3, 0, ArenaDraw()) is ARENA


def test_jitter_moves_each_obstacle_within_the_bound_and_leaves_the_goal() -> None:
    draw, moves = ArenaDraw(jitter=0.1), []
    for s in range(50):
        d = drawn_arena(ARENA, s, 0, draw)
        assert d.sources == ARENA.sources and d.start == ARENA.start
        assert d.obstacles[0].radius == ARENA.obstacles[0].radius
        for a, b in zip(ARENA.obstacles, d.obstacles, strict=True):
            va = np.array([[a.x, a.y]]) if isinstance(a, Circle) else np.array(a.vertices)
            vb = np.array([[b.x, b.y]]) if isinstance(b, Circle) else np.array(b.vertices)
            shift = vb - va
            np.testing.assert_allclose(shift, shift[:1].repeat(len(shift), 0), atol=1e-12)
            moves.append(shift[0])
    moves = np.array(moves)
    assert np.abs(moves).max() <= 0.1 and np.abs(moves).max() > 0.09
    assert np.abs(moves.mean(axis=0)).max() < 0.02   # uniform about 0: sd 0.058 / sqrt(300)
    both = drawn_arenas([ARENA, ARENA], 9, ArenaDraw(mirror=True, jitter=0.1))
    assert both[0] != both[1]


@pytest.mark.parametrize("ev, needle", [
    ({"arena_mirror": "yes"}, "arena_mirror"),
    ({"arena_jitter": -0.1}, "arena_jitter"),
    ({"arena_jitter": "far"}, "arena_jitter"),
    ({"arena_mirror": True, "environments": None}, "environments"),
    ({"arena_mirror": True, "fitness": "switch"}, "switch"),
])
def test_bad_draws_name_the_problem(ev: dict, needle: str) -> None:
    table = {"kind": "sim", "fitness": "obstacle", "environments": [{"source": [1, 0]}], **ev}
    table = {k: v for k, v in table.items() if v is not None}
    with pytest.raises(ExperimentError, match=needle):
        plan_from_evaluator(table)


def test_networks_in_arenas_of_their_own_share_a_loop_bit_for_bit() -> None:
    specs = [tripod_cpg(), sized_network(30, 1)]
    grid = [[ARENA, mirrored(ARENA)],
            [Environment(sources=(OdourSource(0.8, 0.0),), obstacles=(Circle(0.3, 0.6, 0.1),)),
             Environment(sources=(OdourSource(0.5, 1.5),))]]
    cfg, sched = SimConfig(noise=0.1), InputSchedule(())
    together = evaluate_arenas(specs, grid, sched, 300, [5, 6], cfg, "obstacle")
    for i, row in enumerate(grid):
        for b, env in enumerate(row):
            alone = evaluate_batch([specs[b]], env, sched, 300, [[5, 6][b]], cfg, "obstacle")[0]
            got = together[i][b]
            assert (alone.terms, alone.total, alone.reason) == (got.terms, got.total, got.reason)
            np.testing.assert_array_equal(alone.trace.com, got.trace.com)
    with pytest.raises(ValueError, match="one environment per network"):
        evaluate_arenas(specs, [[ARENA]], sched, 10, [5, 6], cfg, "obstacle")


DRAWN = """
[experiment]
name = "drawn"
[setup]
builder = "locomotion"
[evaluator]
kind = "sim"
fitness = "obstacle"
duration_cycles = 80
noise = 0.1
arena_mirror = true
arena_jitter = 0.05
environments = [
  { name = "left", source = [0.6, 0.4], circles = [[0.3, 0.15, 0.1]] },
  { name = "ahead", source = [0.7, 0.1], circles = [[0.35, 0.05, 0.08], [0.5, -0.3, 0.1]] },
]
"""


def _written(envs: tuple[Environment, ...]) -> list[dict]:
    """Arena tables that give exactly ``envs`` (circles only)."""
    return [{"name": e.name, "source": [e.sources[0].x, e.sources[0].y],
             "circles": [[c.x, c.y, c.radius] for c in e.obstacles]} for e in envs]


def test_an_evaluation_runs_in_its_seeds_arenas_batched_or_alone_and_in_replay() -> None:
    d = parse_experiment(DRAWN)
    plan = plan_from_evaluator(d["evaluator"])
    rng = np.random.Generator(np.random.PCG64(2))
    gs = [experiment_spec(d).genome_spec.random_genome(rng) for _ in range(3)]
    seeds = [11, 12, 13]
    batch = evaluate_genomes(d, gs, seeds)
    assert batch == [evaluate_genome(d, g, s) for g, s in zip(gs, seeds, strict=True)]
    fixed = {k: v for k, v in d["evaluator"].items() if not k.startswith("arena_")}
    for g, s, got in zip(gs, seeds, batch, strict=True):
        envs = plan.arenas(s)
        assert envs != plan.envs                      # moved obstacles, maybe mirrored
        written = {**d, "evaluator": {**fixed, "environments": _written(envs)}}
        assert evaluate_genome(written, g, s) == got
        res = resimulate(d, g, s, poses=False)
        assert res["fitness"] == got.fitness
        assert [e["sources"] for e in res["envs"]] == [[[e.sources[0].x, e.sources[0].y]]
                                                       for e in envs]
    mirrors = {plan.arenas(s)[i].sources[0].y < 0 for s in seeds for i in range(2)}
    assert mirrors == {True, False}                   # both kinds of draw were exercised
