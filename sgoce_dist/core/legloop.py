"""A cheap model of the legs that closes the physics-free loop through the angle sensors.

Without physics a network's sensory cells are held constant, so evolution may wire the
leg-angle sensors into a rhythm that only exists while they read that constant; closed
through the body, the same network meets moving angles and may stop oscillating. This
model gives each ``angle.<leg>`` input the angle that leg's two swing muscles would set.

The swing muscles of the simulated body are pull-only springs (``sim/model.py``):
``PS`` pulls the leg back towards the normalised angle ``a = 1 - u_PS`` when it is
in front of it, ``RS`` pulls it forward towards ``b = u_RS`` when it is behind it (the
sensor's normalised angle ``x = (theta + range) / (2 range)`` is in ``[0, 1]``,
``x = 0.5`` at ``theta = 0``). So, with ``tau_leg`` the time constant of a leg,

    tau_leg dx/dt = min(0, a - x) + max(0, b - x)

a leg between the two targets (``b <= x <= a``) is not pulled at all and stays where it
is; outside it relaxes towards the nearer target, and when the targets cross
(``b > a``) towards their mean. Integrated by explicit Euler at the network step ``dt``
with ``h = dt / tau_leg <= 1/2`` (the crossed case relaxes at rate ``2 h <= 1``: no
overshoot, and the angle stays in the sensor's ``[0, 1]``).

Measured against MuJoCo (``python experiments/leg_model.py``): fed the PS/RS controls
of a physics run, the model's angles follow the simulated ones with correlation 0.997
for the hand-written tripod and 0.93-0.998 for four evolved walkers (RMS error
0.01-0.18), at ``tau_leg`` = 2 control cycles (0.2 network time units; 1 cycle gives the
same, the step being capped at 1/2, and longer lags fit worse). What it leaves out: the
ground's push on a supporting leg (a leg in its dead band is moved by the body in
physics: for a champion that stands still, correlation 0.26) and the leg's inertia.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .network import NetworkSpec

LEGS = ("L1", "L2", "L3", "R1", "R2", "R3")


@dataclass(frozen=True)
class LegLoop:
    """Which columns feed and read the model for one network.

    Attributes:
        inputs: input columns of the modelled ``angle.<leg>`` sensors.
        pairs: per modelled leg, the motor columns of its ``PS`` and ``RS`` motoneurons.
        h: Euler step ``dt / tau_leg``.
    """

    inputs: np.ndarray
    pairs: tuple[tuple[int, int], ...]
    h: float

    def start(self) -> list[float]:
        """The normalised angles at rest (``theta = 0``)."""
        return [0.5] * len(self.pairs)

    def advance(self, x: list[float], motors: np.ndarray) -> list[float]:
        """The angles one step after ``x``, driven by the ``motors`` row. Plain floats:
        for six legs they are several times faster than numpy calls (the same IEEE
        arithmetic). Each new angle is a convex combination of ``x`` and targets in
        ``[0, 1]`` (``h <= 1/2``), so it stays in ``[0, 1]`` without clipping."""
        u, h, out = motors.tolist(), self.h, []
        for xi, (p, r) in zip(x, self.pairs, strict=True):
            back, fwd = 1.0 - u[p] - xi, u[r] - xi
            out.append(xi + h * ((back if back < 0.0 else 0.0) + (fwd if fwd > 0.0 else 0.0)))
        return out


def leg_loop(spec: NetworkSpec, dt: float, tau_leg: float) -> LegLoop:
    """The model for ``spec``: every leg with an ``angle.<leg>`` input and both swing
    motoneurons is closed through it (the other inputs are untouched)."""
    if not tau_leg >= 2.0 * dt:
        raise ValueError(f"leg_tau must be at least twice the step dt = {dt} "
                         f"(explicit Euler), got {tau_leg!r}")
    ins = {n: i for i, n in enumerate(spec.input_names)}
    mot = {n: i for i, n in enumerate(spec.motor_names)}
    legs = [g for g in LEGS if f"angle.{g}" in ins and f"PS.{g}" in mot and f"RS.{g}" in mot]

    return LegLoop(np.array([ins[f"angle.{g}"] for g in legs], np.int64),
                   tuple((mot[f"PS.{g}"], mot[f"RS.{g}"]) for g in legs),
                   float(dt) / float(tau_leg))
