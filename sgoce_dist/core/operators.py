"""Variation of genomes (paper §3.3, docs/ea.md).

:class:`GenomeSpec` binds a genome template (all fixed subprograms) to the subprogram(s)
that evolve and their grammars, and composes the tree operators of :mod:`.treeops`
(re-exported here) into :meth:`GenomeSpec.vary`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .grammar import Grammar, GrammarError
from .tree import Genome
from .treeops import (
    CrossoverInfo,
    crossover,
    crossover_info,
    mutate_params,
    param_slots,
    parameter_mutation,
    reflect,
    subtree_mutation,
)


class GenomeError(GrammarError):
    """A genome that does not match its :class:`GenomeSpec`."""


class VariationParams(Protocol):
    """What :meth:`GenomeSpec.vary` reads from its config (``EAConfig`` provides it)."""

    p_crossover: float
    p_mutation: float
    binom_n: int
    binom_p: float
    param_sigma: float


@dataclass(frozen=True)
class DefaultVariation:
    """The paper's variation parameters (§3.3); used when ``vary`` gets no config."""

    p_crossover: float = 0.6
    p_mutation: float = 0.2
    binom_n: int = 6
    binom_p: float = 0.5
    param_sigma: float = 0.1


@dataclass(frozen=True)
class Variation:
    """What :meth:`GenomeSpec.vary_info` did (for the integration log)."""

    crossover: bool          # a subtree was actually exchanged
    subtree_mutation: bool
    n_params: int            # parameters perturbed

    def code(self) -> str:
        """Compact form for logs, e.g. ``"xm3"`` (crossover, mutation, 3 parameters)."""
        return ("x" if self.crossover else "") + ("m" if self.subtree_mutation else "") + \
            str(self.n_params)


@dataclass(frozen=True, eq=False)
class GenomeSpec:
    """The genome template and which subprograms evolve under which grammar.

    Attributes:
        template: a genome holding every fixed subprogram (the evolved slots' contents
            are ignored by :meth:`random_genome`, but must be trees).
        evolved: ``(subprogram index, grammar)`` pairs, usually one.
        initial: genomes that take the first slots of the initial population (e.g. the
            champions of an earlier run); each must pass :meth:`validate`.
    """

    template: Genome
    evolved: tuple[tuple[int, Grammar], ...]
    initial: tuple[Genome, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "evolved", tuple((int(k), g) for k, g in self.evolved))
        if not self.evolved:
            raise ValueError("GenomeSpec needs at least one evolved subprogram")
        n = len(self.template.subprograms)
        seen = set()
        for k, g in self.evolved:
            if not 0 <= k < n:
                raise ValueError(f"evolved subprogram {k} out of range 0..{n - 1}")
            if k in seen:
                raise ValueError(f"subprogram {k} listed twice in evolved")
            if not isinstance(g, Grammar):
                raise TypeError(f"subprogram {k}: expected a Grammar, got {type(g).__name__}")
            seen.add(k)
        object.__setattr__(self, "_indices", tuple(k for k, _ in self.evolved))
        object.__setattr__(self, "_grammars", [g for _, g in self.evolved])
        object.__setattr__(self, "_fixed", tuple(k for k in range(n) if k not in seen))
        object.__setattr__(self, "initial", tuple(self.initial))
        for i, g in enumerate(self.initial):
            if not isinstance(g, Genome):
                raise TypeError(f"initial genome {i}: expected a Genome, got {type(g).__name__}")
            try:
                self.validate(g)
            except GenomeError as exc:
                raise GenomeError(f"initial genome {i}: {exc}") from exc

    @classmethod
    def single(cls, grammar: Grammar) -> GenomeSpec:
        """A one-subprogram genome (subprogram 0) evolving under ``grammar``."""
        any_tree = grammar.generate(np.random.default_rng(0))  # random_genome replaces it
        return cls(Genome((any_tree,)), ((0, grammar),))

    # -------------------------------------------------------------------------
    def random_genome(self, rng: np.random.Generator) -> Genome:
        """The template with every evolved subprogram generated afresh (in index order)."""
        subs = list(self.template.subprograms)
        for k, g in self.evolved:
            subs[k] = g.generate(rng)
        return Genome(tuple(subs))

    def validate(self, genome: Genome) -> None:
        """Raise :class:`GenomeError` unless ``genome`` matches this spec.

        Fixed subprograms must equal the template's; evolved ones must derive from their
        grammar's start variable with matching node annotations. The message names the
        subprogram, and (from the grammar) the node and the expected variable.
        """
        n = len(self.template.subprograms)
        if len(genome.subprograms) != n:
            raise GenomeError(f"genome has {len(genome.subprograms)} subprograms, "
                              f"spec expects {n}")
        for k in self._fixed:  # type: ignore[attr-defined]
            if genome.subprograms[k] != self.template.subprograms[k]:
                raise GenomeError(f"subprogram {k} is fixed but differs from the template: "
                                  f"{genome.subprograms[k].to_text()!r}")
        for k, g in self.evolved:
            try:
                g.validate(genome.subprograms[k])
            except GrammarError as exc:
                raise GenomeError(f"subprogram {k}: {exc}") from exc

    def vary(self, parent_a: Genome, parent_b: Genome | None, rng: np.random.Generator,
             config: VariationParams | None = None) -> Genome:
        """Offspring of ``parent_a`` (see :meth:`vary_info`)."""
        return self.vary_info(parent_a, parent_b, rng, config)[0]

    def vary_info(self, parent_a: Genome, parent_b: Genome | None,
                  rng: np.random.Generator, config: VariationParams | None = None
                  ) -> tuple[Genome, Variation]:
        """Apply the paper's operators in order and report what was applied.

        Draw order (fixed, part of the reproducibility contract):

        1. ``u_c = rng.random()``; if ``u_c < p_crossover`` and ``parent_b`` is given:
           crossover on one evolved subprogram (drawn uniformly if several) with B's
           same subprogram;
        2. ``u_m = rng.random()``; if ``u_m < p_mutation``: subtree mutation of one
           evolved subprogram (drawn uniformly if several);
        3. parameter mutation over all evolved subprograms jointly (always).
        """
        cfg = config if config is not None else _DEFAULTS
        idx: tuple[int, ...] = self._indices  # type: ignore[attr-defined]
        grammars: list[Grammar] = self._grammars  # type: ignore[attr-defined]
        trees = [parent_a.subprograms[k] for k in idx]
        crossed = mutated = False
        if rng.random() < cfg.p_crossover and parent_b is not None:
            s = int(rng.integers(len(idx))) if len(idx) > 1 else 0
            new, info = crossover_info(trees[s], parent_b.subprograms[idx[s]], rng,
                                       grammars[s].max_nodes)
            crossed = info.node_a is not None
            trees[s] = new
        if rng.random() < cfg.p_mutation:
            s = int(rng.integers(len(idx))) if len(idx) > 1 else 0
            trees[s] = subtree_mutation(trees[s], grammars[s], rng)
            mutated = True
        trees, n_params = mutate_params(trees, grammars, rng, cfg.binom_n, cfg.binom_p,
                                        cfg.param_sigma)
        subs = list(parent_a.subprograms)
        for k, t in zip(idx, trees, strict=True):
            subs[k] = t
        return Genome(tuple(subs)), Variation(crossed, mutated, n_params)


_DEFAULTS = DefaultVariation()

__all__ = ["CrossoverInfo", "DefaultVariation", "GenomeError", "GenomeSpec", "Variation",
           "VariationParams", "crossover", "crossover_info", "mutate_params",
           "param_slots", "parameter_mutation", "reflect", "subtree_mutation"]
