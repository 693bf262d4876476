"""Several environments in one closed loop: each row as its environment alone, bit for bit."""

import importlib

import numpy as np
import pytest

from sgoce_dist.sim.arenas import Arenas
from sgoce_dist.sim.environment import (
    Circle,
    Environment,
    OdourSource,
    box,
    polygon,
    triangle,
    walls,
)
from sgoce_dist.sim.evaluate import SimConfig, evaluate_arenas, evaluate_batch
from sgoce_dist.sim.reference import sized_network, tripod_cpg
from sgoce_dist.sim.schedule import InputSchedule

# The module itself (the package exports a function of the same name).
ev = importlib.import_module("sgoce_dist.sim.evaluate")

ENVS = (
    Environment(sources=(OdourSource(0.8, 0.0),), obstacles=(Circle(0.3, 0.2, 0.15),
                                                            Circle(-0.4, -0.3, 0.2)), name="a"),
    Environment(sources=(OdourSource(2.0, 0.0), OdourSource(-1.0, 0.5, 0.5)),
                obstacles=(triangle(0.5, -0.5, 0.3, 0.4), *walls(1.0, 1.0),
                           *polygon([(-0.8, 0.3), (-0.2, 0.3), (-0.2, 0.9), (-0.5, 0.5),
                                     (-0.8, 0.9)])), name="b"),
    Environment(name="empty"),
    Environment(sources=(OdourSource(1.5, -0.2),), obstacles=(box(0.6, 0.0, 0.1, 0.8),),
                name="c"),
)


def test_each_row_sees_only_its_own_environment():
    rng = np.random.Generator(np.random.PCG64(3))
    which = rng.integers(0, len(ENVS), size=60)
    arenas = Arenas(ENVS, which)
    pts = rng.uniform(-1.2, 1.2, size=(60, 22, 2))
    inside = arenas.inside_obstacle(pts)
    tips = pts[:, :2]
    odour = arenas.odour(tips, 0.3)
    for r, e in enumerate(which):
        np.testing.assert_array_equal(inside[r], ENVS[e].inside_obstacle(pts[r]))
        np.testing.assert_array_equal(odour[r], ENVS[e].odour(tips[r], 0.3))  # bit for bit
    assert 0 < inside.mean() < 1
    assert not inside[which == 2].any() and not odour[which == 2].any()
    assert arenas.sources and arenas.obstacles
    assert not Arenas([ENVS[2], ENVS[2]], [0, 1]).obstacles


@pytest.mark.parametrize("max_rows", [64, 4])
def test_environments_in_one_loop_give_each_environment_alone(monkeypatch, max_rows):
    """Goals reached, collisions and runs to the end in one loop (or in chunks of
    ``max_rows`` animats): every result equals its environment simulated alone."""
    monkeypatch.setattr(ev, "MAX_ROWS", max_rows)
    envs = [Environment(sources=(OdourSource(0.8, 0.0),), obstacles=(Circle(0.3, 0.6, 0.1),)),
            ENVS[0], ENVS[3],
            Environment(sources=(OdourSource(0.5, 1.5),), obstacles=(Circle(0.7, 0.0, 0.2),))]
    specs = [tripod_cpg(), sized_network(30, 1)]
    cfg, sched = SimConfig(noise=0.1), InputSchedule(())
    together = evaluate_arenas(specs, envs, sched, 1000, [5, 6], cfg, "obstacle")
    reasons = set()
    for e, env in enumerate(envs):
        alone = evaluate_batch(specs, env, sched, 1000, [5, 6], cfg, "obstacle")
        for a, b in zip(alone, together[e], strict=True):
            assert (a.terms, a.total, a.reason, a.failed) == (b.terms, b.total, b.reason, b.failed)
            np.testing.assert_array_equal(a.trace.com, b.trace.com)
            reasons.add(a.reason)
    assert {"goal", "collision"} <= reasons   # the loop's early stops were exercised


def test_every_environment_needs_a_goal_for_a_goal_fitness():
    with pytest.raises(ValueError, match="odour source"):
        evaluate_arenas([tripod_cpg()], [ENVS[0], ENVS[2]], InputSchedule(()), 10, [0],
                        SimConfig(), "goal")


def test_one_schedule_per_network_in_several_environments():
    specs = [tripod_cpg(), sized_network(20, 4)]
    scheds = [InputSchedule(((0, (1.0, 0.0)),)), InputSchedule(((50, (0.0, 1.0)),))]
    envs = [ENVS[2], ENVS[3]]
    cfg = SimConfig(noise=0.1)
    together = evaluate_arenas(specs, envs, scheds, 200, [1, 2], cfg, "speed")
    for e, env in enumerate(envs):
        alone = evaluate_batch(specs, env, scheds, 200, [1, 2], cfg, "speed")
        assert [(a.terms, a.total) for a in alone] == [(b.terms, b.total) for b in together[e]]
