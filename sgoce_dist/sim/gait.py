"""Gait analysis of a Trace: speed, stability, falls and a tripod score."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sgoce_dist.sim.trace import Trace

TRIPOD_SIGN = {"L1": 1.0, "R2": 1.0, "L3": 1.0, "R1": -1.0, "L2": -1.0, "R3": -1.0}
"""+1 for tripod A (L1, R2, L3), -1 for tripod B (R1, L2, R3)."""


@dataclass(frozen=True)
class GaitStats:
    """Summary of a gait (see the functions below for definitions)."""

    speed: float
    distance: float
    stable_fraction: float
    falls: int
    tripod: float


def speed(trace: Trace) -> float:
    """Mean horizontal CoM speed, m/s (as recorded in the trace)."""
    return trace.speed


def stable_fraction(trace: Trace) -> float:
    """Fraction of cycles with s(t) = 1 (0 for an empty trace)."""
    return float(trace.stable.mean()) if trace.cycles else 0.0


def falls(trace: Trace, min_cycles: int = 10) -> int:
    """Number of stable -> unstable transitions whose unstable run lasts >= ``min_cycles``.

    Short losses of support (a foot lifting a cycle early) are not falls; an unstable
    run at the very start (the animat settling) is not counted either.
    """
    s = trace.stable.astype(np.int8)
    if s.size == 0:
        return 0
    edges = np.flatnonzero(np.diff(s) != 0) + 1
    starts = np.concatenate(([0], edges))
    ends = np.concatenate((edges, [s.size]))
    return int(sum(1 for a, b in zip(starts, ends, strict=True)
                   if a > 0 and s[a] == 0 and b - a >= min_cycles))


def tripod_score(trace: Trace, skip: int = 0) -> float:
    """Tripod coordination in [-1, 1] from the leg-up raster.

    With u_p(t) = +-1 (raised / down) for leg p, the score is the mean over leg pairs of
    sign_p sign_q corr(u_p, u_q), sign = +1 for tripod A (L1, R2, L3) and -1 for
    tripod B: 1 = perfect alternating tripod, 0 = uncorrelated, negative = other gaits
    (all legs in phase -- a leap -- gives (6 - 9) / 15 = -0.2). A leg that never
    changes state contributes 0 to its pairs.
    """
    up = trace.leg_up[:, skip:].astype(float) * 2 - 1
    if up.shape[1] < 2:
        return 0.0
    z = up - up.mean(axis=1, keepdims=True)
    sd = np.sqrt((z**2).mean(axis=1))
    ok = sd > 1e-12
    zn = np.where(ok[:, None], z / np.where(ok, sd, 1.0)[:, None], 0.0)
    corr = zn @ zn.T / up.shape[1]
    sign = np.array([TRIPOD_SIGN[leg] for leg in trace.legs])
    pairs = np.triu_indices(len(sign), k=1)
    return float(np.mean((corr * np.outer(sign, sign))[pairs]))


def analyse(trace: Trace, min_fall_cycles: int = 10, skip: int = 0) -> GaitStats:
    """All gait statistics of a trace."""
    return GaitStats(speed=speed(trace), distance=trace.distance,
                     stable_fraction=stable_fraction(trace),
                     falls=falls(trace, min_fall_cycles), tripod=tripod_score(trace, skip))
