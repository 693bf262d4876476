"""Development, part 3: one synchronous step applied to the cell arrays (docs/core.md).

Every cell group's block reads the snapshot at the start of the step; the effects are
applied in a fixed order: (1) births, (2) SETBIAS / SETTAU, (3) new connections (link
targets resolved against the snapshot, weights summed in canonical order), (4) deaths.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .devcompile import GROW, GROW2, Block
from .devstate import (
    BIAS,
    E1X,
    E1Y,
    E2X,
    E2Y,
    KIND,
    MOD,
    SENSOR,
    TAU,
    CellState,
    SetupCache,
    X,
    Y,
)

Groups = dict[tuple[int, ...], list[int]]
"""Active cells grouped by program state (cells in the same state act together)."""


def step(st: CellState, sc: SetupCache, groups: Groups,
         get: Callable[[tuple[int, ...]], Block], room: int) -> tuple[Groups, int, bool, bool]:
    """Run one step of every active cell (``groups``) on ``st``, in place.

    Args:
        st: the cell arrays (the snapshot, then the result of the step).
        sc: the setup's arrays.
        groups: the active cells by program state.
        get: the block of a state (:meth:`Compiler.get`).
        room: how many more developing cells may be born in this step.

    Returns:
        The groups of the next step, the change in the number of developing cells,
        whether births were capped by ``room``, and whether a block overflowed.
    """
    n0 = st.n
    link_parts: list[tuple[list[int], np.ndarray]] = []
    births: list[tuple[list[int], list[tuple[float, float, float, int]]]] = []
    params: list[tuple[list[int], float | None, float | None]] = []
    deaths: list[int] = []
    new_groups: Groups = {}
    overflowed = capped = False
    delta = 0
    for state, cells in groups.items():
        blk = get(state)
        if blk.overflow:
            overflowed = True
        if blk.links is not None:
            link_parts.append((cells, blk.links))
        if blk.bias is not None or blk.tau is not None:
            params.append((cells, blk.bias, blk.tau))
        if blk.divides:
            births.append((cells, blk.divides))
        if blk.die:
            deaths.extend(cells)
        if blk.conts:
            g = new_groups.get(blk.conts)
            if g is None:
                new_groups[blk.conts] = list(cells)
            else:
                g.extend(cells)

    # resolve every link target against the snapshot (nothing is written before this)
    links = _resolve_links(st, sc, link_parts, n0) if link_parts else None

    # (1) births: daughters copy their mother's snapshot state
    if births:
        M, J, div = [], [], []
        for cells, divides in births:
            for j, d in enumerate(divides):
                M.extend(cells)
                J.extend([j] * len(cells))
                div.extend([d] * len(cells))
        order = sorted(range(len(M)), key=lambda q: (M[q], J[q]))
        if len(order) > room:
            order = order[: max(room, 0)]
            capped = True
        k = len(order)
        if k:
            if n0 + k > st.cap:
                st.grow(n0 + k)
            lo, hi = sc.lo, sc.hi
            Mo = np.array([M[q] for q in order], dtype=np.int64)
            dv = np.array([div[q][:3] for q in order], dtype=np.float64)
            D = np.arange(n0, n0 + k)
            F = st.F
            fm = F[Mo]
            x = fm[:, X] + dv[:, 2] * (dv[:, 0] * fm[:, E1X] + dv[:, 1] * fm[:, E2X])
            y = fm[:, Y] + dv[:, 2] * (dv[:, 0] * fm[:, E1Y] + dv[:, 1] * fm[:, E2Y])
            mod = st.I[Mo, MOD]
            fm[:, X] = np.minimum(np.maximum(x, lo[mod, 0]), hi[mod, 0])
            fm[:, Y] = np.minimum(np.maximum(y, lo[mod, 1]), hi[mod, 1])
            F[n0:n0 + k] = fm
            st.I[n0:n0 + k] = st.I[Mo]
            st.alive[n0:n0 + k] = True
            A = st.A
            A[n0:n0 + k, :n0] = A[Mo, :n0]
            A[:n0, n0:n0 + k] = A[:n0, Mo]
            A[Mo, D] = 0.0
            A[D, Mo] = 0.0
            A[D, D] = A[Mo, Mo]
            st.n = n0 + k
            delta += k
            for j, q in enumerate(order):
                key = (div[q][3],)
                g = new_groups.get(key)
                if g is None:
                    new_groups[key] = [n0 + j]
                else:
                    g.append(n0 + j)

    # (2) parameters (per cell, the last SETBIAS / SETTAU in tree order wins)
    for cells, b, tau in params:
        if b is not None:
            st.F[cells, BIAS] = b
        if tau is not None:
            st.F[cells, TAU] = tau

    # (3) connections, summed into existing ones in canonical (pre, post, w) order
    if links is not None:
        pre, post, w = links
        o = np.lexsort((w, post, pre))
        np.add.at(st.A, (pre[o], post[o]), w[o])

    # (4) deaths
    if deaths:
        dd = np.unique(np.array(deaths, dtype=np.int64))
        st.alive[dd] = False
        st.A[dd, :] = 0.0
        st.A[:, dd] = 0.0
        delta -= dd.size
        dead = set(dd.tolist())
        new_groups = {s: kept for s, c in new_groups.items()
                      if (kept := [x for x in c if x not in dead])}
    return new_groups, delta, capped, overflowed


def _resolve_links(st: CellState, sc: SetupCache, parts: list[tuple[list[int], np.ndarray]],
                   n0: int):
    """Nearest-cell resolution of every link instruction of the step (vectorised)."""
    lo, hi = sc.lo, sc.hi
    if len(parts) == 1 and len(parts[0][0]) == 1:
        src = np.full(parts[0][1].shape[0], parts[0][0][0], dtype=np.int64)
        L = parts[0][1]
    else:
        srcl: list[int] = []
        idx: list[int] = []
        base = 0
        for c, P in parts:
            k = P.shape[0]
            rows = list(range(base, base + k))
            for x in c:
                srcl.extend([x] * k)
                idx.extend(rows)
            base += k
        src = np.array(srcl, dtype=np.int64)
        L = (np.concatenate([P for _, P in parts]) if len(parts) > 1 else parts[0][1])[idx]
    code, ca, sa, r, w = L[:, 0], L[:, 1], L[:, 2], L[:, 3], L[:, 4]
    f = st.F[src]
    px = f[:, X] + r * (ca * f[:, E1X] + sa * f[:, E2X])
    py = f[:, Y] + r * (ca * f[:, E1Y] + sa * f[:, E2Y])
    mod = st.I[src, MOD]
    intra = code < GROW2
    if intra.all():
        ev = None
        qx, qy, qm, qgrow = px, py, mod, code == GROW
    else:
        evs, qxs, qys, qms = [np.flatnonzero(intra)], [], [], []
        qxs.append(px[evs[0]])
        qys.append(py[evs[0]])
        qms.append(mod[evs[0]])
        for s, dmod, scale, offset in sc.inter:
            jj = np.flatnonzero(~intra & (mod == s))
            if jj.size:
                evs.append(jj)
                qxs.append(px[jj] * scale[0] + offset[0])
                qys.append(py[jj] * scale[1] + offset[1])
                qms.append(np.full(jj.size, dmod, dtype=np.int64))
        ev = np.concatenate(evs)
        qx, qy, qm = np.concatenate(qxs), np.concatenate(qys), np.concatenate(qms)
        qgrow = (code[ev] == GROW) | (code[ev] == GROW2)
        if ev.size == 0:
            return None
    inside = (qx >= lo[qm, 0]) & (qx <= hi[qm, 0]) & (qy >= lo[qm, 1]) & (qy <= hi[qm, 1])
    F = st.F[:n0]
    cmod = st.I[:n0, MOD]
    alive = st.alive[:n0]
    ok_grow = alive & (st.I[:n0, KIND] != SENSOR)
    ok = cmod[None, :] == qm[:, None]
    ok &= np.where(qgrow[:, None], ok_grow[None, :], alive[None, :])
    dist = (qx[:, None] - F[None, :, X]) ** 2 + (qy[:, None] - F[None, :, Y]) ** 2
    dist[~ok] = np.inf
    tgt = np.argmin(dist, axis=1)
    dmin = dist[np.arange(tgt.size), tgt]
    valid = inside & (dmin < np.inf)
    if ev is None:
        ev = np.flatnonzero(valid)
        tgt = tgt[valid]
    else:
        ev, tgt, dmin = ev[valid], tgt[valid], dmin[valid]
        if ev.size > np.unique(ev).size:  # several target modules: the nearest cell wins
            o = np.lexsort((dmin, ev))
            ev, tgt = ev[o], tgt[o]
            _, first = np.unique(ev, return_index=True)
            ev, tgt = ev[first], tgt[first]
    if ev.size == 0:
        return None
    c = src[ev]
    ce = code[ev]
    grow = (ce == GROW) | (ce == GROW2)
    return np.where(grow, c, tgt), np.where(grow, tgt, c), w[ev]


__all__ = ["Groups", "step"]
