"""Arenas drawn per evaluation: each training arena mirrored and its obstacles shifted,
from the evaluation's seed, so that a controller cannot learn one fixed route.

A fixed training set can be passed by a rule that ignores the sensors: five arenas with
the obstacle on the left, right or ahead were cleared by a module that always detours
to the right. With ``mirror``, each arena of an evaluation is reflected about the
animat's axis (y -> -y: obstacles, sources and the start pose) with probability 1/2; with
``jitter`` > 0, each obstacle is then moved by (dx, dy) drawn uniformly from
[-jitter, jitter]^2 (the sources stay where they are). The draw of arena ``i`` comes from
``SeedSequence([seed, ARENA_STREAM, i])``: the same evaluation seed gives the same arenas
on every worker, in ``replay`` and in ``resume``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from sgoce_dist.sim.environment import Circle, Environment, OdourSource, Polygon

ARENA_STREAM = 11  # SeedSequence([seed, 11, i]) draws arena i of an evaluation


@dataclasses.dataclass(frozen=True)
class ArenaDraw:
    """How the arenas of an evaluation are drawn: ``mirror`` (each reflected with
    probability 1/2) and ``jitter`` (m: each obstacle moved by up to that much in x and
    in y)."""

    mirror: bool = False
    jitter: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.mirror, bool):
            raise ValueError(f"arena_mirror must be true or false, got {self.mirror!r}")
        if not (isinstance(self.jitter, int | float) and 0.0 <= self.jitter < 1.0):
            raise ValueError(f"arena_jitter must be a number of metres in [0, 1), "
                             f"got {self.jitter!r}")

    @property
    def active(self) -> bool:
        """Whether anything is drawn at all."""
        return self.mirror or self.jitter > 0.0


def mirrored(env: Environment) -> Environment:
    """``env`` reflected about the x axis (y -> -y); polygons keep counter-clockwise
    vertices (a reflection reverses the order)."""
    obstacles = []
    for ob in env.obstacles:
        if isinstance(ob, Circle):
            obstacles.append(dataclasses.replace(ob, y=-ob.y))
        else:
            obstacles.append(Polygon(tuple((x, -y) for x, y in reversed(ob.vertices)),
                                     ob.height))
    x, y, yaw = env.start
    return dataclasses.replace(
        env, obstacles=tuple(obstacles), start=(x, -y, -yaw),
        sources=tuple(OdourSource(s.x, -s.y, s.strength) for s in env.sources))


def shifted(ob: Circle | Polygon, dx: float, dy: float) -> Circle | Polygon:
    """An obstacle moved by (dx, dy)."""
    if isinstance(ob, Circle):
        return dataclasses.replace(ob, x=ob.x + dx, y=ob.y + dy)
    return Polygon(tuple((x + dx, y + dy) for x, y in ob.vertices), ob.height)


def drawn_arena(env: Environment, seed: int, index: int, draw: ArenaDraw) -> Environment:
    """Arena ``index`` of the evaluation with seed ``seed`` (module docstring)."""
    if not draw.active:
        return env
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(
        [int(seed) & (2**63 - 1), ARENA_STREAM, int(index)])))
    flip = bool(rng.random() < 0.5)  # drawn even without mirror: jitter alone is the same
    if draw.mirror and flip:
        env = mirrored(env)
    if draw.jitter > 0.0 and env.obstacles:
        d = rng.uniform(-draw.jitter, draw.jitter, size=(len(env.obstacles), 2))
        env = dataclasses.replace(env, obstacles=tuple(
            shifted(ob, float(dx), float(dy)) for ob, (dx, dy) in zip(env.obstacles, d,
                                                                       strict=True)))
    return env


def drawn_arenas(envs: Sequence[Environment], seed: int, draw: ArenaDraw
                 ) -> tuple[Environment, ...]:
    """Every arena of the evaluation with seed ``seed``."""
    return tuple(drawn_arena(e, seed, i, draw) for i, e in enumerate(envs))
