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

Performance: each distinct program position is compiled once per genome into a block
(the actions of one step, as numpy arrays, plus continuations); cells at the same
position are processed together. The benchmark is ``bench/bench_development.py``.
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

_GROW, _DRAW, _GROW2, _DRAW2 = 0, 1, 2, 3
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
    """What a thread at one program position does in one step."""

    __slots__ = ("codes", "ca", "sa", "r", "w", "n_links", "bias", "tau", "divides", "die",
                 "conts", "overflow")

    def __init__(self) -> None:
        self.n_links = 0
        self.bias: float | None = None
        self.tau: float | None = None
        self.divides: list[tuple[float, float, float, int]] = []
        self.die = False
        self.conts: list[int] = []
        self.overflow = False


def _check_genome(genome: Genome, setup: Setup) -> None:
    n = len(genome.subprograms)
    try:
        setup.check_genome(n)
    except SetupError as exc:
        raise DevelopmentError(str(exc)) from None
    for k, t in enumerate(genome.subprograms):
        if "JP" in t.ops:
            for i, op in enumerate(t.ops):
                if op == "JP":
                    j = t.params[i][0]
                    if not (float(j).is_integer() and 0 <= j < n):
                        raise DevelopmentError(f"subprogram {k} node {i}: JP k={j} but the "
                                               f"genome has subprograms 0..{n - 1}")


class _Compiler:
    """Compiles program positions ``(sub << 32) | node`` into :class:`_Block`s (memoised)."""

    def __init__(self, genome: Genome, max_actions: int) -> None:
        self.trees = genome.subprograms
        self.max_actions = max_actions
        self.blocks: dict[int, _Block] = {}
        self.children = [self._children(t) for t in self.trees]

    @staticmethod
    def _children(t) -> list[tuple[int, ...]]:
        ends, ar = t.ends, t.arities
        out: list[tuple[int, ...]] = []
        for i in range(len(ar)):
            if ar[i] == 0:
                out.append(())
            elif ar[i] == 1:
                out.append((i + 1,))
            else:
                kids, j = [], i + 1
                for _ in range(ar[i]):
                    kids.append(j)
                    j = ends[j]
                out.append(tuple(kids))
        return out

    def get(self, key: int) -> _Block:
        b = self.blocks.get(key)
        if b is None:
            b = self.blocks[key] = self._compile(key)
        return b

    def _compile(self, key: int) -> _Block:
        blk = _Block()
        codes: list[int] = []
        lp: list[tuple[float, float, float]] = []
        stack = [(key >> _SHIFT, key & ((1 << _SHIFT) - 1))]
        count = 0
        while stack:
            sub, i = stack.pop()
            count += 1
            if count > self.max_actions:
                out = _Block()
                out.overflow = True
                return out
            t = self.trees[sub]
            op = t.ops[i]
            kids = self.children[sub][i]
            if op == "JP":
                stack.append((int(t.params[i][0]), 0))
                continue
            if op.startswith("SIMULT"):
                stack.extend((sub, c) for c in reversed(kids))
                continue
            base = sub << _SHIFT
            if op == "DIVIDE":
                a, r = t.params[i]
                blk.divides.append((math.cos(a), math.sin(a), r, base | kids[1]))
                blk.conts.append(base | kids[0])
                continue
            code = _LINK_CODE.get(op)
            if code is not None:
                codes.append(code)
                lp.append(t.params[i])
            elif op == "SETBIAS":
                blk.bias = t.params[i][0]
            elif op == "SETTAU":
                blk.tau = t.params[i][0]
            elif op == "DIE":
                blk.die = True
            elif op not in _NOOPS:  # pragma: no cover - instruction set and compiler agree
                raise DevelopmentError(f"instruction {op} has no development semantics")
            if kids:
                blk.conts.append(base | kids[0])
        if codes:
            arr = np.array(lp, dtype=np.float64)
            blk.codes = np.array(codes, dtype=np.int8)
            blk.ca, blk.sa, blk.r, blk.w = np.cos(arr[:, 0]), np.sin(arr[:, 0]), arr[:, 1], \
                arr[:, 2]
            blk.n_links = len(codes)
        return blk


class _SetupCache:
    """Config-independent arrays derived from a setup (cached on the setup object)."""

    def __init__(self, setup: Setup) -> None:
        nm, ns, npr = len(setup.motors), len(setup.sensors), len(setup.precursors)
        self.n_fixed = nm + ns
        cells = [*setup.motors, *setup.sensors, *setup.precursors]
        n = len(cells)
        self.pos = np.array([c.pos for c in cells], dtype=np.float64).reshape(n, 2)
        self.module = np.array([c.module for c in cells], dtype=np.int64)
        self.kind = np.array([MOTONEURON] * nm + [SENSOR] * ns + [INTERNEURON] * npr,
                             dtype=np.int8)
        e1 = np.zeros((n, 2))
        e2 = np.zeros((n, 2))
        for j, p in enumerate(setup.precursors):
            a, b = p.basis()
            e1[nm + ns + j], e2[nm + ns + j] = a, b
        self.e1, self.e2 = e1, e2
        self.bias_fixed = np.array([m.bias for m in setup.motors] + [0.0] * ns)
        self.tau_fixed = np.array([m.tau for m in setup.motors] + [1.0] * ns)
        b = np.array([m.bounds for m in setup.modules], dtype=np.float64)
        self.lo, self.hi = b[:, :2].copy(), b[:, 2:].copy()
        self.inter = [(s, d, *setup.projection(s, d)) for s, d in (setup.inter or ())]
        self.lineage = np.array([-1] * (nm + ns) + list(range(npr)), dtype=np.int64)


def _cache(setup: Setup) -> _SetupCache:
    c = setup.__dict__.get("_dev_cache")
    if c is None:
        c = _SetupCache(setup)
        object.__setattr__(setup, "_dev_cache", c)
    return c


class _State:
    """Growable cell arrays and dense connection matrices ``A[pre, post]``, ``E[pre, post]``."""

    def __init__(self, sc: _SetupCache, setup: Setup, config: DevConfig) -> None:
        n = sc.pos.shape[0]
        cap = max(n + 8 * len(setup.precursors), 16)
        self.n = n
        self.cap = cap
        self.pos = np.zeros((cap, 2))
        self.pos[:n] = sc.pos
        self.e1 = np.zeros((cap, 2))
        self.e1[:n] = sc.e1
        self.e2 = np.zeros((cap, 2))
        self.e2[:n] = sc.e2
        self.module = np.zeros(cap, dtype=np.int64)
        self.module[:n] = sc.module
        self.kind = np.zeros(cap, dtype=np.int8)
        self.kind[:n] = sc.kind
        self.alive = np.zeros(cap, dtype=bool)
        self.alive[:n] = True
        self.lineage = np.full(cap, -1, dtype=np.int64)
        self.lineage[:n] = sc.lineage
        nf = sc.n_fixed
        self.bias = np.zeros(cap)
        self.tau = np.ones(cap)
        self.bias[:nf], self.tau[:nf] = sc.bias_fixed, sc.tau_fixed
        for j, p in enumerate(setup.precursors):
            self.bias[nf + j] = config.bias if p.bias is None else p.bias
            self.tau[nf + j] = config.tau if p.tau is None else p.tau
        self.A = np.zeros((cap, cap))
        self.E = np.zeros((cap, cap), dtype=bool)

    def grow(self, need: int) -> None:
        cap = max(2 * self.cap, need)
        for name in ("pos", "e1", "e2", "module", "kind", "alive", "lineage", "bias", "tau"):
            old = getattr(self, name)
            new = np.zeros((cap, *old.shape[1:]), dtype=old.dtype)
            new[: self.cap] = old
            setattr(self, name, new)
        for name in ("A", "E"):
            old = getattr(self, name)
            new = np.zeros((cap, cap), dtype=old.dtype)
            new[: self.cap, : self.cap] = old
            setattr(self, name, new)
        self.cap = cap


def develop(genome: Genome, setup: Setup, config: DevConfig | None = None) -> Development:
    """Execute ``genome`` on ``setup``; see the module docstring and docs/core.md.

    Raises:
        DevelopmentError: the genome is not well formed for the setup (a precursor's start
            subprogram or a JP target is missing). A well-formed genome never raises:
            guard rails end development with outcome ``"max_steps"`` / ``"max_cells"``.
    """
    config = config or DevConfig()
    _check_genome(genome, setup)
    sc = _cache(setup)
    st = _State(sc, setup, config)
    comp = _Compiler(genome, config.max_actions_per_step)
    nf = sc.n_fixed
    threads: dict[int, list[int]] = {nf + j: [p.program << _SHIFT]
                                     for j, p in enumerate(setup.precursors)}
    n_dev = len(setup.precursors)
    steps = 0
    outcome = "complete"
    notes: list[str] = []
    overflowed = False
    lo, hi = sc.lo, sc.hi

    while threads:
        if steps >= config.max_steps:
            outcome = "max_steps"
            notes.append(f"{len(threads)} cells still developing after {steps} steps")
            break
        steps += 1
        n0 = st.n
        groups: dict[int, list[int]] = {}
        births: list[tuple[int, float, float, float, int]] = []
        params: list[tuple[int, float | None, float | None]] = []
        deaths: list[int] = []
        new_threads: dict[int, list[int]] = {}
        get = comp.get
        for c in sorted(threads):
            nt: list[int] = []
            for key in threads[c]:
                blk = get(key)
                if blk.overflow:
                    overflowed = True
                    continue
                if blk.n_links:
                    g = groups.get(key)
                    if g is None:
                        groups[key] = [c]
                    else:
                        g.append(c)
                if blk.bias is not None or blk.tau is not None:
                    params.append((c, blk.bias, blk.tau))
                if blk.divides:
                    for ca, sa, r, dk in blk.divides:
                        births.append((c, ca, sa, r, dk))
                if blk.die:
                    deaths.append(c)
                if blk.conts:
                    nt.extend(blk.conts)
            if nt:
                new_threads[c] = nt

        # -- resolve the link targets against the snapshot ---------------------------------
        links = _resolve_links(st, sc, groups, comp.blocks, n0, lo, hi) if groups else None

        # -- (1) births ------------------------------------------------------------------
        if births:
            room = config.max_cells - n_dev
            if len(births) > room:
                births = births[: max(room, 0)]
                outcome = "max_cells"
                notes.append(f"more than {config.max_cells} cells at step {steps}")
            k = len(births)
            if k:
                if n0 + k > st.cap:
                    st.grow(n0 + k)
                M = np.fromiter((b[0] for b in births), dtype=np.int64, count=k)
                ca = np.fromiter((b[1] for b in births), dtype=np.float64, count=k)
                sa = np.fromiter((b[2] for b in births), dtype=np.float64, count=k)
                r = np.fromiter((b[3] for b in births), dtype=np.float64, count=k)
                D = np.arange(n0, n0 + k)
                d = ca[:, None] * st.e1[M] + sa[:, None] * st.e2[M]
                p = st.pos[M] + r[:, None] * d
                mod = st.module[M]
                st.pos[D] = np.minimum(np.maximum(p, lo[mod]), hi[mod])
                for name in ("e1", "e2", "module", "kind", "bias", "tau", "lineage"):
                    arr = getattr(st, name)
                    arr[D] = arr[M]
                st.alive[D] = True
                for X in (st.A, st.E):
                    X[D, :n0] = X[M, :n0]
                    X[:n0, D] = X[:n0, M]
                    X[M, D] = 0
                    X[D, M] = 0
                    X[D, D] = X[M, M]
                st.n = n0 + k
                n_dev += k
                for j, b in enumerate(births):
                    new_threads[n0 + j] = [b[4]]

        # -- (2) parameters --------------------------------------------------------------
        for c, b, tau in params:
            if b is not None:
                st.bias[c] = b
            if tau is not None:
                st.tau[c] = tau

        # -- (3) connections -------------------------------------------------------------
        if links is not None:
            pre, post, w = links
            if pre.size:
                o = np.lexsort((w, post, pre))
                pre, post, w = pre[o], post[o], w[o]
                np.add.at(st.A, (pre, post), w)
                st.E[pre, post] = True

        # -- (4) deaths ------------------------------------------------------------------
        if deaths:
            dd = np.unique(np.array(deaths, dtype=np.int64))
            st.alive[dd] = False
            st.A[dd, :] = 0
            st.A[:, dd] = 0
            st.E[dd, :] = False
            st.E[:, dd] = False
            n_dev -= dd.size
            for c in dd.tolist():
                new_threads.pop(c, None)

        threads = new_threads
        if outcome == "max_cells":
            break

    if overflowed:
        if outcome == "complete":
            outcome = "max_steps"
        notes.append(f"a cell's step exceeded {config.max_actions_per_step} instructions "
                     "(JP cycle?); its program was ended")
    return _finish(st, sc, setup, config, steps, outcome, "; ".join(notes))


def _resolve_links(st: _State, sc: _SetupCache, groups: dict[int, list[int]],
                   blocks: dict[int, _Block], n0: int, lo: np.ndarray, hi: np.ndarray):
    """Nearest-cell resolution of every link instruction of the step (vectorised)."""
    srcs, codes, cas, sas, rs, ws = [], [], [], [], [], []
    for key, cells in groups.items():
        blk = blocks[key]
        m = len(cells)
        if m == 1:
            srcs.append(np.full(blk.n_links, cells[0], dtype=np.int64))
            codes.append(blk.codes)
            cas.append(blk.ca)
            sas.append(blk.sa)
            rs.append(blk.r)
            ws.append(blk.w)
        else:
            srcs.append(np.repeat(np.array(cells, dtype=np.int64), blk.n_links))
            codes.append(np.tile(blk.codes, m))
            cas.append(np.tile(blk.ca, m))
            sas.append(np.tile(blk.sa, m))
            rs.append(np.tile(blk.r, m))
            ws.append(np.tile(blk.w, m))
    if len(srcs) == 1:
        src, code, ca, sa, r, w = srcs[0], codes[0], cas[0], sas[0], rs[0], ws[0]
    else:
        src, code, ca, sa = (np.concatenate(x) for x in (srcs, codes, cas, sas))
        r, w = np.concatenate(rs), np.concatenate(ws)
    d = ca[:, None] * st.e1[src] + sa[:, None] * st.e2[src]
    p = st.pos[src] + r[:, None] * d
    mod = st.module[src]
    n_ev = src.size
    intra = code < _GROW2
    if intra.all():
        ev = np.arange(n_ev)
        q, qm, qgrow = p, mod, code == _GROW
    else:
        evs, qs, qms, qgs = [], [], [], []
        ii = np.flatnonzero(intra)
        evs.append(ii)
        qs.append(p[ii])
        qms.append(mod[ii])
        qgs.append(code[ii] == _GROW)
        for s, dmod, scale, offset in sc.inter:
            jj = np.flatnonzero(~intra & (mod == s))
            if jj.size:
                evs.append(jj)
                qs.append(p[jj] * scale + offset)
                qms.append(np.full(jj.size, dmod, dtype=np.int64))
                qgs.append(code[jj] == _GROW2)
        ev, q, qm, qgrow = (np.concatenate(x) for x in (evs, qs, qms, qgs))
    if ev.size == 0:
        return None
    inside = np.all((q >= lo[qm]) & (q <= hi[qm]), axis=1)
    cpos = st.pos[:n0]
    ok = (st.module[:n0][None, :] == qm[:, None]) & st.alive[:n0][None, :]
    ok &= ~(qgrow[:, None] & (st.kind[:n0] == SENSOR)[None, :])
    dist = (q[:, 0:1] - cpos[None, :, 0]) ** 2 + (q[:, 1:2] - cpos[None, :, 1]) ** 2
    dist[~ok] = np.inf
    tgt = np.argmin(dist, axis=1)
    dmin = dist[np.arange(ev.size), tgt]
    valid = inside & np.isfinite(dmin)
    ev, tgt, dmin = ev[valid], tgt[valid], dmin[valid]
    if ev.size > np.unique(ev).size:  # several target modules: keep the nearest per event
        o = np.lexsort((dmin, ev))
        ev, tgt = ev[o], tgt[o]
        _, first = np.unique(ev, return_index=True)
        ev, tgt = ev[first], tgt[first]
    c = src[ev]
    grow = (code[ev] == _GROW) | (code[ev] == _GROW2)
    pre = np.where(grow, c, tgt)
    post = np.where(grow, tgt, c)
    return pre, post, w[ev]


def _reaching_motors(E: np.ndarray, motor_rows: np.ndarray) -> np.ndarray:
    """Boolean mask of the cells with a directed path to some motoneuron (motors included)."""
    reach = np.zeros(E.shape[0], dtype=bool)
    reach[motor_rows] = True
    frontier = reach.copy()
    while frontier.any():
        new = E[:, frontier].any(axis=1) & ~reach
        reach |= new
        frontier = new
    return reach


def _finish(st: _State, sc: _SetupCache, setup: Setup, config: DevConfig, steps: int,
            outcome: str, note: str) -> Development:
    n = st.n
    nm = len(setup.motors)
    nf = sc.n_fixed
    motors = np.arange(nm)
    sensors = np.arange(nm, nf)
    inter = nf + np.flatnonzero(st.alive[nf:n])
    alive_all = np.concatenate([motors, sensors, inter])
    Ea = st.E[np.ix_(alive_all, alive_all)]
    n_conn_before = int(Ea.sum())
    # pruning: interneurons with no directed path to any motoneuron
    E = st.E[:n, :n]
    reach = _reaching_motors(E, motors)
    kept = inter[reach[inter]]
    n_conn_after = int(st.E[np.ix_(np.concatenate([motors, sensors, kept]),
                                   np.concatenate([motors, sensors, kept]))].sum())
    sizes = Sizes(int(inter.size), n_conn_before, int(kept.size), n_conn_after)
    if config.prune:
        inter = kept
    neurons = np.concatenate([motors, inter])
    order = np.concatenate([neurons, sensors])
    sub = st.E[np.ix_(order, neurons)]
    pre, post = np.nonzero(sub)
    weight = st.A[order[pre], neurons[post]]
    spec = NetworkSpec(
        tau=st.tau[neurons], bias=st.bias[neurons], pre=pre, post=post, weight=weight,
        input_names=tuple(s.name for s in setup.sensors),
        motor_names=tuple(m.name for m in setup.motors), motor_index=motors,
        positions=st.pos[order], module=st.module[order], kind=st.kind[order])
    return Development(network=spec, positions=spec.positions,
                       lineage=st.lineage[order].copy(), sizes=sizes, steps=steps,
                       outcome=outcome, note=note)


__all__ = ["INTERNEURON", "MOTONEURON", "OUTCOMES", "SENSOR", "Development",
           "DevelopmentError", "Sizes", "develop"]
