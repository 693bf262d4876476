"""The variation operators on trees (paper §3.3, docs/ea.md).

Pure functions of trees/genomes and an explicit :class:`numpy.random.Generator`; no
global random state. Every operator returns a *new* tree that derives from the same
grammar variable as its input (the property tests check this for every shipped grammar).

* :func:`crossover` — compatible-subtree crossover: a uniformly random node ``i`` of
  parent A among those whose grammar variable also labels some node of parent B, then a
  uniformly random node ``j`` of B derived from the same variable whose subtree keeps the
  offspring within ``max_nodes``; offspring = A with subtree ``i`` replaced by B's
  subtree ``j``. If no ``j`` fits, another ``i`` is drawn (at most ``max_tries`` draws in
  all); if none fits, A is returned unchanged (``crossover_info`` reports it).
* :func:`subtree_mutation` — a uniformly random node's subtree is replaced by a tree
  freshly generated from the node's variable by ``Grammar.generate`` with a node budget
  that keeps the whole tree within ``max_nodes``.
* :func:`parameter_mutation` — the number ``c`` of parameters to modify is drawn from
  Binomial(n, p) (paper: n = 6, p = 0.5) and capped at the number ``m`` of real-valued
  parameters of the evolved subprogram(s); ``c`` distinct parameters are chosen
  uniformly without replacement among the ``m``; each is perturbed by a Gaussian of
  standard deviation ``sigma · (hi − lo)`` and folded back into ``[lo, hi]`` by
  reflection (:func:`reflect`). Integer parameters (``JP``'s ``k``) are never mutated.

:mod:`.operators` composes them on genomes (:class:`~sgoce_dist.core.operators.GenomeSpec`).
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass
from itertools import accumulate

import numpy as np

from .grammar import Grammar, GrammarError
from .tree import Tree


# --------------------------------------------------------------------------- helpers
def reflect(value: float, lo: float, hi: float) -> float:
    """Fold ``value`` into ``[lo, hi]`` by reflection at the bounds.

    With ``w = hi − lo`` and ``y = (value − lo) mod 2w``: the result is ``lo + y`` if
    ``y ≤ w`` else ``lo + 2w − y`` — i.e. reflection repeated as often as needed (a
    perturbation several ranges wide still lands inside). A final clamp guards against
    rounding. ``w = 0`` gives ``lo``.
    """
    w = hi - lo
    if w <= 0.0:
        return float(lo)
    y = math.fmod(value - lo, 2.0 * w)
    if y < 0.0:
        y += 2.0 * w
    if y > w:
        y = 2.0 * w - y
    return float(min(max(lo + y, lo), hi))


def _subtree_size(tree: Tree, i: int) -> int:
    return tree.ends[i] - i


_TREE_FIELDS = ("ops", "arities", "params", "variables")
_FAST = tuple(Tree.__dataclass_fields__) == _TREE_FIELDS and "ends" not in getattr(
    Tree, "__slots__", ())


def _make_tree(ops: tuple, arities: tuple, params: tuple, variables: tuple,
               ends: tuple[int, ...] | None) -> Tree:
    """Build a tree known to be well formed (assembled from valid trees' slices).

    Skips ``Tree.__post_init__``'s re-check and pre-fills the ``ends`` cache; falls
    back to the checked constructor if ``Tree``'s layout is not the one expected. The
    property tests validate every offspring, so a wrong assembly cannot go unnoticed.
    """
    if not _FAST:
        return Tree(ops, arities, params, variables)
    t = object.__new__(Tree)
    d = t.__dict__   # a frozen dataclass's fields live there
    d["ops"], d["arities"], d["params"], d["variables"] = ops, arities, params, variables
    if ends is not None:
        d["ends"] = ends
    return t


def _replace(a: Tree, i: int, b: Tree, j: int) -> Tree:
    """``a`` with its subtree at ``i`` replaced by ``b``'s subtree at ``j``."""
    ea, eb = a.ends[i], b.ends[j]
    old, sub = a.ends, b.ends
    delta = (eb - j) - (ea - i)
    shift = i - j
    ends = tuple([x + delta if x > i else x for x in old[:i]]
                 + [x + shift for x in sub[j:eb]] + [x + delta for x in old[ea:]])
    return _make_tree(a.ops[:i] + b.ops[j:eb] + a.ops[ea:],
                      a.arities[:i] + b.arities[j:eb] + a.arities[ea:],
                      a.params[:i] + b.params[j:eb] + a.params[ea:],
                      a.variables[:i] + b.variables[j:eb] + a.variables[ea:], ends)


# ------------------------------------------------------------------------- crossover
@dataclass(frozen=True)
class CrossoverInfo:
    """What :func:`crossover_info` did: nodes exchanged, or ``None`` if it fell back."""

    node_a: int | None
    node_b: int | None
    variable: str | None


def _nodes_by_variable(t: Tree) -> dict[str | None, list[int]]:
    """Variable -> the nodes derived from it, ascending (cached on the tree: a parent
    donates to many offspring)."""
    hit = t.__dict__.get("_by_var")
    if hit is None:
        hit = {}
        for j, v in enumerate(t.variables):
            hit.setdefault(v, []).append(j)
        t.__dict__["_by_var"] = hit
    return hit


def _labelled(t: Tree) -> tuple[frozenset[str], list[int]]:
    """The grammar variables of ``t`` and its nodes that have one, ascending (cached on
    the tree)."""
    hit = t.__dict__.get("_labelled")
    if hit is None:
        nodes = [i for i, v in enumerate(t.variables) if v is not None]
        hit = t.__dict__["_labelled"] = (frozenset(t.variables[i] for i in nodes), nodes)
    return hit


def crossover_info(a: Tree, b: Tree, rng: np.random.Generator,
                   max_nodes: int | None = None, max_tries: int = 8
                   ) -> tuple[Tree, CrossoverInfo]:
    """Compatible-subtree crossover (module docstring); returns offspring and info.

    Args:
        a: the parent that receives the subtree (offspring = a modified).
        b: the donor parent (same subprogram, same grammar).
        rng: the event's generator.
        max_nodes: bound on the offspring size (the grammar's ``max_nodes``) or None.
        max_tries: draws of ``i`` before giving up (A returned unchanged).
    """
    if max_tries < 1:
        raise ValueError(f"max_tries must be >= 1, got {max_tries}")
    by_var = _nodes_by_variable(b)
    labels, labelled = _labelled(a)
    if labels <= by_var.keys():   # the usual case: every variable of a occurs in b
        cand_a = labelled
    else:
        cand_a = [i for i, v in enumerate(a.variables) if v is not None and v in by_var]
    if not cand_a:
        return a, CrossoverInfo(None, None, None)
    n_a = len(a)
    for _ in range(max_tries):
        i = cand_a[int(rng.integers(len(cand_a)))]
        var = a.variables[i]
        cand_b = by_var[var]
        if max_nodes is not None:
            room = max_nodes - (n_a - _subtree_size(a, i))
            ends_b = b.ends
            cand_b = [j for j in cand_b if ends_b[j] - j <= room]
            if not cand_b:
                continue
        j = cand_b[int(rng.integers(len(cand_b)))]
        return _replace(a, i, b, j), CrossoverInfo(i, j, var)
    return a, CrossoverInfo(None, None, None)


def crossover(a: Tree, b: Tree, rng: np.random.Generator, max_nodes: int | None = None,
              max_tries: int = 8) -> Tree:
    """Offspring of :func:`crossover_info` (A with a compatible subtree of B)."""
    return crossover_info(a, b, rng, max_nodes, max_tries)[0]


# -------------------------------------------------------------------------- mutation
def subtree_mutation(tree: Tree, grammar: Grammar, rng: np.random.Generator) -> Tree:
    """Replace a uniformly random node's subtree by a fresh one from the same variable.

    The fresh subtree gets the budget ``max_nodes − (len(tree) − size of the old
    subtree)`` (no bound when the grammar has none), so the result respects
    ``grammar.max_nodes``; since the old subtree itself fits, the budget is never below
    the variable's smallest derivation for a valid tree.

    Raises:
        GrammarError: if the chosen node has no grammar variable (unannotated tree).
    """
    i = int(rng.integers(len(tree)))
    var = tree.variables[i]
    if var is None:
        raise GrammarError(f"{grammar.name}: node {i} '{tree.ops[i]}' has no grammar "
                           f"variable; annotate the tree with Grammar.annotate first")
    budget = None
    if grammar.max_nodes is not None:
        budget = grammar.max_nodes - (len(tree) - _subtree_size(tree, i))
    return _replace(tree, i, grammar.generate(rng, var, budget), 0)


_TABLES: dict[int, tuple[Grammar, dict[str, tuple[tuple[int, float, float], ...]],
                        dict[str, int]]] = {}


def _param_tables(grammar: Grammar
                  ) -> tuple[dict[str, tuple[tuple[int, float, float], ...]], dict[str, int]]:
    """op -> ``(parameter index, lo, hi)`` of its real-valued parameters, and op -> how
    many it has (cached per grammar)."""
    hit = _TABLES.get(id(grammar))
    if hit is not None and hit[0] is grammar:
        return hit[1], hit[2]
    from .instructions import INSTRUCTIONS
    table = {op: tuple((k, float(p.lo), float(p.hi))
                       for k, p in enumerate(grammar.param_specs(op)) if not p.integer)
             for op in INSTRUCTIONS}
    counts = {op: len(v) for op, v in table.items()}
    _TABLES[id(grammar)] = (grammar, table, counts)
    return table, counts


def _slot_ends(tree: Tree, grammar: Grammar) -> list[int]:
    """Running count of real-valued parameters, node by node: node ``i`` holds slots
    ``ends[i - 1]`` (0 for the root) to ``ends[i] - 1``. Cached on the tree (an unchanged
    subprogram is shared by a lineage)."""
    hit = tree.__dict__.get("_slot_ends")
    if hit is None or hit[0] is not grammar:
        counts = _param_tables(grammar)[1]
        hit = tree.__dict__["_slot_ends"] = (
            grammar, list(accumulate(map(counts.__getitem__, tree.ops))))
    return hit[1]


def param_slots(tree: Tree, grammar: Grammar) -> list[tuple[int, int, float, float]]:
    """``(node, parameter index, lo, hi)`` of every real-valued parameter of ``tree``."""
    table = _param_tables(grammar)[0]
    return [(i, k, lo, hi) for i, op in enumerate(tree.ops) for k, lo, hi in table[op]]


_SHAPE_CACHES = ("_slot_ends", "_by_var", "_labelled")
"""The per-tree caches a parameter-mutated copy shares with its original."""


def mutate_params(trees: list[Tree], grammars: list[Grammar], rng: np.random.Generator,
                  binom_n: int = 6, binom_p: float = 0.5, sigma: float = 0.1
                  ) -> tuple[list[Tree], int]:
    """Parameter mutation over the real-valued parameters of several trees jointly.

    Slots are numbered tree by tree, node by node (prefix order), parameter by
    parameter (the order of :func:`param_slots`). Returns the new trees (unchanged ones
    are the same objects) and the number of parameters modified. Draw order:
    ``binomial``; if the count ``c > 0``, ``choice(m, c, replace=False)`` and
    ``normal(size=c)`` (the normals are applied to the chosen slots in increasing slot
    order).
    """
    count = int(rng.binomial(binom_n, binom_p))
    if count == 0:
        return list(trees), 0
    ends = [_slot_ends(t, g) for t, g in zip(trees, grammars, strict=True)]
    m = sum(e[-1] for e in ends if e)
    count = min(count, m)
    if count == 0:
        return list(trees), 0
    chosen = sorted(rng.choice(m, size=count, replace=False).tolist())
    noise = rng.normal(0.0, 1.0, size=count).tolist()
    out = list(trees)
    c = 0          # next chosen slot
    base = 0       # slot number of the current tree's first parameter
    for t_idx, (tree, e, g) in enumerate(zip(trees, ends, grammars, strict=True)):
        end = base + (e[-1] if e else 0)
        if c < count and chosen[c] < end:
            table = _param_tables(g)[0]
            plist = list(tree.params)
            while c < count and chosen[c] < end:
                s = chosen[c] - base
                i = bisect_right(e, s)               # the node holding slot s
                k, lo, hi = table[tree.ops[i]][s - (e[i - 1] if i else 0)]
                vals = list(plist[i])
                vals[k] = reflect(vals[k] + noise[c] * sigma * (hi - lo), lo, hi)
                plist[i] = tuple(vals)
                c += 1
            cache = getattr(tree, "__dict__", {})
            new = out[t_idx] = _make_tree(tree.ops, tree.arities, tuple(plist),
                                          tree.variables, cache.get("ends"))
            for k in _SHAPE_CACHES:   # they depend on ops and variables only
                if k in cache:
                    new.__dict__[k] = cache[k]
        base = end
    return out, count


def parameter_mutation(tree: Tree, grammar: Grammar, rng: np.random.Generator,
                       binom_n: int = 6, binom_p: float = 0.5, sigma: float = 0.1) -> Tree:
    """Single-tree :func:`mutate_params` (see the module docstring)."""
    return mutate_params([tree], [grammar], rng, binom_n, binom_p, sigma)[0][0]


__all__ = ["CrossoverInfo", "crossover", "crossover_info", "mutate_params", "param_slots",
           "parameter_mutation", "reflect", "subtree_mutation"]
