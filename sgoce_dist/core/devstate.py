"""Development, part 2: the cell arrays of a growing network.

Cells are rows of a float array ``F`` (position, local frame, bias, tau) and an int array
``I`` (module, kind, lineage); connections are a dense weight matrix ``A[pre, post]``.
Rows ``0 .. n_fixed-1`` are the setup's motoneurons then sensory cells; then come the
precursors and, in birth order, their descendants.
"""

from __future__ import annotations

import numpy as np

from .devcompile import SHIFT
from .substrate import DevConfig, Setup

INTERNEURON, MOTONEURON, SENSOR = 0, 1, 2
"""Cell kinds (same codes as ``NetworkSpec.kind``)."""

# columns of the per-cell float array F and int array I
X, Y, E1X, E1Y, E2X, E2Y, BIAS, TAU = range(8)
MOD, KIND, LIN = range(3)


class SetupCache:
    """Config-independent arrays derived from a setup (see :func:`setup_cache`)."""

    def __init__(self, setup: Setup) -> None:
        nm, ns, npr = len(setup.motors), len(setup.sensors), len(setup.precursors)
        self.n_fixed = nf = nm + ns
        cells = [*setup.motors, *setup.sensors, *setup.precursors]
        n = len(cells)
        F = np.zeros((n, 8))
        F[:, :2] = np.array([c.pos for c in cells], dtype=np.float64).reshape(n, 2)
        for j, p in enumerate(setup.precursors):
            (F[nf + j, E1X], F[nf + j, E1Y]), (F[nf + j, E2X], F[nf + j, E2Y]) = p.basis()
        F[:nm, BIAS] = [m.bias for m in setup.motors]
        F[:nm, TAU] = [m.tau for m in setup.motors]
        F[nm:nf, TAU] = 1.0
        self.F = F
        self.pre_bias = [p.bias for p in setup.precursors]
        self.pre_tau = [p.tau for p in setup.precursors]
        I = np.zeros((n, 3), dtype=np.int64)
        I[:, MOD] = [c.module for c in cells]
        I[:, KIND] = [MOTONEURON] * nm + [SENSOR] * ns + [INTERNEURON] * npr
        I[:, LIN] = [-1] * nf + list(range(npr))
        self.I = I
        b = np.array([m.bounds for m in setup.modules], dtype=np.float64)
        self.lo, self.hi = b[:, :2].copy(), b[:, 2:].copy()
        self.inter = [(s, d, *setup.projection(s, d)) for s, d in (setup.inter or ())]
        self.input_names = tuple(s.name for s in setup.sensors)
        self.motor_names = tuple(m.name for m in setup.motors)
        self.starts = [p.program << SHIFT for p in setup.precursors]


def setup_cache(setup: Setup) -> SetupCache:
    """The :class:`SetupCache` of ``setup`` (built once, cached on the setup object)."""
    c = setup.__dict__.get("_dev_cache")
    if c is None:
        c = SetupCache(setup)
        object.__setattr__(setup, "_dev_cache", c)
    return c


class CellState:
    """Growable cell arrays and the dense weight matrix ``A[pre, post]`` (0 = no link)."""

    def __init__(self, sc: SetupCache, config: DevConfig) -> None:
        n = sc.F.shape[0]
        cap = n + 8 * len(sc.starts) + 8
        self.n, self.cap = n, cap
        self.F = np.zeros((cap, 8))
        self.F[:n] = sc.F
        nf = sc.n_fixed
        for j, (b, t) in enumerate(zip(sc.pre_bias, sc.pre_tau, strict=True)):
            self.F[nf + j, BIAS] = config.bias if b is None else b
            self.F[nf + j, TAU] = config.tau if t is None else t
        self.I = np.zeros((cap, 3), dtype=np.int64)
        self.I[:n] = sc.I
        self.alive = np.zeros(cap, dtype=bool)
        self.alive[:n] = True
        self.A = np.zeros((cap, cap))

    def grow(self, need: int) -> None:
        """Enlarge the arrays to at least ``need`` rows (doubling), keeping the contents."""
        cap = max(2 * self.cap, need)
        for name in ("F", "I", "alive"):
            old = getattr(self, name)
            new = np.zeros((cap, *old.shape[1:]), dtype=old.dtype)
            new[: self.cap] = old
            setattr(self, name, new)
        A = np.zeros((cap, cap))
        A[: self.cap, : self.cap] = self.A
        self.A, self.cap = A, cap


__all__ = ["BIAS", "E1X", "E1Y", "E2X", "E2Y", "INTERNEURON", "KIND", "LIN", "MOD",
           "MOTONEURON", "SENSOR", "TAU", "X", "Y", "CellState", "SetupCache", "setup_cache"]
