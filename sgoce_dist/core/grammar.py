"""Context-free tree grammars as data; random generation, validation and parsing.

A grammar maps each variable to its productions ``OP(Var, Var, ...)``. A tree derives
from variable ``V`` when its root node's (op, arity) matches one of ``V``'s productions
and each child derives from the production's corresponding variable. Every node stores
the variable it was derived from, so crossover can exchange compatible subtrees.

Random generation picks productions with the grammar's weights among those whose
smallest completion still fits the remaining node budget (``max_nodes``), so bounded
recursive grammars (the unconstrained ablation grammar) always terminate. Parameters are
drawn uniformly in their ranges.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from .instructions import INSTRUCTIONS, InstructionSpec, ParamSpec, spec
from .tree import Genome, Tree, TreeError, parse_tree


class GrammarError(TreeError):
    """A tree that does not derive from its grammar."""


@dataclass(frozen=True)
class Production:
    """``op(children...)``: an instruction and the variables of its children."""

    op: str
    children: tuple[str, ...] = ()
    weight: float = 1.0

    def __str__(self) -> str:
        return f"{self.op}({', '.join(self.children)})" if self.children else self.op


@dataclass(frozen=True)
class Grammar:
    """A tree grammar.

    Attributes:
        name: e.g. ``"GRAM1"``.
        start: the start variable.
        rules: variable -> its productions.
        max_nodes: optional bound on tree size (required for recursive grammars).
        params: per-instruction parameter ranges overriding the instruction defaults.
    """

    name: str
    start: str
    rules: Mapping[str, tuple[Production, ...]]
    max_nodes: int | None = None
    params: Mapping[str, tuple[ParamSpec, ...]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.start not in self.rules:
            raise ValueError(f"{self.name}: start variable {self.start!r} has no rules")
        for var, prods in self.rules.items():
            for p in prods:
                s = spec(p.op)
                if len(p.children) not in s.arities:
                    raise ValueError(f"{self.name}: {var} -> {p} has arity {len(p.children)}, "
                                     f"{p.op} allows {s.arities}")
                for c in p.children:
                    if c not in self.rules:
                        raise ValueError(f"{self.name}: {var} -> {p}: unknown variable {c!r}")
        if any(math.isinf(v) for v in self.min_sizes.values()):
            raise ValueError(f"{self.name}: some variable derives no finite tree")

    def __hash__(self) -> int:
        return hash((self.name, self.start, self.max_nodes))

    def param_specs(self, op: str) -> tuple[ParamSpec, ...]:
        """Parameter ranges of ``op`` under this grammar."""
        return self.params.get(op, spec(op).params)

    @property
    def min_sizes(self) -> dict[str, float]:
        """Smallest tree size derivable from each variable (fixed point)."""
        cached = self.__dict__.get("_min_sizes")
        if cached is not None:
            return cached
        sizes = {v: math.inf for v in self.rules}
        changed = True
        while changed:
            changed = False
            for var, prods in self.rules.items():
                best = min(1 + sum(sizes[c] for c in p.children) for p in prods)
                if best < sizes[var]:
                    sizes[var], changed = best, True
        object.__setattr__(self, "_min_sizes", sizes)
        return sizes

    def match(self, var: str, op: str, arity: int) -> Production | None:
        """The production of ``var`` with this op and arity, if any."""
        return next((p for p in self.rules.get(var, ())
                     if p.op == op and len(p.children) == arity), None)

    # -- generation --------------------------------------------------------------
    def generate(self, rng: np.random.Generator, var: str | None = None,
                 budget: int | None = None) -> Tree:
        """A random tree derived from ``var`` (default: start) of at most ``budget`` nodes."""
        var = self.start if var is None else var
        if budget is None:
            budget = self.max_nodes if self.max_nodes is not None else 1 << 30
        mins = self.min_sizes
        if mins[var] > budget:
            raise GrammarError(f"{self.name}: no tree from {var} fits in {budget} nodes")
        ops, ars, pars, vs = [], [], [], []   # the new nodes' fields, in prefix order

        def grow(v: str, b: int) -> int:
            prods, cdf = self._choices(v, b)
            prod = prods[bisect_right(cdf, rng.random())]
            ops.append(prod.op)
            ars.append(len(prod.children))
            pars.append(self.random_params(prod.op, rng))
            vs.append(v)
            used = 1
            rest = sum(mins[c] for c in prod.children)
            for c in prod.children:
                rest -= mins[c]
                used += grow(c, int(b - used - rest))
            return used

        grow(var, budget)
        return Tree(tuple(ops), tuple(ars), tuple(pars), tuple(vs))

    def _choices(self, v: str, budget: int) -> tuple[tuple[Production, ...], tuple[float, ...]]:
        """The productions of ``v`` whose smallest tree fits in ``budget`` nodes and the cdf
        ``rng.choice(n, p=w / w.sum())`` draws from (searched right of one ``rng.random()``)."""
        cache = self.__dict__.setdefault("_choice_cache", {})
        if v not in cache:  # each production's smallest tree, the largest, all fitting
            sizes = tuple(1 + sum(self.min_sizes[c] for c in p.children) for p in self.rules[v])
            cache[v] = (sizes, max(sizes, default=0), (True,) * len(sizes))
        sizes, largest, all_fit = cache[v]
        fits = all_fit if budget >= largest else tuple(n <= budget for n in sizes)
        hit = cache.get((v, fits))
        if hit is None:
            prods = tuple(p for p, ok in zip(self.rules[v], fits, strict=True) if ok)
            w = np.array([p.weight for p in prods], dtype=float)
            c = (w / w.sum()).cumsum()
            c /= c[-1]
            hit = cache[(v, fits)] = (prods, tuple(float(x) for x in c))
        return hit

    def random_params(self, op: str, rng: np.random.Generator) -> tuple[float, ...]:
        """Uniform values for ``op``'s parameters: ``lo + (hi - lo) * rng.random()``."""
        if (ranges := self.__dict__.setdefault("_range_cache", {}).get(op)) is None:
            ranges = self.__dict__["_range_cache"][op] = tuple(  # (int?, lo, hi+1 or width)
                (True, int(p.lo), int(p.hi) + 1) if p.integer else
                (False, float(p.lo), float(p.hi) - float(p.lo)) for p in self.param_specs(op))
            if not all(math.isfinite(w) for _, _, w in ranges):  # as rng.uniform refuses
                raise OverflowError(f"{op}: a parameter's range exceeds valid bounds")
        return tuple([float(rng.integers(lo, w)) if integer else lo + w * rng.random()
                      for integer, lo, w in ranges])

    # -- validation --------------------------------------------------------------
    def annotate(self, tree: Tree, var: str | None = None) -> Tree:
        """Return ``tree`` with every node's variable set by derivation from ``var``.

        Raises:
            GrammarError: naming the first node that does not derive, and what was expected.
        """
        var = self.start if var is None else var
        out: list[str] = [""] * len(tree)

        def walk(i: int, v: str) -> None:
            op, ar = tree.ops[i], tree.arities[i]
            prod = self.match(v, op, ar)
            if prod is None:
                expected = " | ".join(str(p) for p in self.rules.get(v, ())) or "nothing"
                raise GrammarError(f"{self.name}: node {i} '{op}' with {ar} children does not "
                                   f"derive from variable '{v}'; expected {v} -> {expected}")
            for p, val in zip(self.param_specs(op), tree.params[i], strict=True):
                if not p.contains(val):
                    raise GrammarError(f"{self.name}: node {i} '{op}': parameter {p.name}={val} "
                                       f"outside [{p.lo}, {p.hi}]")
            out[i] = v
            for c, cv in zip(tree.children(i), prod.children, strict=True):
                walk(c, cv)

        walk(0, var)
        if self.max_nodes is not None and len(tree) > self.max_nodes:
            raise GrammarError(f"{self.name}: tree has {len(tree)} nodes > max {self.max_nodes}")
        return Tree(tree.ops, tree.arities, tree.params, tuple(out))

    def validate(self, tree: Tree, var: str | None = None) -> None:
        """Raise GrammarError unless ``tree`` derives from ``var`` with matching annotations."""
        annotated = self.annotate(tree, var)
        for i, (got, want) in enumerate(zip(tree.variables, annotated.variables, strict=True)):
            if got != want:
                raise GrammarError(f"{self.name}: node {i} '{tree.ops[i]}' is labelled with "
                                   f"variable {got!r}, but derives from {want!r}")

    def parse(self, text: str, var: str | None = None) -> Tree:
        """Parse the text form and annotate it under this grammar."""
        return self.annotate(parse_tree(text), var)


def parse_genome(text: str, grammars: Mapping[int, Grammar] | None = None) -> Genome:
    """Parse ``Genome.to_text()`` output; subprograms listed in ``grammars`` are annotated."""
    trees: dict[int, Tree] = {}
    for lineno, line in enumerate(text.strip().splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        head, sep, body = line.partition(":")
        if not sep or not head.strip().isdigit():
            raise TreeError(f"genome line {lineno}: expected 'k: TREE', got {line!r}")
        k = int(head)
        if k in trees:
            raise TreeError(f"genome line {lineno}: subprogram {k} defined twice")
        g = (grammars or {}).get(k)
        trees[k] = g.parse(body) if g else parse_tree(body)
    if sorted(trees) != list(range(len(trees))):
        raise TreeError(f"genome subprograms must be numbered 0..n-1, got {sorted(trees)}")
    return Genome(tuple(trees[k] for k in range(len(trees))))


def _g(name: str, start: str, rules: dict[str, str], max_nodes: int | None = None) -> Grammar:
    """Build a grammar from ``{"Var": "OP(A, B) | OP2"}`` strings."""
    parsed: dict[str, tuple[Production, ...]] = {}
    for var, rhs in rules.items():
        prods = []
        for alt in rhs.split("|"):
            alt = alt.strip()
            op, _, args = alt.partition("(")
            kids = tuple(a.strip() for a in args.rstrip(")").split(",")) if args else ()
            prods.append(Production(op.strip(), kids))
        parsed[var] = tuple(prods)
    return Grammar(name, start, parsed, max_nodes)


_NEURON = {"Bias": "SETBIAS | DEFBIAS", "Tau": "SETTAU | DEFTAU",
           "Connex": "SIMULT4(Link, Link, Link, Link)"}

GRAM1 = _g("GRAM1", "Start1", {
    "Start1": "DIVIDE(Level1, Level1)", "Level1": "DIVIDE(Level2, Level2)",
    "Level2": "DIVIDE(Neuron, Neuron)", "Neuron": "SIMULT3(Bias, Tau, Connex) | DIE",
    **_NEURON, "Link": "GROW | DRAW | NOLINK"})
"""Figure 4: locomotion (3 divisions, up to 8 neurons x 4 links per precursor)."""

GRAMT = _g("GRAMT", "Start2", {"Start2": "SIMULT8(" + ", ".join(["Link2"] * 8) + ")",
                               "Link2": "GROW2 | NOLINK"})
"""Figure 13: boolean speed command (up to 8 GROW2 into the locomotion module)."""

GRAMP = _g("GRAMP", "Start3", {
    "Start3": "DIVIDE(Levelb, Levelb)", "Levelb": "DIVIDE(Neuronb, Neuronb)",
    "Neuronb": "SIMULT3(Biasb, Taub, Connexb) | DIE", "Biasb": "SETBIAS | DEFBIAS",
    "Taub": "SETTAU | DEFTAU", "Connexb": "SIMULT4(Linkb, Linkb, Linkb, Linkb)",
    "Linkb": "GROW | DRAW | GROW2 | DRAW2 | NOLINK"})
"""Figure 17: transient stimuli S1/S2 (switching module)."""

GRAM2 = _g("GRAM2", "Start1", {
    "Start1": "DIVIDE(Level1, Level1)", "Level1": "DIVIDE(Neuron, Neuron)",
    "Neuron": "SIMULT3(Bias, Tau, Connex) | DIE", **_NEURON,
    "Link": "GROW | DRAW | GROW2 | NOLINK"})
"""Figure 20: goal seeking (2 divisions, up to 4 neurons x 4 links per precursor)."""

GRAM3 = _g("GRAM3", "Start1", {"Start1": "SIMULT3(Bias, Tau, Connex)", **_NEURON,
                               "Link": "GROW2 | NOLINK"})
"""Figure 23: obstacle avoidance (no division, up to 4 GROW2 per precursor)."""

GRAM3_DRAW = _g("GRAM3+DRAW", "Start1", {"Start1": "SIMULT3(Bias, Tau, Connex)", **_NEURON,
                                        "Link": "GROW2 | DRAW | NOLINK"})
"""GRAM3 whose links may also be DRAWs: connections into the neuron from a cell of its own
module (itself, the other precursor's neuron, an antenna's sensory cell), which GRAM3
leaves out; a self-connection makes the one neuron a memory of a touch."""

# Production weights of the unconstrained grammar: the expected number of children per
# node is about 0.96 (nearly critical branching), so random trees have a mean size of
# about 20 nodes with a long tail that the node bound cuts.
_UNCONSTRAINED_WEIGHTS = {"DIVIDE": 4.0, "SIMULT3": 1.0, "SIMULT4": 1.0, "SIMULT8": 0.25}


def unconstrained(max_nodes: int = 256, continuation_weight: float = 1.0) -> Grammar:
    """Any instruction anywhere (JP excluded), trees of at most ``max_nodes`` nodes."""
    prods: list[Production] = []
    for s in INSTRUCTIONS.values():
        if s.name == "JP":
            continue
        for ar in s.arities:
            w = _UNCONSTRAINED_WEIGHTS.get(s.name, continuation_weight if ar == 1 else 1.0)
            prods.append(Production(s.name, ("Any",) * ar, w))
    return Grammar(f"FREE{max_nodes}", "Any", {"Any": tuple(prods)}, max_nodes)


GRAMMARS: dict[str, Grammar] = {g.name: g for g in (GRAM1, GRAMT, GRAMP, GRAM2, GRAM3,
                                                    GRAM3_DRAW)}


def grammar_by_name(name: str) -> Grammar:
    """``GRAM1``...``GRAM3``, ``GRAMT``, ``GRAMP`` or ``FREE<n>`` (unconstrained, n nodes)."""
    if name in GRAMMARS:
        return GRAMMARS[name]
    if name.startswith("FREE") and name[4:].isdigit():
        return unconstrained(int(name[4:]))
    raise ValueError(f"unknown grammar {name!r}; known: {', '.join(GRAMMARS)}, FREE<n>")


__all__ = ["GRAM1", "GRAM2", "GRAM3", "GRAM3_DRAW", "GRAMP", "GRAMT", "Grammar", "GrammarError",
           "InstructionSpec", "Production", "grammar_by_name", "parse_genome", "unconstrained"]
