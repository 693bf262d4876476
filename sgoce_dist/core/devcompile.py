"""Development, part 1: program states compiled into per-step blocks (docs/core.md).

A cell's *state* is the tuple of its thread positions ``(sub << 32) | node``. The
:class:`Compiler` turns a state into a :class:`Block`: the acting instructions that the
cell executes in one step (structural ``SIMULTn`` / ``JP`` expanded), link instructions
as a numpy array, and the continuation state. Blocks that read only their own tree are
cached on the tree object, so fixed and frozen subprograms are compiled once.
"""

from __future__ import annotations

import math

import numpy as np

from .substrate import Setup, SetupError
from .tree import Genome

GROW, DRAW, GROW2, DRAW2 = 0.0, 1.0, 2.0, 3.0
"""Link instruction codes (column 0 of :attr:`Block.links`)."""
_LINK_CODE = {"GROW": GROW, "DRAW": DRAW, "GROW2": GROW2, "DRAW2": DRAW2}
_NOOPS = frozenset({"WAIT", "NOLINK", "DEFBIAS", "DEFTAU"})
SHIFT = 32
"""Bits of the node index in a thread position ``(sub << SHIFT) | node``."""
_MASK = (1 << SHIFT) - 1


class DevelopmentError(ValueError):
    """A genome that is not well formed for the setup (e.g. JP to a missing subprogram)."""


class Block:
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


def check_genome(genome: Genome, setup: Setup) -> list[list[tuple[int, ...]]]:
    """Validate JP targets and start subprograms; return every subprogram's child lists.

    Raises:
        DevelopmentError: a precursor's start subprogram or a JP target is missing.
    """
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


class Compiler:
    """Compiles program states (tuples of positions ``(sub << 32) | node``) into blocks."""

    def __init__(self, genome: Genome, kids: list[list[tuple[int, ...]]],
                 max_actions: int) -> None:
        self.trees = genome.subprograms
        self.max_actions = max_actions
        self.blocks: dict[tuple[int, ...], Block] = {}
        self.kids = kids

    def canon(self, key: int) -> int:
        """Follow JP chains from position ``key`` (bounded) to the first other node."""
        for _ in range(len(self.trees) + 1):
            sub, i = key >> SHIFT, key & _MASK
            t = self.trees[sub]
            if t.ops[i] != "JP":
                return key
            key = int(t.params[i][0]) << SHIFT
        return key

    def get(self, state: tuple[int, ...]) -> Block:
        """The block of a cell state (memoised per genome; see :meth:`single`)."""
        b = self.blocks.get(state)
        if b is None:
            if len(state) == 1:
                b = self.single(state[0])
            else:  # several threads: their blocks in thread order
                parts = [self.single(k) for k in state]
                b = Block()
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

    def single(self, key: int) -> Block:
        """The block of one thread at position ``key``. Blocks that read only their own
        tree (no JP followed) are also cached on the tree object, so fixed and frozen
        subprograms shared by many genomes are compiled once."""
        t = self.trees[key >> SHIFT]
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

    def _compile(self, key: int) -> tuple[Block, bool]:
        blk = Block()
        rows: list[tuple[float, float, float, float, float]] = []
        conts: list[int] = []
        trees, allkids = self.trees, self.kids
        pure = True
        stack = [(key >> SHIFT, key & _MASK)]
        count = 0
        while stack:
            sub, i = stack.pop()
            count += 1
            if count > self.max_actions:  # this thread's step never ends: drop it
                out = Block()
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
            base = sub << SHIFT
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
        for j, c in enumerate(conts):
            if trees[c >> SHIFT].ops[c & _MASK] == "JP":
                conts[j] = self.canon(c)
                pure = False
        for j, (a, b, r, d) in enumerate(blk.divides):
            if trees[d >> SHIFT].ops[d & _MASK] == "JP":
                blk.divides[j] = (a, b, r, self.canon(d))
                pure = False
        if rows:
            blk.links = np.array(rows, dtype=np.float64)
        blk.conts = tuple(conts)
        return blk, pure


__all__ = ["DRAW", "DRAW2", "GROW", "GROW2", "SHIFT", "Block", "Compiler", "DevelopmentError",
           "check_genome"]
