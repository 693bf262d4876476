"""Development: a genome executed by the precursor cells of a setup grows a network.

``develop(genome, setup, config) -> Development``. The exact semantics are in
``docs/core.md`` ("Development"); in short:

* Synchronous steps. At the start of a step every *active* cell (one that still reads
  its program) expands its current node(s) through the structural instructions
  (``SIMULTn``: all children, this step; ``JP k``: subprogram ``k``'s root, this step)
  down to the *acting* instructions it executes in this step. All of them read the state
  at the start of the step (the snapshot); their effects are applied at the end of the
  step in this fixed order: (1) births (each daughter copies its mother's snapshot state),
  (2) SETBIAS / SETTAU (per cell, the last one in tree order wins), (3) new connections
  (weights summed into existing ones, in a canonical order), (4) deaths.
* An acting node with a continuation child continues with it at the next step;
  ``DIVIDE`` continues the mother with child 1 and the daughter with child 2; a leaf ends
  that thread. A cell whose threads have all ended is an interneuron.
* Link targets are the cells nearest the target point among the allowed candidates
  of the snapshot (one vectorised distance computation per step); ties go to the lowest
  cell id; a target point outside the (target) module's bounds regresses.

Performance: each distinct cell state (tuple of thread positions) is compiled once per
genome into a block (the actions of one step, link instructions as a numpy array, plus the
continuation state); blocks that read only their own tree are cached on the tree object
(fixed and frozen subprograms are compiled once); cells in the same state are processed
together. The benchmark is ``bench/bench_development.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .network import NetworkSpec
from .substrate import DevConfig, Setup, SetupError
from .tree import Genome

INTERNEURON, MOTONEURON, SENSOR = 0, 1, 2
"""Cell kinds (same codes as ``NetworkSpec.kind``)."""

OUTCOMES = ("complete", "max_steps", "max_cells")

_GROW, _DRAW, _GROW2, _DRAW2 = 0.0, 1.0, 2.0, 3.0
_LINK_CODE = {"GROW": _GROW, "DRAW": _DRAW, "GROW2": _GROW2, "DRAW2": _DRAW2}
_NOOPS = frozenset({"WAIT", "NOLINK", "DEFBIAS", "DEFTAU"})
_SHIFT = 32


class DevelopmentError(ValueError):
    """A genome that is not well formed for the setup (e.g. JP to a missing subprogram)."""


@dataclass(frozen=True)
class Sizes:
    """Network sizes before and after pruning (connections include sensory/motor ones)."""

    interneurons_before: int
    connections_before: int
    interneurons_after: int
    connections_after: int


@dataclass(frozen=True, eq=False)
class Development:
    """Result of :func:`develop`.

    Attributes:
        network: the frozen network (pruned if ``config.prune``). Neurons: the setup's
            motoneurons in setup order (``motor_index = 0..n_motors-1``), then the
            interneurons in cell-id (birth) order; inputs: the sensory cells in setup order.
        positions: ``network.positions`` (neurons then inputs), for drawings.
        lineage: per network cell (same order as ``positions``), the index of the
            precursor it descends from in ``setup.precursors``; -1 for fixed cells.
        sizes: interneurons and connections before and after pruning.
        steps: number of development steps executed.
        outcome: ``"complete"`` | ``"max_steps"`` | ``"max_cells"``.
        note: why development stopped early (empty when complete).
    """

    network: NetworkSpec
    positions: np.ndarray
    lineage: np.ndarray
    sizes: Sizes
    steps: int
    outcome: str
    note: str = ""


class _Block:
    """What the threads at one program state (a tuple of positions) do in one step.

    ``links`` is a ``(K, 5)`` array of link instructions (code, cos a, sin a, r, w) or None;
    ``divides`` a list of ``(cos a, sin a, r, daughter position)``; ``conts`` the state of
    the cell at the next step (its continuation positions, in tree order).
    """

    __slots__ = ("bias", "conts", "die", "divides", "links", "overflow", "tau")

    def __init__(self) -> None:
        self.links: np.ndarray | None = None
        self.bias: float | None = None
        self.tau: float | None = None
        self.divides: list[tuple[float, float, float, int]] = []
        self.die = False
        self.conts: tuple[int, ...] = ()
        self.overflow = False


def _tree_info(t) -> tuple[list[tuple[int, ...]], tuple[tuple[int, float], ...]]:
    """Per-node child indices and the (node, k) of every JP of a tree (cached on the tree)."""
    info = t.__dict__.get("_dev_info")
    if info is None:
        ends, ar, ops = t.ends, t.arities, t.ops
        kids: list[tuple[int, ...]] = []
        jps = []
        for i in range(len(ar)):
            a = ar[i]
            if a == 0:
                kids.append(())
                if ops[i] == "JP":
                    jps.append((i, t.params[i][0]))
            elif a == 1:
                kids.append((i + 1,))
            else:
                ks, j = [], i + 1
                for _ in range(a):
                    ks.append(j)
                    j = ends[j]
                kids.append(tuple(ks))
        info = (kids, tuple(jps))
        t.__dict__["_dev_info"] = info
    return info


def _check_genome(genome: Genome, setup: Setup) -> list[list[tuple[int, ...]]]:
    """Validate JP targets and start subprograms; return every subprogram's child lists."""
    n = len(genome.subprograms)
    try:
        setup.check_genome(n)
    except SetupError as exc:
        raise DevelopmentError(str(exc)) from None
    out = []
    for k, t in enumerate(genome.subprograms):
        kids, jps = _tree_info(t)
        for i, j in jps:
            if not (j == int(j) and 0 <= j < n):
                raise DevelopmentError(f"subprogram {k} node {i}: JP k={j} but the genome "
                                       f"has subprograms 0..{n - 1}")
        out.append(kids)
    return out


class _Compiler:
    """Compiles program states (tuples of positions ``(sub << 32) | node``) into blocks."""

    def __init__(self, genome: Genome, kids: list[list[tuple[int, ...]]],
                 max_actions: int) -> None:
        self.trees = genome.subprograms
        self.max_actions = max_actions
        self.blocks: dict[tuple[int, ...], _Block] = {}
        self.kids = kids

    def canon(self, key: int) -> int:
        """Follow JP chains from position ``key`` (bounded) to the first other node."""
        mask = (1 << _SHIFT) - 1
        for _ in range(len(self.trees) + 1):
            sub, i = key >> _SHIFT, key & mask
            t = self.trees[sub]
            if t.ops[i] != "JP":
                return key
            key = int(t.params[i][0]) << _SHIFT
        return key

    def get(self, state: tuple[int, ...]) -> _Block:
        """The block of a cell state (memoised per genome; see :meth:`single`)."""
        b = self.blocks.get(state)
        if b is None:
            if len(state) == 1:
                b = self.single(state[0])
            else:  # several threads: their blocks in thread order
                parts = [self.single(k) for k in state]
                b = _Block()
                links = [p.links for p in parts if p.links is not None]
                if links:
                    b.links = links[0] if len(links) == 1 else np.concatenate(links)
                for p in parts:
                    if p.bias is not None:
                        b.bias = p.bias
                    if p.tau is not None:
                        b.tau = p.tau
                    b.divides.extend(p.divides)
                    b.die |= p.die
                    b.overflow |= p.overflow
                b.conts = tuple(c for p in parts for c in p.conts)
            self.blocks[state] = b
        return b

    def single(self, key: int) -> _Block:
        """The block of one thread at position ``key``. Blocks that read only their own
        tree (no JP followed) are also cached on the tree object, so fixed and frozen
        subprograms shared by many genomes are compiled once."""
        t = self.trees[key >> _SHIFT]
        cache = t.__dict__.get("_dev_blocks")
        if cache is None:
            cache = t.__dict__["_dev_blocks"] = {}
        ck = (key, self.max_actions)
        b = cache.get(ck)
        if b is None:
            b, pure = self._compile(key)
            if pure:
                cache[ck] = b
        return b

    def _compile(self, key: int) -> tuple[_Block, bool]:
        blk = _Block()
        rows: list[tuple[float, float, float, float, float]] = []
        conts: list[int] = []
        mask = (1 << _SHIFT) - 1
        trees, allkids = self.trees, self.kids
        pure = True
        stack = [(key >> _SHIFT, key & mask)]
        count = 0
        while stack:
            sub, i = stack.pop()
            count += 1
            if count > self.max_actions:  # this thread's step never ends: drop it
                out = _Block()
                out.overflow = True
                return out, False
            t = trees[sub]
            op = t.ops[i]
            kids = allkids[sub][i]
            if op == "JP":
                stack.append((int(t.params[i][0]), 0))
                pure = False
                continue
            if op.startswith("SIMULT"):
                stack.extend((sub, c) for c in reversed(kids))
                continue
            base = sub << _SHIFT
            if op == "DIVIDE":
                a, r = t.params[i]
                blk.divides.append((math.cos(a), math.sin(a), r, base | kids[1]))
                conts.append(base | kids[0])
                continue
            code = _LINK_CODE.get(op)
            if code is not None:
                a, r, w = t.params[i]
                rows.append((code, math.cos(a), math.sin(a), r, w))
            elif op == "SETBIAS":
                blk.bias = t.params[i][0]
            elif op == "SETTAU":
                blk.tau = t.params[i][0]
            elif op == "DIE":
                blk.die = True
            elif op not in _NOOPS:  # pragma: no cover - instruction set and compiler agree
                raise DevelopmentError(f"instruction {op} has no development semantics")
            if kids:
                conts.append(base | kids[0])
        # continuations that are JP nodes are followed now (JP takes no step)
        for lst in (conts,):
            for j, c in enumerate(lst):
                if trees[c >> _SHIFT].ops[c & mask] == "JP":
                    lst[j] = self.canon(c)
                    pure = False
        for j, (a, b, r, d) in enumerate(blk.divides):
            if trees[d >> _SHIFT].ops[d & mask] == "JP":
                blk.divides[j] = (a, b, r, self.canon(d))
                pure = False
        if rows:
            blk.links = np.array(rows, dtype=np.float64)
        blk.conts = tuple(conts)
        return blk, pure


# columns of the per-cell float array F and int array I
_X, _Y, _E1X, _E1Y, _E2X, _E2Y, _BIAS, _TAU = range(8)
_MOD, _KIND, _LIN = range(3)


class _SetupCache:
    """Config-independent arrays derived from a setup (cached on the setup object)."""

    def __init__(self, setup: Setup) -> None:
        nm, ns, npr = len(setup.motors), len(setup.sensors), len(setup.precursors)
        self.n_fixed = nf = nm + ns
        cells = [*setup.motors, *setup.sensors, *setup.precursors]
        n = len(cells)
        F = np.zeros((n, 8))
        F[:, :2] = np.array([c.pos for c in cells], dtype=np.float64).reshape(n, 2)
        for j, p in enumerate(setup.precursors):
            (F[nf + j, _E1X], F[nf + j, _E1Y]), (F[nf + j, _E2X], F[nf + j, _E2Y]) = p.basis()
        F[:nm, _BIAS] = [m.bias for m in setup.motors]
        F[:nm, _TAU] = [m.tau for m in setup.motors]
        F[nm:nf, _TAU] = 1.0
        self.F = F
        self.pre_bias = [p.bias for p in setup.precursors]
        self.pre_tau = [p.tau for p in setup.precursors]
        I = np.zeros((n, 3), dtype=np.int64)
        I[:, _MOD] = [c.module for c in cells]
        I[:, _KIND] = [MOTONEURON] * nm + [SENSOR] * ns + [INTERNEURON] * npr
        I[:, _LIN] = [-1] * nf + list(range(npr))
        self.I = I
        b = np.array([m.bounds for m in setup.modules], dtype=np.float64)
        self.lo, self.hi = b[:, :2].copy(), b[:, 2:].copy()
        self.inter = [(s, d, *setup.projection(s, d)) for s, d in (setup.inter or ())]
        self.input_names = tuple(s.name for s in setup.sensors)
        self.motor_names = tuple(m.name for m in setup.motors)
        self.starts = [p.program << _SHIFT for p in setup.precursors]


def _cache(setup: Setup) -> _SetupCache:
    c = setup.__dict__.get("_dev_cache")
    if c is None:
        c = _SetupCache(setup)
        object.__setattr__(setup, "_dev_cache", c)
    return c


class _State:
    """Growable cell arrays and the dense weight matrix ``A[pre, post]`` (0 = no link)."""

    def __init__(self, sc: _SetupCache, config: DevConfig) -> None:
        n = sc.F.shape[0]
        cap = n + 8 * len(sc.starts) + 8
        self.n, self.cap = n, cap
        self.F = np.zeros((cap, 8))
        self.F[:n] = sc.F
        nf = sc.n_fixed
        for j, (b, t) in enumerate(zip(sc.pre_bias, sc.pre_tau, strict=True)):
            self.F[nf + j, _BIAS] = config.bias if b is None else b
            self.F[nf + j, _TAU] = config.tau if t is None else t
        self.I = np.zeros((cap, 3), dtype=np.int64)
        self.I[:n] = sc.I
        self.alive = np.zeros(cap, dtype=bool)
        self.alive[:n] = True
        self.A = np.zeros((cap, cap))

    def grow(self, need: int) -> None:
        cap = max(2 * self.cap, need)
        for name in ("F", "I", "alive"):
            old = getattr(self, name)
            new = np.zeros((cap, *old.shape[1:]), dtype=old.dtype)
            new[: self.cap] = old
            setattr(self, name, new)
        A = np.zeros((cap, cap))
        A[: self.cap, : self.cap] = self.A
        self.A, self.cap = A, cap


def develop(genome: Genome, setup: Setup, config: DevConfig | None = None) -> Development:
    """Execute ``genome`` on ``setup``; see the module docstring and docs/core.md.

    Raises:
        DevelopmentError: the genome is not well formed for the setup (a precursor's start
            subprogram or a JP target is missing). A well-formed genome never raises:
            guard rails end development with outcome ``"max_steps"`` / ``"max_cells"``.
    """
    config = config or _DEFAULT
    kids = _check_genome(genome, setup)
    sc = _cache(setup)
    st = _State(sc, config)
    comp = _Compiler(genome, kids, config.max_actions_per_step)
    nf = sc.n_fixed
    groups: dict[tuple[int, ...], list[int]] = {}
    for j, s in enumerate(sc.starts):
        groups.setdefault((comp.canon(s),), []).append(nf + j)
    n_dev = len(sc.starts)
    steps = 0
    outcome = "complete"
    notes: list[str] = []
    overflowed = False
    lo, hi = sc.lo, sc.hi
    get = comp.get

    while groups:
        if steps >= config.max_steps:
            outcome = "max_steps"
            notes.append(f"{sum(map(len, groups.values()))} cells still developing after "
                         f"{steps} steps")
            break
        steps += 1
        n0 = st.n
        link_parts: list[tuple[list[int], np.ndarray]] = []
        births: list[tuple[list[int], list[tuple[float, float, float, int]]]] = []
        params: list[tuple[list[int], float | None, float | None]] = []
        deaths: list[int] = []
        new_groups: dict[tuple[int, ...], list[int]] = {}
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
        links = _resolve_links(st, sc, link_parts, n0, lo, hi) if link_parts else None

        # (1) births: daughters copy their mother's snapshot state
        if births:
            M, J, div = [], [], []
            for cells, divides in births:
                for j, d in enumerate(divides):
                    M.extend(cells)
                    J.extend([j] * len(cells))
                    div.extend([d] * len(cells))
            order = sorted(range(len(M)), key=lambda q: (M[q], J[q]))
            room = config.max_cells - n_dev
            if len(order) > room:
                order = order[: max(room, 0)]
                outcome = "max_cells"
                notes.append(f"more than {config.max_cells} cells at step {steps}")
            k = len(order)
            if k:
                if n0 + k > st.cap:
                    st.grow(n0 + k)
                Mo = np.array([M[q] for q in order], dtype=np.int64)
                dv = np.array([div[q][:3] for q in order], dtype=np.float64)
                D = np.arange(n0, n0 + k)
                F = st.F
                fm = F[Mo]
                x = fm[:, _X] + dv[:, 2] * (dv[:, 0] * fm[:, _E1X] + dv[:, 1] * fm[:, _E2X])
                y = fm[:, _Y] + dv[:, 2] * (dv[:, 0] * fm[:, _E1Y] + dv[:, 1] * fm[:, _E2Y])
                mod = st.I[Mo, _MOD]
                fm[:, _X] = np.minimum(np.maximum(x, lo[mod, 0]), hi[mod, 0])
                fm[:, _Y] = np.minimum(np.maximum(y, lo[mod, 1]), hi[mod, 1])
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
                n_dev += k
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
                st.F[cells, _BIAS] = b
            if tau is not None:
                st.F[cells, _TAU] = tau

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
            n_dev -= dd.size
            dead = set(dd.tolist())
            new_groups = {s: kept for s, c in new_groups.items()
                          if (kept := [x for x in c if x not in dead])}

        groups = new_groups
        if outcome == "max_cells":
            break

    if overflowed:
        if outcome == "complete":
            outcome = "max_steps"
        notes.append(f"a cell's step exceeded {config.max_actions_per_step} instructions "
                     "(JP cycle?); that program thread was ended")
    return _finish(st, sc, config, steps, outcome, "; ".join(notes))


_DEFAULT = DevConfig()


def _resolve_links(st: _State, sc: _SetupCache, parts: list[tuple[list[int], np.ndarray]],
                   n0: int, lo: np.ndarray, hi: np.ndarray):
    """Nearest-cell resolution of every link instruction of the step (vectorised)."""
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
    px = f[:, _X] + r * (ca * f[:, _E1X] + sa * f[:, _E2X])
    py = f[:, _Y] + r * (ca * f[:, _E1Y] + sa * f[:, _E2Y])
    mod = st.I[src, _MOD]
    intra = code < _GROW2
    if intra.all():
        ev = None
        qx, qy, qm, qgrow = px, py, mod, code == _GROW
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
        qgrow = (code[ev] == _GROW) | (code[ev] == _GROW2)
        if ev.size == 0:
            return None
    inside = (qx >= lo[qm, 0]) & (qx <= hi[qm, 0]) & (qy >= lo[qm, 1]) & (qy <= hi[qm, 1])
    F = st.F[:n0]
    cmod = st.I[:n0, _MOD]
    alive = st.alive[:n0]
    ok_grow = alive & (st.I[:n0, _KIND] != SENSOR)
    ok = cmod[None, :] == qm[:, None]
    ok &= np.where(qgrow[:, None], ok_grow[None, :], alive[None, :])
    dist = (qx[:, None] - F[None, :, _X]) ** 2 + (qy[:, None] - F[None, :, _Y]) ** 2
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
    grow = (ce == _GROW) | (ce == _GROW2)
    return np.where(grow, c, tgt), np.where(grow, tgt, c), w[ev]


def _finish(st: _State, sc: _SetupCache, config: DevConfig, steps: int, outcome: str,
            note: str) -> Development:
    n = st.n
    nf = sc.n_fixed
    nm = len(sc.motor_names)
    inter = nf + np.flatnonzero(st.alive[nf:n])
    ni = inter.size
    order = np.concatenate([np.arange(nm), inter, np.arange(nm, nf)])  # neurons, inputs
    Ac = st.A[np.ix_(order, order)]
    Ec = Ac != 0.0
    n_conn_before = int(np.count_nonzero(Ec))
    # pruning: interneurons with no directed path to any motoneuron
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
    if config.prune and keep is not None:
        order = order[keep]
        Ac = Ac[np.ix_(keep, keep)]
        ni = n_inter_after
    nn = nm + ni
    sub = Ac[:, :nn]
    pre, post = np.nonzero(sub)
    F, I = st.F[order], st.I[order]
    spec = NetworkSpec(
        tau=F[:nn, _TAU], bias=F[:nn, _BIAS], pre=pre, post=post, weight=sub[pre, post],
        input_names=sc.input_names, motor_names=sc.motor_names, motor_index=np.arange(nm),
        positions=F[:, :2], module=I[:, _MOD], kind=I[:, _KIND])
    return Development(network=spec, positions=spec.positions, lineage=I[:, _LIN].copy(),
                       sizes=sizes, steps=steps, outcome=outcome, note=note)


__all__ = ["INTERNEURON", "MOTONEURON", "OUTCOMES", "SENSOR", "Development",
           "DevelopmentError", "Sizes", "develop"]
