"""Small networks for the sim tests."""

from __future__ import annotations

import numpy as np

from sgoce_dist.core.network import NetworkSpec


def constant_net(bias: dict[str, float], inputs: tuple[str, ...] = (),
                 links: tuple[tuple[str, str, float], ...] = ()) -> NetworkSpec:
    """One fast motoneuron per named motor with the given bias (output sigma(bias + ...)).

    ``links`` are (input name, motor name, weight) connections from sensory cells.
    """
    names = tuple(bias)
    n = len(names)
    pre = [n + inputs.index(i) for i, _, _ in links]
    post = [names.index(m) for _, m, _ in links]
    return NetworkSpec(tau=np.full(n, 0.05), bias=np.array([bias[k] for k in names]),
                       pre=np.array(pre, np.int64), post=np.array(post, np.int64),
                       weight=np.array([w for _, _, w in links], float), input_names=inputs,
                       motor_names=names, motor_index=np.arange(n))
