"""A hand-written tripod CPG as a NetworkSpec, run through the real closed loop.

Two oscillator neurons (Beer's two-neuron CTRNN oscillator: self-excitation 4.5,
cross weights +1 / -1, biases -2.75 / -1.75) generate a rhythm; 18 fast motoneurons
(``tau_motor``) read it. Tripod A = (L1, R2, L3), tripod B = (R1, L2, R3):

* ``PS`` of A and ``RS`` of B are driven by ``+gain * (x0 - 0.5)``; ``RS`` of A and ``PS``
  of B by ``-gain * (x0 - 0.5)`` -- the two tripods swing in anti-phase;
* ``UP`` of A is driven by ``-up_gain * (x1 - 0.5 + up_margin)``, of B by
  ``+up_gain * (x1 - 0.5 - up_margin)``, so that a foot is raised while its leg swings
  forward (x1 is about a quarter period from x0) and both tripods are down around the
  switch (duty factor > 0.5).

The angle sensors are wired as inputs with no connections (pure CPG, open loop in
effect), so the network still goes through the sensor path of the evaluation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sgoce_dist.core.network import NetworkSpec
from sgoce_dist.sim.model import LEGS, MUSCLES

TRIPOD_A: tuple[str, ...] = ("L1", "R2", "L3")
TRIPOD_B: tuple[str, ...] = ("R1", "L2", "R3")


@dataclass(frozen=True)
class TripodParams:
    """Parameters of the reference tripod CPG (network time units).

    Attributes:
        tau_osc: time constant of the two oscillator neurons (sets the step frequency).
        tau_motor: time constant of the motoneurons.
        gain: weight from oscillator neuron 0 to the PS/RS motoneurons.
        up_gain: weight from oscillator neuron 1 to the UP motoneurons.
        up_margin: UP is half on at x1 = 0.5 +- up_margin (> 0 shortens the raised
            phase of both tripods, so that both are down around the switch).
    """

    tau_osc: float = 0.4
    tau_motor: float = 0.1
    gain: float = 4.0
    up_gain: float = 14.0
    up_margin: float = 0.15


def tripod_cpg(p: TripodParams | None = None) -> NetworkSpec:
    """The reference tripod network: 2 oscillator neurons + 18 motoneurons."""
    p = p or TripodParams()
    pre, post, w = [0, 1, 0, 1], [0, 0, 1, 1], [4.5, 1.0, -1.0, 4.5]
    bias = [-2.75, -1.75]
    motor_names, motor_index = [], []
    for leg in LEGS:
        sign = 1.0 if leg in TRIPOD_A else -1.0
        for m in MUSCLES:
            j = len(bias)
            if m == "UP":
                g, src = -sign * p.up_gain, 1
                off = 0.5 + float(np.sign(g)) * p.up_margin
            else:
                g, src, off = (sign if m == "PS" else -sign) * p.gain, 0, 0.5
            pre.append(src)
            post.append(j)
            w.append(g)
            bias.append(-g * off)
            motor_names.append(f"{m}.{leg}")
            motor_index.append(j)
    n = len(bias)
    tau = np.array([p.tau_osc] * 2 + [p.tau_motor] * (n - 2))
    inputs = tuple(f"angle.{leg}" for leg in LEGS)
    kind = np.array([0, 0] + [1] * (n - 2) + [2] * len(inputs))
    return NetworkSpec(tau=tau, bias=np.array(bias), pre=np.array(pre), post=np.array(post),
                       weight=np.array(w), input_names=inputs, motor_names=tuple(motor_names),
                       motor_index=np.array(motor_index), kind=kind)


def sized_network(n_neurons: int, seed: int, fan_in: int = 5) -> NetworkSpec:
    """A random network of ``n_neurons`` (18 motoneurons, all 18 inputs) for benchmarks."""
    from sgoce_dist.sim.sensing import CHANNELS

    rng = np.random.Generator(np.random.PCG64(seed))
    n = max(int(n_neurons), 18)
    m = len(CHANNELS)
    post = np.repeat(np.arange(n), fan_in)
    pre = rng.integers(0, n + m, size=post.size)
    return NetworkSpec(tau=rng.uniform(0.1, 10.0, n), bias=rng.uniform(-2, 2, n), pre=pre,
                       post=post, weight=rng.uniform(-4, 4, post.size), input_names=CHANNELS,
                       motor_names=tuple(f"{mu}.{leg}" for leg in LEGS for mu in MUSCLES),
                       motor_index=np.arange(n - 18, n))
