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


# ---------------------------------------------------------------- classification by phase
GAIT_CLASSES = ("tripod", "wave", "bound", "irregular", "standing")
"""Labels of :func:`classify`: ``tripod``; ``wave`` (metachronal: each side's legs in
sequence, the sides not in phase); ``bound`` (left and right in phase: bounds and leaps);
``irregular`` (steps without a consistent phase pattern); ``standing``."""


@dataclass(frozen=True)
class GaitClass:
    """A gait described by its legs' relative phases (see :func:`classify`).

    Attributes:
        label: one of :data:`GAIT_CLASSES`.
        period: median time between L1's swing onsets, s (nan if L1 steps < 2 times).
        phases: per leg, circular-mean phase of its swing onsets relative to L1, in [0, 1).
        locking: per leg, length of that circular mean in [0, 1] (1 = always at the same
            phase of L1's cycle).
        steps: per leg, number of swing onsets.
    """

    label: str
    period: float
    phases: dict[str, float]
    locking: dict[str, float]
    steps: dict[str, int]


def debounce(raised: np.ndarray, min_run: int) -> np.ndarray:
    """A (T,) raised/down series with down gaps, then raised runs, shorter than
    ``min_run`` cycles removed (gaps filled first, so a swing with a flicker stays one)."""
    out = np.asarray(raised, bool).copy()
    for value in (False, True):
        edges = np.flatnonzero(np.diff(out.astype(np.int8)) != 0) + 1
        starts = np.concatenate(([0], edges))
        ends = np.concatenate((edges, [out.size]))
        for a, b in zip(starts, ends, strict=True):
            if out[a] == value and b - a < min_run and a > 0 and b < out.size:
                out[a:b] = not value
    return out


def swing_onsets(raised: np.ndarray, min_run: int) -> np.ndarray:
    """Cycles at which a (debounced) leg is lifted: down -> raised transitions."""
    r = debounce(raised, min_run).astype(np.int8)
    return np.flatnonzero(np.diff(r) == 1) + 1


def _circ_dist(a: float, b: float) -> float:
    d = abs((a - b) % 1.0)
    return min(d, 1.0 - d)


def _circ_mean(ph: np.ndarray) -> tuple[float, float]:
    z = np.exp(2j * np.pi * ph).mean() if ph.size else 0j
    return float(np.angle(z) / (2 * np.pi) % 1.0), float(abs(z))


def classify(trace: Trace, skip: int = 0, debounce_s: float = 0.05, tol: float = 0.15,
             min_steps: int = 3, min_locking: float = 0.5) -> GaitClass:
    """Classify a gait from its leg-up raster by the legs' phases relative to L1.

    Phases come from :func:`raster_phases` (on ``trace.leg_up`` from cycle ``skip``).
    Labels, first match wins: ``standing`` (fewer than 3 legs step); ``irregular`` (a
    stepping leg locked below ``min_locking``); ``tripod`` (all six step; L1, R2, L3
    within ``tol`` of one phase, R1, L2, R3 within ``tol`` of the opposite one);
    ``bound`` (every left/right pair either both idle or in phase within ``tol``, at
    least two pairs stepping: bounds, pronks and leaps with the front legs held up);
    ``wave`` (all six step, each side's three legs at phases >= ``tol`` apart, in the
    same order on both sides); else ``irregular``.
    """
    g = raster_phases(trace.leg_up[:, skip:], trace.legs, trace.dt, debounce_s, min_steps)
    stepping = {leg for leg, k in g.steps.items() if k >= min_steps}
    label = _label(g.phases, g.locking, stepping, min_locking, tol)
    return GaitClass(label, g.period, g.phases, g.locking, g.steps)


def raster_phases(up: np.ndarray, legs: tuple[str, ...], dt: float,
                  debounce_s: float = 0.05, min_steps: int = 3) -> GaitClass:
    """Period and per-leg phases of a (legs, T) raised/down raster (label left empty).

    Swing onsets per leg come from the debounced raster (raised runs and gaps shorter
    than ``debounce_s`` ignored); a leg *steps* if it has ``min_steps`` onsets. The
    reference leg is L1, or the first stepping leg of L1 R1 L2 R2 L3 R3 when L1 does not
    step; an onset at cycle t inside its cycle [o_k, o_k+1) has phase
    (t - o_k) / (o_k+1 - o_k), and a leg's phase is the circular mean of its onsets'
    phases (``locking`` = the mean's length); a leg that does not step has phase nan
    and locking 0.
    """
    legs = list(legs)
    n = max(1, int(round(debounce_s / dt)))
    onsets = {leg: swing_onsets(up[i], n) for i, leg in enumerate(legs)}
    steps = {leg: int(o.size) for leg, o in onsets.items()}
    stepping = {leg for leg, k in steps.items() if k >= min_steps}
    ref_leg = next((leg for leg in ("L1", "R1", "L2", "R2", "L3", "R3") if leg in stepping),
                   "L1")
    ref = onsets[ref_leg]
    period = float(np.median(np.diff(ref)) * dt) if ref.size >= 2 else float("nan")
    phases, locking = {}, {}
    for leg, o in onsets.items():
        o = o[(o >= ref[0]) & (o < ref[-1])] if ref.size >= 2 else o[:0]
        if leg not in stepping or not o.size:
            phases[leg], locking[leg] = float("nan"), 0.0
            continue
        k = np.searchsorted(ref, o, side="right") - 1
        phases[leg], locking[leg] = _circ_mean((o - ref[k]) / (ref[k + 1] - ref[k]))
    return GaitClass("", period, phases, locking, steps)


def tripod_factor(g: GaitClass, tol: float, min_locking: float = 0.5) -> float:
    """How close a gait's phases are to a tripod's, in [0, 1] (1 = a tripod within ``tol``).

    Tripod A's phase ``a`` is the circular mean of L1, R2 and L3's phases; each leg's
    target is ``a`` (tripod A) or ``a + 0.5`` (tripod B). Leg p scores
    ``clip(2 - d_p / tol, 0, 1) * min(1, locking_p / min_locking)``, d_p the circular
    distance of its phase from its target: 1 within ``tol``, 0 at twice ``tol`` or
    further; a leg that does not step scores 0. The factor is the mean over the legs, so
    a walker on four legs keeps at most 4/6 and a metachronal wave (legs a sixth of a
    cycle from a tripod's phases) 5/9 with ``tol`` = 0.1.
    """
    if not 0.0 < tol <= 0.25:
        raise ValueError(f"tripod tolerance must be in (0, 0.25], got {tol!r}")
    group_a = [g.phases[leg] for leg in ("L1", "R2", "L3") if np.isfinite(g.phases[leg])]
    if not group_a:
        return 0.0
    a = _circ_mean(np.array(group_a))[0]
    total = 0.0
    for leg, ph in g.phases.items():
        if not np.isfinite(ph):
            continue
        d = _circ_dist(ph, a + (0.0 if TRIPOD_SIGN[leg] > 0 else 0.5))
        total += (min(1.0, max(0.0, 2.0 - d / tol))
                  * min(1.0, g.locking[leg] / min_locking))
    return total / len(g.phases)


def _label(p: dict[str, float], locking: dict[str, float], stepping: set[str],
           min_locking: float, tol: float) -> str:
    if len(stepping) < 3:
        return "standing"
    if min(locking[leg] for leg in stepping) < min_locking:
        return "irregular"
    if len(stepping) == 6:
        a = _circ_mean(np.array([p["L1"], p["R2"], p["L3"]]))[0]
        if all(_circ_dist(p[leg], a) <= tol for leg in ("L1", "R2", "L3")) and all(
                _circ_dist(p[leg], a + 0.5) <= tol for leg in ("R1", "L2", "R3")):
            return "tripod"
    pairs = [(f"L{i}", f"R{i}") for i in (1, 2, 3)]
    both = [(lft, rgt) for lft, rgt in pairs if lft in stepping and rgt in stepping]
    if len(both) >= 2 and all((lft in stepping) == (rgt in stepping) for lft, rgt in pairs) \
            and all(_circ_dist(p[lft], p[rgt]) <= tol for lft, rgt in both):
        return "bound"
    if len(stepping) < 6:
        return "irregular"
    orders = []
    for side in "LR":
        ph = [p[f"{side}{i}"] for i in (1, 2, 3)]
        if min(_circ_dist(ph[i], ph[j]) for i, j in ((0, 1), (1, 2), (0, 2))) < tol:
            return "irregular"
        d12, d23 = (ph[1] - ph[0]) % 1.0, (ph[2] - ph[1]) % 1.0
        orders.append(d12 + d23 < 1.0)  # 1 -> 2 -> 3 within one cycle, vs the reverse
    return "wave" if orders[0] == orders[1] else "irregular"
