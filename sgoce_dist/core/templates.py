"""Genome templates: the structure of a stage's genomes (fixed, frozen, evolved slots).

The builders of :mod:`.setups` return a :class:`GenomeTemplate` with their setup.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .grammar import Grammar
from .operators import GenomeSpec
from .tree import Genome, Tree, TreeError


@dataclass(frozen=True)
class GenomeTemplate:
    """The structure of a stage's genomes.

    Attributes:
        fixed: one entry per subprogram: the fixed tree, or ``None`` for an evolved slot or
            an unfilled frozen slot.
        evolved: ``(index, grammar)`` of every evolved subprogram, in index order.
        frozen: indices of the subprograms frozen from earlier stages (filled or not).
        names: a human-readable role per subprogram.
    """

    fixed: tuple[Tree | None, ...]
    evolved: tuple[tuple[int, Grammar], ...]
    frozen: tuple[int, ...] = ()
    names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.fixed)
        ev = [i for i, _ in self.evolved]
        for i in ev + list(self.frozen):
            if not 0 <= i < n:
                raise ValueError(f"template slot {i} outside 0..{n - 1}")
        for i in ev:
            if self.fixed[i] is not None:
                raise ValueError(f"template slot {i} is both evolved and fixed")
        for i in range(n):
            if self.fixed[i] is None and i not in ev and i not in self.frozen:
                raise ValueError(f"template slot {i} is neither fixed, evolved nor frozen")

    @property
    def n_subprograms(self) -> int:
        return len(self.fixed)

    @property
    def evolved_indices(self) -> tuple[int, ...]:
        return tuple(i for i, _ in self.evolved)

    def grammar(self, index: int | None = None) -> Grammar:
        """The grammar of evolved slot ``index`` (default: the only/first one)."""
        if index is None:
            return self.evolved[0][1]
        for i, g in self.evolved:
            if i == index:
                return g
        raise KeyError(f"subprogram {index} does not evolve")

    def with_frozen(self, index: int, tree: Tree) -> GenomeTemplate:
        """A copy with frozen slot ``index`` filled by ``tree``."""
        if index not in self.frozen:
            raise ValueError(f"subprogram {index} is not a frozen slot (frozen: {self.frozen})")
        fixed = list(self.fixed)
        fixed[index] = tree
        return GenomeTemplate(tuple(fixed), self.evolved, self.frozen, self.names)

    def genome(self, evolved: Tree | Sequence[Tree] | Mapping[int, Tree],
               frozen: Mapping[int, Tree] | None = None) -> Genome:
        """The full genome from the evolved tree(s) (one tree, a sequence in slot order, or
        ``{index: tree}``); ``frozen`` fills frozen slots that the template left empty.

        Raises:
            TreeError: wrong number of evolved trees, or an unfilled frozen slot.
        """
        if isinstance(evolved, Tree):
            evolved = [evolved]
        if not isinstance(evolved, Mapping):
            evolved = list(evolved)
            if len(evolved) != len(self.evolved):
                raise TreeError(f"template evolves {len(self.evolved)} subprogram(s), "
                                f"got {len(evolved)} tree(s)")
            evolved = dict(zip(self.evolved_indices, evolved, strict=True))
        if sorted(evolved) != sorted(self.evolved_indices):
            raise TreeError(f"evolved trees for slots {sorted(evolved)}, template evolves "
                            f"{list(self.evolved_indices)}")
        subs: list[Tree] = []
        for i, t in enumerate(self.fixed):
            if i in evolved:
                t = evolved[i]
            elif t is None:
                t = (frozen or {}).get(i)
                if t is None:
                    raise TreeError(f"frozen subprogram {i} ({self.role(i)}) is not filled")
            subs.append(t)
        return Genome(tuple(subs))

    def genome_spec(self, frozen: Mapping[int, Tree] | None = None) -> GenomeSpec:
        """The EA's view of this template: fixed and frozen slots filled, evolved slots with
        their grammars (``frozen`` fills frozen slots that the template left empty)."""
        # the evolved slots hold any tree of their grammar: random_genome replaces them
        template = self.genome({i: g.generate(np.random.default_rng(0))
                                for i, g in self.evolved}, frozen)
        return GenomeSpec(template, self.evolved)

    def random_genome(self, rng: np.random.Generator,
                      frozen: Mapping[int, Tree] | None = None) -> Genome:
        """A genome whose evolved slots are fresh random trees of their grammars."""
        return self.genome_spec(frozen).random_genome(rng)

    def evolved_trees(self, genome: Genome) -> tuple[Tree, ...]:
        """The evolved subprograms of ``genome``, in slot order."""
        return tuple(genome.subprograms[i] for i in self.evolved_indices)

    def validate(self, genome: Genome) -> None:
        """Raise TreeError unless ``genome`` fits the template (fixed slots equal, evolved
        slots derive from their grammars)."""
        if len(genome.subprograms) != self.n_subprograms:
            raise TreeError(f"genome has {len(genome.subprograms)} subprograms, template "
                            f"{self.n_subprograms}")
        ev = dict(self.evolved)
        for i, t in enumerate(genome.subprograms):
            if i in ev:
                ev[i].validate(t)
            elif self.fixed[i] is not None and self.fixed[i] != t:
                raise TreeError(f"subprogram {i} ({self.role(i)}) differs from the template")

    def role(self, i: int) -> str:
        return self.names[i] if i < len(self.names) else f"subprogram {i}"


__all__ = ["GenomeTemplate"]
