"""Development, part 4: the developed cells as a (pruned) :class:`NetworkSpec`.

Pruning removes the interneurons that have no directed path to any motoneuron; sensory
cells are inputs and always kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .devstate import BIAS, KIND, LIN, MOD, TAU, CellState, SetupCache
from .network import NetworkSpec


@dataclass(frozen=True)
class Sizes:
    """Network sizes before and after pruning (connections include sensory/motor ones)."""

    interneurons_before: int
    connections_before: int
    interneurons_after: int
    connections_after: int


def extract_network(st: CellState, sc: SetupCache, prune: bool
                    ) -> tuple[NetworkSpec, np.ndarray, Sizes]:
    """The network of the living cells of ``st``, their lineage and the sizes.

    Neurons are the motoneurons in setup order, then the interneurons in cell-id order;
    inputs are the sensory cells in setup order. With ``prune``, interneurons with no
    path to a motoneuron are dropped (the sizes are computed either way).
    """
    n = st.n
    nf = sc.n_fixed
    nm = len(sc.motor_names)
    inter = nf + np.flatnonzero(st.alive[nf:n])
    ni = inter.size
    order = np.concatenate([np.arange(nm), inter, np.arange(nm, nf)])  # neurons, inputs
    Ac = st.A[np.ix_(order, order)]
    Ec = Ac != 0.0
    n_conn_before = int(np.count_nonzero(Ec))
    reach = np.zeros(order.size, dtype=bool)
    reach[:nm] = True
    frontier = reach.copy()
    while True:
        new = Ec[:, frontier].any(axis=1) & ~reach
        if not new.any():
            break
        reach |= new
        frontier = new
    reach[nm + ni:] = True  # sensory cells are inputs: always kept
    if reach.all():
        keep = None
        n_inter_after, n_conn_after = ni, n_conn_before
    else:
        keep = np.flatnonzero(reach)
        n_inter_after = int(reach[nm:nm + ni].sum())
        n_conn_after = int(np.count_nonzero(Ec[np.ix_(keep, keep)]))
    sizes = Sizes(int(ni), n_conn_before, n_inter_after, n_conn_after)
    if prune and keep is not None:
        order = order[keep]
        Ac = Ac[np.ix_(keep, keep)]
        ni = n_inter_after
    nn = nm + ni
    sub = Ac[:, :nn]
    pre, post = np.nonzero(sub)
    F, I = st.F[order], st.I[order]
    spec = NetworkSpec(
        tau=F[:nn, TAU], bias=F[:nn, BIAS], pre=pre, post=post, weight=sub[pre, post],
        input_names=sc.input_names, motor_names=sc.motor_names, motor_index=np.arange(nm),
        positions=F[:, :2], module=I[:, MOD], kind=I[:, KIND])
    return spec, I[:, LIN].copy(), sizes


__all__ = ["Sizes", "extract_network"]
