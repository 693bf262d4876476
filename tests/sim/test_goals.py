"""The odour-source scores (sgoce_dist.sim.goals), on hand-made recordings."""

from __future__ import annotations

import numpy as np
import pytest

from sgoce_dist.sim.fitness import FitnessSpec, score
from sgoce_dist.sim.trace import Recording

SOURCE = np.array([1.0, 0.0])


def _walk(xs: np.ndarray, duration: int, *, collide: bool = False,
          stable: np.ndarray | None = None) -> Recording:
    """The point between the antenna tips at x = xs[i] after cycle i (y = 0), dt 0.01 s,
    ``duration`` cycles asked, len(xs) simulated; a collision on the last one."""
    n = len(xs)
    gp = np.column_stack([xs, np.zeros(n)])
    z6 = np.zeros((n, 6))
    col = np.zeros(n, bool)
    col[-1] = collide
    return Recording(dt=0.01, com0=np.zeros(3), goal_point0=np.zeros(2),
                     heading0=np.array([1.0, 0.0]), theta0=np.zeros(6), h0=np.zeros(6),
                     com=np.zeros((n, 3)), theta=z6, h=z6,
                     stable=np.ones(n, bool) if stable is None else stable,
                     speed=np.zeros(n), goal_point=gp, collision=col,
                     commands=np.zeros((n, 1)), cycles=n, duration=duration)


CLOSEST = FitnessSpec("obstacle", obstacle_cost="closest", goal_radius=0.1)


def test_reaching_costs_the_time_to_the_goal_times_the_radius_reached():
    """Reaching x = 0.92 at cycle 92 of 200: cost = 0.92 s * 0.08 m (d_min at the end)."""
    terms, total = score(_walk(np.linspace(0.01, 0.92, 92), 200), CLOSEST, SOURCE)
    assert terms["reached"] == 1.0 and terms["collided"] == 0.0
    assert terms["t_end"] == pytest.approx(0.92) and terms["d_min"] == pytest.approx(0.08)
    assert total == pytest.approx(-0.92 * 0.08)


def test_a_collision_costs_as_much_as_stopping_where_it_hit():
    """Hitting an obstacle at x = 0.5 after 50 of 200 cycles is charged t_max = 2 s at
    d = 0.5 m, exactly what walking there and standing until t_max costs; both cost less
    than standing at the start (2 s * 1 m) and more than getting closer (2 s * 0.3 m)."""
    hit = score(_walk(np.linspace(0.01, 0.5, 50), 200, collide=True), CLOSEST, SOURCE)
    stop = score(_walk(np.r_[np.linspace(0.01, 0.5, 50), np.full(150, 0.5)], 200),
                 CLOSEST, SOURCE)
    assert hit[0]["collided"] == 1.0 and hit[0]["reached"] == 0.0
    assert hit[1] == pytest.approx(-2.0 * 0.5) == pytest.approx(stop[1])
    stand = score(_walk(np.zeros(200), 200), CLOSEST, SOURCE)[1]
    closer = score(_walk(np.linspace(0.0, 0.7, 200), 200), CLOSEST, SOURCE)[1]
    assert stand == pytest.approx(-2.0) and closer == pytest.approx(-2.0 * 0.3)
    assert stand < hit[1] < closer


def test_a_collision_inside_the_goal_radius_is_not_reached():
    terms, total = score(_walk(np.linspace(0.01, 0.95, 95), 200, collide=True),
                         CLOSEST, SOURCE)
    assert terms["reached"] == 0.0 and total == pytest.approx(-2.0 * 0.05)


def test_the_stability_gate_divides_the_closest_cost():
    """Stable half of the cycles, stable_min 0.8, power 2: gate (0.5 / 0.8) ** 2."""
    stable = np.arange(200) % 2 == 0
    f = FitnessSpec("obstacle", obstacle_cost="closest", stable_min=0.8)
    terms, total = score(_walk(np.linspace(0.0, 0.6, 200), 200, stable=stable), f, SOURCE)
    assert terms["stable"] == 0.5 and terms["gate"] == pytest.approx((0.5 / 0.8) ** 2)
    assert total == pytest.approx(-2.0 * 0.4 / (0.5 / 0.8) ** 2)


def test_the_paper_score_is_the_default_and_a_bad_cost_name_is_refused():
    """The paper's: (d0 - d_end + S) / t_end + S; a 2 s walk to x = 0.6, stable: S = 2."""
    terms, total = score(_walk(np.linspace(0.003, 0.6, 200), 200),
                         FitnessSpec("obstacle"), SOURCE)
    assert "cost" not in terms
    assert total == pytest.approx((0.6 + 2.0) / 2.0 + 2.0)
    with pytest.raises(ValueError, match="obstacle_cost"):
        FitnessSpec("obstacle", obstacle_cost="nearest")


def test_a_miss_costs_miss_cost_more_so_every_reach_beats_every_near_miss():
    """t_max = 2 s, radius 0.1, miss_cost = t_max * radius = 0.2. Reaching on the last
    cycle costs 2 s * 0.1 m = 0.2; passing 0.105 m from the source 2 * 0.105 + 0.2; a
    collision 2 * 0.5 + 0.2. Without the charge the near miss (0.21) is almost a reach."""
    f = FitnessSpec("obstacle", obstacle_cost="closest", goal_radius=0.1, miss_cost=0.2)
    late = _walk(np.linspace(0.0045, 0.9, 200), 200)
    near = _walk(np.linspace(0.0045, 0.895, 200), 200)
    hit = _walk(np.linspace(0.01, 0.5, 50), 200, collide=True)
    assert score(late, f, SOURCE)[1] == pytest.approx(-0.2)
    assert score(near, f, SOURCE)[1] == pytest.approx(-(2.0 * 0.105 + 0.2))
    assert score(hit, f, SOURCE)[1] == pytest.approx(-(2.0 * 0.5 + 0.2))
    assert score(near, CLOSEST, SOURCE)[1] == pytest.approx(-2.0 * 0.105)
    gated = FitnessSpec("obstacle", obstacle_cost="closest", miss_cost=0.2, stable_min=0.8)
    half = _walk(np.linspace(0.0045, 0.895, 200), 200, stable=np.arange(200) % 2 == 0)
    assert score(half, gated, SOURCE)[1] == pytest.approx(-(0.21 + 0.2) / (0.5 / 0.8) ** 2)
    with pytest.raises(ValueError, match="miss_cost"):
        FitnessSpec("obstacle", obstacle_cost="closest", miss_cost=-1.0)
    with pytest.raises(ValueError, match="closest"):  # the paper's score has no misses
        FitnessSpec("obstacle", miss_cost=0.2)
