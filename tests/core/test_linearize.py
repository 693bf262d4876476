"""Tests of the CTRNN linearisation (Jacobian, leading oscillatory mode)."""

from __future__ import annotations

import numpy as np
import pytest

from sgoce_dist.core.ctrnn import logistic
from sgoce_dist.core.linearize import jacobian, leading_oscillatory_mode
from sgoce_dist.core.network import NetworkSpec


def net(n: int, conns: list[tuple[int, int, float]], tau=None, bias=None,
        n_inputs: int = 0) -> NetworkSpec:
    pre, post, w = zip(*conns, strict=True) if conns else ((), (), ())
    return NetworkSpec(tau=np.ones(n) if tau is None else np.asarray(tau),
                       bias=np.zeros(n) if bias is None else np.asarray(bias),
                       pre=np.array(pre, dtype=np.int64), post=np.array(post, dtype=np.int64),
                       weight=np.array(w, dtype=float),
                       input_names=tuple(f"s{i}" for i in range(n_inputs)),
                       motor_names=("m",), motor_index=np.array([0]))


def rhs(spec: NetworkSpec, m: np.ndarray) -> np.ndarray:
    n = spec.n_neurons
    x = logistic(m + spec.bias)
    drive = -m.copy()
    for j, i, w in zip(spec.pre, spec.post, spec.weight, strict=True):
        drive[i] += w * (x[j] if j < n else 0.3)  # inputs held at 0.3
    return drive / spec.tau


def test_jacobian_matches_finite_differences() -> None:
    rng = np.random.default_rng(4)
    conns = [(int(rng.integers(0, 6)), int(rng.integers(0, 5)), float(rng.uniform(-8, 8)))
             for _ in range(14)] + [(5, 2, 3.0), (5, 2, -1.0)]  # a sensor; a duplicate
    spec = net(5, conns, tau=rng.uniform(0.1, 10, 5), bias=rng.uniform(-4, 4, 5), n_inputs=1)
    m = rng.normal(size=5)
    h = 1e-6
    fd = np.stack([(rhs(spec, m + h * e) - rhs(spec, m - h * e)) / (2 * h)
                   for e in np.eye(5)], axis=1)
    assert np.allclose(jacobian(spec, m), fd, atol=1e-6)
    with pytest.raises(ValueError, match="expected"):
        jacobian(spec, np.zeros(4))


def test_leading_mode_of_a_two_neuron_loop_is_analytic() -> None:
    # m' = -m + W sigma(m): at m = 0 with bias 0, sigma' = 1/4: J = -I + W / 4.
    # W = [[s, -k], [k, s]] -> eigenvalues -1 + s/4 +- i k/4.
    for s, k in ((0.0, 4.0), (3.0, 8.0), (6.0, 2.0)):
        spec = net(2, [(0, 0, s), (1, 1, s), (1, 0, -k), (0, 1, k)])
        assert leading_oscillatory_mode(spec, np.zeros(2)) == pytest.approx(-1 + s / 4)
    # real eigenvalues only (mutual excitation) or no neurons: no oscillatory mode
    assert leading_oscillatory_mode(net(2, [(0, 1, 4.0), (1, 0, 4.0)]), np.zeros(2)) == -np.inf
    assert leading_oscillatory_mode(net(2, [(1, 0, -4.0), (0, 1, 4.0)]), np.zeros(2),
                                    min_freq=2.0) == -np.inf
