"""Fitness functions of paper §5: named terms and a documented total (larger is better).

All integrals are rectangle sums over control cycles (``dt`` = one cycle in seconds)
of the state *after* each cycle; derivatives are finite differences between cycles.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sgoce_dist.sim import gait
from sgoce_dist.sim.goals import goal_seeking, obstacle_avoidance
from sgoce_dist.sim.model import LEGS
from sgoce_dist.sim.trace import Recording

FITNESS_NAMES = ("locomotion", "speed", "goal", "obstacle", "switch")
OBSTACLE_COSTS = ("paper", "closest")
STOP_SCORES = ("sum", "share")


@dataclass(frozen=True)
class FitnessSpec:
    """Which fitness to compute, with its constants.

    Attributes:
        name: one of ``locomotion``, ``speed``, ``goal``, ``obstacle``.
        epsilon: weight of the leg-motion term of ``locomotion`` (rad and m per s).
        k: weight of stability in the speed-control reward r = k s - |v|.
        command_threshold: ``command.0`` above this counts as True.
        walk_weight: weight of the forward distance walked while ``command.0`` is False in
            ``speed``'s reward (0 = the paper's fitness, which pays only the True
            intervals and so lets a module stop the walker for good).
        goal_radius: X within this distance of the source = goal reached, m.
        stable_weight: weight of the time-stable integral in ``obstacle`` (1 = paper).
        obstacle_cost: ``obstacle``'s score: ``paper`` (the paper's) or ``closest``, the
            goal stage's cost with a collision charged as if the animat had stayed where it
            hit until ``t_max``; the stability gate applies to it as to ``goal``'s (see
            :mod:`sgoce_dist.sim.goals`).
        miss_cost: added to the ``closest`` cost of an arena whose goal is not reached
            (missed or collided), s·m: at ``t_max * goal_radius`` or more, every reach
            costs less than every miss, however near (0 = no charge).
        stability: share of ``locomotion``'s distance paid only while stable: ``x`` counts
            ``(1 - stability + stability * s_bar)`` with ``s_bar`` the stable fraction of
            the cycles (0 = the paper's fitness; 1 = distance times stable fraction).
        stable_min: a stability gate on ``locomotion``'s distance: with ``stable_min`` > 0,
            ``x`` is further multiplied by ``min(1, s_bar / stable_min) ** stable_power``, so
            a walker stable less than ``stable_min`` of the time loses distance steeply
            (0 = no gate); on ``goal``'s cost and ``obstacle``'s ``closest`` cost, which are
            divided by it (see :func:`~sgoce_dist.sim.goals.goal_seeking`).
        stable_power: exponent of the stability gate (see ``stable_min``).
        lift_min: a stepping factor on ``locomotion``'s distance: with ``lift_min`` > 0,
            ``x`` is further multiplied by the mean over the legs of ``min(1, u_p /
            lift_min)``, ``u_p`` the fraction of the cycles foot p is higher than
            ``lift_height``, so feet that never clear the ground (a shuffle) lose the
            distance (0 = no factor).
        lift_height: foot slide above which a foot counts as lifted for ``lift_min`` and
            ``tripod``, m.
        tripod: a coordination factor on ``locomotion``'s distance: when True, ``x`` is
            further multiplied by :func:`sgoce_dist.sim.gait.tripod_factor` of the
            lifted-feet raster (1 for a tripod within ``tripod_tol``, falling to 0 per leg
            at twice ``tripod_tol`` off its tripod phase or not stepping; False = no
            factor).
        tripod_tol: phase tolerance of ``tripod``, in cycles of L1.
        distance_cap: a ceiling on the distance ``locomotion``'s share pays: with
            ``distance_cap`` > 0 the share counts ``min(x, distance_cap)``, so once a walker
            is that fast only stability and stepping raise its fitness (0 = no cap), m.
        distance_min: a pace factor on ``locomotion``'s distance: with ``distance_min`` > 0,
            the share is further multiplied by ``clip(x / distance_min, 0, 1)``, so below
            ``distance_min`` distance pays quadratically and a slow, stable walker gains
            more from walking faster than from standing steadier (0 = no factor), m.
        walk_min, pass_score, pulse_cycles, s1_window, s2_gap: the ``switch`` stage's
            conditional evaluation (:mod:`sgoce_dist.sim.switch`): distance that counts as
            walking (m), score that passes a phase, stimulus pulse length (cycles), range
            of the S1 cycle, range of the S1-to-S2 gap (cycles).
        walk_through: the ``switch`` stage's first phase also asks the animat to walk on
            after the cycle S1 would come: ``walk_min`` scaled to the time left, so one
            that walks ``walk_min`` and then stands whatever the stimuli does not pass
            (False = only the whole distance counts).
        walk_at_s1: the ``switch`` stage's first phase also asks the animat to be walking
            in the second before the cycle S1 would come, at least ``walk_min / T`` per
            second, so one still standing when S1 comes does not pass (False = no check).
        stop_score: how the ``switch`` stage scores its second phase: ``sum`` (the boolean
            stage's reward normalised by the animat's own phase-1 walk) or ``share`` (the
            share of that walk the stop removes, times the stable fraction), see
            :mod:`sgoce_dist.sim.switch`.
    """

    name: str = "locomotion"
    epsilon: float = 1e-3
    k: float = 0.01
    command_threshold: float = 0.5
    walk_weight: float = 0.0
    goal_radius: float = 0.1
    stable_weight: float = 1.0
    obstacle_cost: str = "paper"
    miss_cost: float = 0.0
    stability: float = 0.0
    stable_min: float = 0.0
    stable_power: float = 2.0
    lift_min: float = 0.0
    lift_height: float = 0.01
    tripod: bool = False
    tripod_tol: float = 0.1
    distance_cap: float = 0.0
    distance_min: float = 0.0
    walk_min: float = 0.3
    pass_score: float = 0.8
    pulse_cycles: int = 20
    s1_window: tuple[int, int] = (200, 400)
    s2_gap: tuple[int, int] = (150, 300)
    walk_through: bool = False
    walk_at_s1: bool = False
    stop_score: str = "sum"

    def __post_init__(self) -> None:
        object.__setattr__(self, "s1_window", tuple(int(v) for v in self.s1_window))
        object.__setattr__(self, "s2_gap", tuple(int(v) for v in self.s2_gap))
        for name in ("s1_window", "s2_gap"):
            lo, hi = getattr(self, name)
            if not 0 <= lo <= hi:
                raise ValueError(f"FitnessSpec.{name} must be (lo, hi) with 0 <= lo <= hi")
        if self.obstacle_cost not in OBSTACLE_COSTS:
            raise ValueError(f"FitnessSpec.obstacle_cost must be one of {OBSTACLE_COSTS}, "
                             f"got {self.obstacle_cost!r}")
        if self.stop_score not in STOP_SCORES:
            raise ValueError(f"FitnessSpec.stop_score must be one of {STOP_SCORES}, "
                             f"got {self.stop_score!r}")
        if self.name not in FITNESS_NAMES:
            raise ValueError(f"unknown fitness {self.name!r}; expected one of {FITNESS_NAMES}")
        if not 0.0 <= self.stability <= 1.0:
            raise ValueError(f"FitnessSpec.stability must be in [0, 1], got {self.stability!r}")
        if not 0.0 <= self.stable_min <= 1.0:
            raise ValueError(f"FitnessSpec.stable_min must be in [0, 1], got {self.stable_min!r}")
        if not self.stable_power >= 0.0:
            raise ValueError(f"FitnessSpec.stable_power must be >= 0, got {self.stable_power!r}")
        if not 0.0 <= self.lift_min <= 1.0:
            raise ValueError(f"FitnessSpec.lift_min must be in [0, 1], got {self.lift_min!r}")
        for name in ("walk_through", "walk_at_s1"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"FitnessSpec.{name} must be true or false, "
                                 f"got {getattr(self, name)!r}")
        if not isinstance(self.tripod, bool):
            raise ValueError(f"FitnessSpec.tripod must be true or false, got {self.tripod!r}")
        if not 0.0 < self.tripod_tol <= 0.25:
            raise ValueError(
                f"FitnessSpec.tripod_tol must be in (0, 0.25], got {self.tripod_tol!r}")
        if not self.distance_cap >= 0.0:
            raise ValueError(
                f"FitnessSpec.distance_cap must be >= 0, got {self.distance_cap!r}")
        if not self.distance_min >= 0.0:
            raise ValueError(
                f"FitnessSpec.distance_min must be >= 0, got {self.distance_min!r}")
        if not self.miss_cost >= 0.0:
            raise ValueError(f"FitnessSpec.miss_cost must be >= 0, got {self.miss_cost!r}")
        if self.miss_cost and self.obstacle_cost != "closest":
            raise ValueError("FitnessSpec.miss_cost applies to obstacle_cost = \"closest\" "
                             "only")
        if not self.walk_weight >= 0.0:
            raise ValueError(
                f"FitnessSpec.walk_weight must be >= 0, got {self.walk_weight!r}")

    @property
    def task(self) -> Task:
        """The :class:`Task` this fitness names."""
        return TASKS[self.name]

    @property
    def stops_at_goal(self) -> bool:
        """Whether the evaluation ends when X reaches the goal."""
        return self.task.stops_at_goal

    @property
    def stops_at_collision(self) -> bool:
        """Whether the evaluation ends when the torso hits an obstacle."""
        return self.task.stops_at_collision


def as_fitness(f: str | FitnessSpec) -> FitnessSpec:
    """A FitnessSpec from a name or a spec."""
    return f if isinstance(f, FitnessSpec) else FitnessSpec(name=f)


def _forward(rec: Recording) -> float:
    if rec.cycles == 0:
        return 0.0
    return float(np.dot(rec.com[-1, :2] - rec.com0[:2], rec.heading0))


def locomotion(rec: Recording, f: FitnessSpec) -> tuple[dict[str, float], float]:
    """f = x(T) * (1 - a + a * s_bar) * g * l + eps * integral sum_p (|dtheta_p/dt| + |dh_p/dt|) dt.

    x is the CoM displacement along the initial heading (at most ``f.distance_cap`` in the
    share when the cap is on; the term ``x`` is always the true displacement), ``a`` =
    ``f.stability`` (0, the paper's fitness, by default), ``s_bar`` the stable fraction of
    the cycles, ``g`` the stability gate ``min(1, s_bar / f.stable_min) ** f.stable_power``
    (1 when ``stable_min`` = 0, the default) and ``l`` the stepping factor: the mean over legs of
    ``min(1, u_p / f.lift_min)``, ``u_p`` the fraction of cycles foot p is above
    ``f.lift_height`` (1 when ``lift_min`` = 0, the default); with ``f.tripod`` the share is
    also multiplied by the tripod factor ``c`` of the lifted-feet raster
    (:func:`sgoce_dist.sim.gait.tripod_factor`) and with ``f.distance_min`` > 0 by the pace
    factor ``p = clip(x / f.distance_min, 0, 1)``. Terms: ``x``, ``motion``, ``stable``
    (``s_bar``) when ``a > 0`` or the gate is on, ``gate`` (``g``), ``lift`` (``l``),
    ``tripod`` (``c``) and ``pace`` (``p``) when they are on.
    """
    th = np.vstack([rec.theta0, rec.theta])
    h = np.vstack([rec.h0, rec.h])
    motion = float(np.abs(np.diff(th, axis=0)).sum() + np.abs(np.diff(h, axis=0)).sum())
    x = _forward(rec)
    terms = {"x": x, "motion": motion}
    x_paid = min(x, f.distance_cap) if f.distance_cap > 0.0 else x
    if (f.stability == 0.0 and f.stable_min == 0.0 and f.lift_min == 0.0 and not f.tripod
            and f.distance_min == 0.0):
        return terms, x_paid + f.epsilon * motion
    share = x_paid
    if f.stability > 0.0 or f.stable_min > 0.0:
        s_bar = float(np.mean(rec.stable)) if len(rec.stable) else 0.0
        terms["stable"] = s_bar
        share = x_paid * (1.0 - f.stability + f.stability * s_bar)
        if f.stable_min > 0.0:
            terms["gate"] = min(1.0, s_bar / f.stable_min) ** f.stable_power
            share *= terms["gate"]
    lifted = rec.h > f.lift_height   # (cycles, legs): the raster both factors read
    if f.lift_min > 0.0:
        up = lifted.mean(axis=0) if rec.cycles else np.zeros(rec.h.shape[1])
        terms["lift"] = float(np.minimum(1.0, up / f.lift_min).mean())
        share *= terms["lift"]
    if f.tripod:
        g = gait.raster_phases(lifted.T, LEGS, rec.dt)
        terms["tripod"] = gait.tripod_factor(g, f.tripod_tol)
        share *= terms["tripod"]
    if f.distance_min > 0.0:
        terms["pace"] = min(1.0, max(0.0, x / f.distance_min))
        share *= terms["pace"]
    return terms, share + f.epsilon * motion


def speed_control(rec: Recording, f: FitnessSpec) -> tuple[dict[str, float], float]:
    """f = integral r dt, r = k s(t) - |v(t)| while command.0 is True, else 0 (the paper's);
    plus ``f.walk_weight`` times ``walk_off``, the CoM's displacement along the initial
    heading summed over the cycles where the command is False.

    Terms: ``reward`` (the paper's integral), ``stable_on`` (s-time while True),
    ``moved_on`` (path length while True), ``x`` (forward displacement, for information),
    and ``walk_off`` when ``walk_weight`` > 0.
    """
    on = rec.commands[:, 0] > f.command_threshold
    stable_on = float(rec.stable[on].sum() * rec.dt)
    moved_on = float(rec.speed[on].sum() * rec.dt)
    reward = f.k * stable_on - moved_on
    terms = {"reward": reward, "stable_on": stable_on, "moved_on": moved_on,
             "x": _forward(rec)}
    if f.walk_weight == 0.0:
        return terms, reward
    com = np.vstack([rec.com0[None, :2], rec.com[:, :2]])
    step = np.diff(com, axis=0) @ rec.heading0   # forward displacement of each cycle
    terms["walk_off"] = float(step[~on].sum())
    return terms, reward + f.walk_weight * terms["walk_off"]


Scorer = Callable[[Recording, FitnessSpec, "np.ndarray | None"], tuple[dict[str, float], float]]


@dataclass(frozen=True)
class Task:
    """What one fitness asks of a simulation: how a recording is scored and when an
    evaluation ends before ``t_max``.

    Attributes:
        name: the ``fitness`` key of an experiment.
        scorer: ``(recording, spec, odour source) -> (terms, total)``; None for a task that
            is not one recording's score (``switch``: :mod:`sgoce_dist.sim.switch` runs
            its phases and scores them).
        stops_at_goal: the evaluation ends when X reaches the odour source.
        stops_at_collision: the evaluation ends when the torso hits an obstacle.
        phased: several simulations per evaluation (:mod:`sgoce_dist.sim.switch`).
    """

    name: str
    scorer: Scorer | None
    stops_at_goal: bool = False
    stops_at_collision: bool = False
    phased: bool = False


TASKS: dict[str, Task] = {t.name: t for t in (
    Task("locomotion", lambda rec, f, _src: locomotion(rec, f)),
    Task("speed", lambda rec, f, _src: speed_control(rec, f)),
    Task("goal", goal_seeking, stops_at_goal=True),
    Task("obstacle", obstacle_avoidance, stops_at_goal=True, stops_at_collision=True),
    Task("switch", None, phased=True),
)}
assert tuple(TASKS) == FITNESS_NAMES


def score(rec: Recording, f: FitnessSpec, source: np.ndarray | None
          ) -> tuple[dict[str, float], float]:
    """Terms and total of fitness ``f`` for a trimmed recording."""
    scorer = f.task.scorer
    if scorer is None:
        raise ValueError(f"the {f.name} fitness is a phased evaluation "
                         "(sgoce_dist.sim.switch.evaluate_switch), not one recording's score")
    return scorer(rec, f, source)
