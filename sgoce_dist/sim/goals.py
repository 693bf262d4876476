"""The odour-source fitnesses of paper §5.4 and §5.5 (goal seeking, obstacle avoidance):
named terms and a total, larger is better; :mod:`sgoce_dist.sim.fitness` dispatches to them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sgoce_dist.sim.trace import Recording

if TYPE_CHECKING:
    from sgoce_dist.sim.fitness import FitnessSpec

__all__ = ["GATE_FLOOR", "goal_seeking", "obstacle_avoidance", "obstacle_closest"]


def goal_seeking(rec: Recording, f: FitnessSpec, source: np.ndarray | None
                 ) -> tuple[dict[str, float], float]:
    """f = t_end * min_t d(X(t), S), minimised; total = -f (the paper's).

    ``t_end`` is the time the evaluation stopped (goal reached or t_max). With the
    stability gate on (``f.stable_min`` > 0, off by default) the cost is divided by
    ``g = max(GATE_FLOOR, min(1, s_bar / f.stable_min) ** f.stable_power)``, s_bar the
    stable fraction of the cycles: a seeker that reaches the goal by falling towards it
    pays for it. Terms: ``t_end``, ``d_min``, ``reached`` (0/1), ``cost`` (the paper's
    f), and ``stable``, ``gate`` with the gate on.
    """
    if source is None:
        raise ValueError("goal-seeking fitness needs an environment with an odour source")
    d = _goal_dist(rec, source)
    d_min = float(d.min())
    t_end = rec.cycles * rec.dt
    cost = t_end * d_min
    terms = {"t_end": t_end, "d_min": d_min, "reached": float(d_min <= f.goal_radius),
             "cost": cost}
    return terms, _gated(rec, f, terms, cost)


def _gated(rec: Recording, f: FitnessSpec, terms: dict[str, float], cost: float) -> float:
    """``-cost``, divided by the stability gate when ``f.stable_min`` > 0 (adds the
    ``stable`` and ``gate`` terms)."""
    if f.stable_min == 0.0:
        return -cost
    terms["stable"] = float(np.mean(rec.stable)) if len(rec.stable) else 0.0
    terms["gate"] = max(GATE_FLOOR,
                        min(1.0, terms["stable"] / f.stable_min) ** f.stable_power)
    return -cost / terms["gate"]


GATE_FLOOR = 0.01
"""The smallest stability gate of the goal fitness (a seeker never stable costs 100 times
the paper's cost, not infinitely much)."""


def obstacle_avoidance(rec: Recording, f: FitnessSpec, source: np.ndarray | None
                       ) -> tuple[dict[str, float], float]:
    """Paper §5.5: f = (d(X0, S) - d(X_end, S) + S_int) / t_end + w_s * S_int.

    ``S_int`` = integral of s(t) dt; when the goal is reached, the remaining time to
    t_max counts as stable (reaching the goal early is not penalised); a collision ends
    the integral. Terms: ``approach`` (distance gained), ``t_end``, ``stable_time``,
    ``reached``, ``collided``.
    """
    if source is None:
        raise ValueError("obstacle-avoidance fitness needs an environment with an odour source")
    if f.obstacle_cost == "closest":
        return obstacle_closest(rec, f, source)
    d = _goal_dist(rec, source)
    d0 = float(np.hypot(*(rec.goal_point0 - source)))
    d_end = float(d[-1]) if d.size else d0
    reached = bool(d.size and d_end <= f.goal_radius)
    collided = bool(rec.collision.any())
    stable_time = float(rec.stable.sum() * rec.dt)
    if reached:
        stable_time += (rec.duration - rec.cycles) * rec.dt
    t_end = max(rec.cycles * rec.dt, rec.dt)
    approach = d0 - d_end
    total = (approach + stable_time) / t_end + f.stable_weight * stable_time
    return {"approach": approach, "t_end": t_end, "stable_time": stable_time,
            "reached": float(reached), "collided": float(collided)}, total


def obstacle_closest(rec: Recording, f: FitnessSpec, source: np.ndarray
                     ) -> tuple[dict[str, float], float]:
    """Our obstacle score: cost = T * min_t d(X(t), S), minimised; total = -cost.

    ``T`` is the time the goal was reached, else ``t_max``: a collision ends the
    simulation but is charged as if the animat had stayed at its closest point until
    ``t_max``, so hitting an obstacle is never cheaper than stopping in front of it, and
    every step that gets closer to the source, round an obstacle too, lowers the cost
    (the paper's score pays standing still, which its stable walker never did: up to
    ``t_max`` of stable time against about 1 for reaching the goal). With the stability
    gate (``f.stable_min`` > 0) the cost is divided by it as for ``goal``. An arena whose
    goal is not reached costs ``f.miss_cost`` more (before the gate divides). Terms:
    ``t_end``, ``d_min``, ``reached`` (0/1, within the goal radius without a
    collision), ``collided``, ``cost``, and ``stable``, ``gate`` with the gate on.
    """
    d = _goal_dist(rec, source)
    d_min = float(d.min())
    collided = bool(rec.collision.any())
    reached = d_min <= f.goal_radius and not collided
    t_end = rec.cycles * rec.dt
    cost = t_end * d_min if reached else rec.duration * rec.dt * d_min + f.miss_cost
    terms = {"t_end": t_end, "d_min": d_min, "reached": float(reached),
             "collided": float(collided), "cost": cost}
    return terms, _gated(rec, f, terms, cost)


def _goal_dist(rec: Recording, source: np.ndarray) -> np.ndarray:
    g = np.vstack([rec.goal_point0[None], rec.goal_point])
    return np.hypot(g[:, 0] - source[0], g[:, 1] - source[1])
