"""Linearisation of a CTRNN around a state: how close is a network to oscillating?

For ``tau_i dm_i/dt = -m_i + sum_j w_ij sigma(m_j + b_j) + I_i`` (sensory inputs held
constant) the Jacobian at potentials ``m`` is

    J_ij = (-delta_ij + w_ij sigma'(m_j + b_j)) / tau_i,   sigma' = sigma (1 - sigma).

At a fixed point, a pair of complex eigenvalues ``lambda = mu +- i omega`` is a damped
oscillatory mode of angular frequency ``omega``; when ``mu`` crosses 0 (a Hopf
bifurcation) the mode becomes a sustained oscillation. :func:`leading_oscillatory_mode`
returns the largest ``mu`` among the modes with ``omega > min_freq``: evolution can climb
it toward a central pattern generator long before any neuron actually oscillates, which
is why the physics-free demonstration (:mod:`.oscillation`) scores it.
"""

from __future__ import annotations

import numpy as np

from .ctrnn import logistic
from .network import NetworkSpec


def jacobian(spec: NetworkSpec, m: np.ndarray) -> np.ndarray:
    """The dense ``(n, n)`` Jacobian of ``dm/dt`` at potentials ``m`` (mean biases).

    Args:
        spec: the network.
        m: ``(n_neurons,)`` membrane potentials.

    Returns:
        ``J[i, j] = d(dm_i/dt) / d m_j``; connections from sensory cells do not enter
        (their outputs do not depend on ``m``); duplicate connections add up.
    """
    n = spec.n_neurons
    m = np.asarray(m, dtype=np.float64)
    if m.shape != (n,):
        raise ValueError(f"jacobian: m has shape {m.shape}, expected ({n},)")
    w = np.zeros((n, n))
    internal = spec.pre < n
    np.add.at(w, (spec.post[internal], spec.pre[internal]), spec.weight[internal])
    s = logistic(m + spec.bias)
    w *= (s * (1.0 - s))[None, :]
    w[np.diag_indices(n)] -= 1.0
    return w / spec.tau[:, None]


def leading_oscillatory_mode(spec: NetworkSpec, m: np.ndarray,
                             min_freq: float = 0.05) -> float:
    """Largest real part among the Jacobian's eigenvalues at ``m`` with ``|Im| > min_freq``.

    Args:
        spec: the network.
        m: potentials to linearise at (meaningful at, or near, a fixed point).
        min_freq: smallest angular frequency (rad per time unit) counted as a mode.

    Returns:
        ``mu`` of the leading oscillatory mode (``> 0``: unstable, the network leaves the
        fixed point in growing oscillations), or ``-inf`` if there is none.
    """
    if spec.n_neurons == 0:
        return float("-inf")
    ev = np.linalg.eigvals(jacobian(spec, m))
    osc = ev.real[np.abs(ev.imag) > min_freq]
    return float(osc.max()) if osc.size else float("-inf")
