"""A tiny deterministic ask/tell task source with the Evolver's ordered-mode semantics.

Used by the runtime tests so that they exercise scheduling, faults, logging and resume
independently of the real EA (select it with SGOCE_EVOLVER_FACTORY=tests.coordinator.toy:make).
Population: ``pop`` floats on a ring; offspring k (after the initial population) copies a
random member, perturbed, and replaces a random member if better. Ordered mode: results
are integrated in eval-id order and task k is generated exactly when results
``0..k-W`` have been integrated, from ``Generator(SeedSequence([seed, k]))``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class ToyGenome:
    values: tuple[float, ...]

    def to_wire(self) -> dict:
        return {"toy": list(self.values)}

    @classmethod
    def from_wire(cls, d: dict) -> ToyGenome:
        return cls(tuple(d["toy"]))

    def to_text(self) -> str:
        return repr(self.values)


@dataclass(frozen=True)
class ToyTask:
    eval_id: int
    island: int
    genome: ToyGenome
    seed: int


@dataclass(frozen=True)
class ToyResult:
    fitness: float
    terms: dict = field(default_factory=dict)
    failed: bool = False
    reason: str = ""


class ToyEvolver:
    def __init__(self, seed: int, budget: int, pop: int = 8, window: int = 4,
                 ordered: bool = True):
        self.seed, self.budget, self.pop_size = seed, budget, pop
        self.window, self.ordered = max(1, window), ordered
        self.total = pop + budget
        self.population: list[tuple[ToyGenome, float]] = []
        self.next_id = 0
        self.integrated = 0
        self.buffer: dict[int, ToyResult] = {}
        self.genomes: dict[int, ToyGenome] = {}
        self.pending: list[ToyTask] = []   # generated, not yet handed out
        self.told: set[int] = set()
        self.history: list[int] = []

    def _rng(self, k: int, purpose: int = 0) -> np.random.Generator:
        return np.random.Generator(np.random.PCG64(np.random.SeedSequence([self.seed, k,
                                                                            purpose])))

    def _make(self, k: int) -> ToyTask:
        rng = self._rng(k)
        if k < self.pop_size:
            g = ToyGenome(tuple(float(x) for x in rng.normal(size=3)))
        else:
            parent = self.population[int(rng.integers(len(self.population)))][0]
            g = ToyGenome(tuple(v + float(rng.normal(scale=0.1)) for v in parent.values))
        self.genomes[k] = g
        return ToyTask(k, 0, g, int(self._rng(k, 1).integers(2**63)))

    def _can_generate(self, k: int) -> bool:
        if k >= self.total:
            return False
        if k < self.pop_size:
            return True
        if not self.ordered:
            return len(self.population) >= self.pop_size
        return self.integrated >= max(self.pop_size, k - self.window + 1)

    def _refill(self) -> None:
        while self._can_generate(self.next_id) and (
                not self.ordered or self.next_id < self.pop_size
                or self.integrated == max(self.pop_size, self.next_id - self.window + 1)):
            self.pending.append(self._make(self.next_id))
            self.next_id += 1

    def ask(self) -> ToyTask | None:
        if not self.pending:
            if self.ordered:
                self._refill()
            elif self._can_generate(self.next_id):
                self.pending.append(self._make(self.next_id))
                self.next_id += 1
        return self.pending.pop(0) if self.pending else None

    def _integrate(self, k: int, r: ToyResult) -> list[dict]:
        f = -math.inf if r.failed else float(r.fitness)
        g = self.genomes.pop(k)
        self.history.append(k)
        self.integrated += 1
        if k < self.pop_size:
            self.population.append((g, f))
            return []
        slot = int(self._rng(k, 2).integers(len(self.population)))
        if f > self.population[slot][1]:
            self.population[slot] = (g, f)
            return [{"type": "replace", "slot": slot}]
        return []

    def tell(self, eval_id: int, result: ToyResult) -> list[dict]:
        if eval_id in self.told:
            raise ValueError(f"eval {eval_id} told twice")
        self.told.add(eval_id)
        events: list[dict] = []
        if not self.ordered:
            return self._integrate(eval_id, result)
        self.buffer[eval_id] = result
        while self.integrated in self.buffer:
            k = self.integrated
            events += self._integrate(k, self.buffer.pop(k))
            # ordered: offspring generated exactly at their integration point
            self._refill()
        return events

    @property
    def done(self) -> bool:
        return self.integrated >= self.total

    def snapshot(self) -> dict:
        return {"population": [[list(g.values), f] for g, f in self.population],
                "integrated": self.integrated}

    def champion(self) -> tuple[ToyGenome, float]:
        return max(self.population, key=lambda x: x[1])


def make(experiment: dict, *, seed: int, budget: int, mode: str = "ordered", window: int = 4):
    pop = int(experiment.get("evolution", {}).get("pop_size", 8))
    return ToyEvolver(seed, budget, pop=pop, window=window or 4,
                      ordered=(mode == "ordered")), ToyResult
