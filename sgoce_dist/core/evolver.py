"""The ask/tell :class:`Evolver`: steady-state ring EA with islands.

The contract (eval ids, ordered window ``W``, per-event streams, unordered mode) is in
the docstring of :mod:`sgoce_dist.core.evolve` and docs/ea.md.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import checkpoint, islands
from .checkpoint import SNAPSHOT_FORMAT, continues_to
from .eatypes import EAConfig, EvalResult, EvalTask, EvolverError
from .operators import GenomeSpec
from .population import Ring
from .seeding import GENERATION, INTEGRATION, eval_seed, event_rng
from .tree import Genome


@dataclass
class _Pending:
    island: int
    position: int            # P (-1 for an initial individual)
    genome: Genome
    variation: str           # operators applied ("init" for the initial population)
    parents: tuple[int, int]  # slots of parents A and B (-1 for initial)


REEVAL = "reeval"
"""The variation code of an event that re-evaluates an individual instead of breeding."""
CONFIRM = "confirm"
"""The variation code of a re-evaluation that confirms a ring's top individual
(``EAConfig.confirm_top``)."""

# ----------------------------------------------------------------------------- evolver
class Evolver:
    """Ask/tell steady-state ring EA with islands (see :mod:`sgoce_dist.core.evolve`).

    Attributes:
        config, spec, seed, budget: as given.
        integrated: number of results integrated so far (initial + offspring).
        rings: the islands' populations.
    """

    def __init__(self, config: EAConfig, spec: GenomeSpec, seed: int, budget: int) -> None:
        if not isinstance(config, EAConfig):
            raise TypeError(f"config must be an EAConfig, got {type(config).__name__}")
        if not isinstance(spec, GenomeSpec):
            raise TypeError(f"spec must be a GenomeSpec, got {type(spec).__name__}")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        if isinstance(budget, bool) or not isinstance(budget, (int, np.integer)) or budget < 0:
            raise ValueError(f"budget must be a non-negative integer, got {budget!r}")
        self.config = config
        self.spec = spec
        self.seed = int(seed)
        self.budget = int(budget)
        n, n_isl = config.pop_size, config.n_islands
        self.n_initial = n * n_isl
        if len(spec.initial) > self.n_initial:
            raise ValueError(f"{len(spec.initial)} initial genomes for an initial population "
                             f"of {self.n_initial}")
        self.total = self.n_initial + self.budget
        self.rings: list[Ring] = islands.make_rings(n_isl, n, config.radius,
                                                    config.prior_evals)
        self.integrated = 0
        self._next_init = 0                 # next initial id to hand out
        self._next_gen = self.n_initial     # next offspring id to generate
        self._init_integrated = 0
        self._ready: deque[EvalTask] = deque()   # generated offspring not yet asked
        self._pending: dict[int, _Pending] = {}  # generated, not yet integrated
        self._in_flight: dict[int, EvalTask] = {}  # asked, not yet told
        self._buffer: dict[int, EvalResult] = {}  # ordered mode: told, not yet integrated
        self._offspring_done = [0] * n_isl      # offspring events integrated per island
        self._emigrations = [0] * n_isl
        self._immigrations = [0] * n_isl
        self._champion: tuple[Genome, float, int, int] | None = None  # genome, f, id, evals

    # ------------------------------------------------------------------ properties
    @property
    def done(self) -> bool:
        """All ``N·I + budget`` evaluations integrated."""
        return self.integrated >= self.total

    @property
    def offspring_integrated(self) -> int:
        """Offspring events integrated (replaced or discarded)."""
        return sum(self._offspring_done)

    def island_of(self, eval_id: int) -> int:
        """The island an eval id belongs to."""
        if eval_id < self.n_initial:
            return eval_id // self.config.pop_size
        return (eval_id - self.n_initial) % self.config.n_islands

    # ------------------------------------------------------------------ generation
    def _initial_task(self, k: int) -> EvalTask:
        isl = k // self.config.pop_size
        if k < len(self.spec.initial):  # given genomes first (island 0 first)
            genome = self.spec.initial[k]
        else:
            genome = self.spec.random_genome(event_rng(self.seed, isl, k, GENERATION))
        self._pending[k] = _Pending(isl, -1, genome, "init", (-1, -1))
        return EvalTask(k, isl, genome, eval_seed(self.seed, isl, k))

    def _offspring_task(self, k: int) -> EvalTask:
        cfg = self.config
        isl = (k - self.n_initial) % cfg.n_islands
        ring = self.rings[isl]
        if cfg.confirm_top:
            slot = self._unconfirmed(isl)
            if slot is not None:  # no random draw: the ring's state decides
                genome = ring.genomes[slot]
                self._pending[k] = _Pending(isl, slot, genome, CONFIRM, (slot, -1))  # type: ignore[arg-type]
                return EvalTask(k, isl, genome, eval_seed(self.seed, isl, k))  # type: ignore[arg-type]
        rng = event_rng(self.seed, isl, k, GENERATION)
        if cfg.reevaluate and rng.random() < cfg.reevaluate:  # no draw when off
            pos = int(rng.integers(cfg.pop_size))
            slot = ring.select(pos, rng)
            genome = ring.genomes[slot]
            self._pending[k] = _Pending(isl, pos, genome, REEVAL, (slot, -1))  # type: ignore[arg-type]
            return EvalTask(k, isl, genome, eval_seed(self.seed, isl, k))  # type: ignore[arg-type]
        pos = int(rng.integers(cfg.pop_size))
        a = ring.select(pos, rng)
        b = ring.select(pos, rng)
        genome, var = self.spec.vary_info(ring.genomes[a], ring.genomes[b], rng,  # type: ignore[arg-type]
                                          cfg)
        self._pending[k] = _Pending(isl, pos, genome, var.code(), (a, b))
        return EvalTask(k, isl, genome, eval_seed(self.seed, isl, k))

    def _unconfirmed(self, isl: int) -> int | None:
        """The slot a confirmation re-evaluates on island ``isl`` (:meth:`Ring.unconfirmed`),
        passing over genomes whose re-evaluation is in flight; or None."""
        ring = self.rings[isl]
        busy = {p.parents[0] for p in self._pending.values()
                if p.island == isl and p.variation in (REEVAL, CONFIRM)
                and _same(p.genome, ring.genomes[p.parents[0]])}
        return ring.unconfirmed(self.config.confirm_top, self.config.champion_min_evals, busy)

    def _generate_ready(self) -> None:
        """Ordered mode: generate every offspring whose window condition now holds."""
        if self._init_integrated < self.n_initial:
            return
        limit = min(self.total, self.integrated + self.config.window)
        while self._next_gen < limit:
            self._ready.append(self._offspring_task(self._next_gen))
            self._next_gen += 1

    # ------------------------------------------------------------------------- ask
    def ask(self) -> EvalTask | None:
        """The next evaluation to run, or None (window full, barrier, or budget spent)."""
        if self._next_init < self.n_initial:
            task = self._initial_task(self._next_init)
            self._next_init += 1
        elif self.config.ordered:
            if not self._ready:
                return None
            task = self._ready.popleft()
        else:
            if self._init_integrated < self.n_initial or self._next_gen >= self.total:
                return None
            task = self._offspring_task(self._next_gen)
            self._next_gen += 1
        self._in_flight[task.eval_id] = task
        return task

    def outstanding(self) -> list[EvalTask]:
        """Tasks asked but not yet told, by id (re-issue them after a resume)."""
        return [self._in_flight[k] for k in sorted(self._in_flight)]

    # ------------------------------------------------------------------------ tell
    def tell(self, eval_id: int, result: EvalResult) -> list[dict]:
        """Report a result; returns the integration events (msgpack-ready dicts).

        Ordered mode may return ``[]`` (result buffered) or events of several ids.

        Raises:
            EvolverError: unknown/never-generated id, or a result already told.
        """
        if not isinstance(result, EvalResult):
            raise EvolverError(f"eval {eval_id}: result must be an EvalResult, "
                               f"got {type(result).__name__}")
        if eval_id not in self._pending or eval_id in self._buffer:
            state = ("already told" if eval_id in self._buffer or
                     0 <= eval_id < self._next_gen_or_init() else "never generated")
            raise EvolverError(f"eval {eval_id}: cannot tell a result ({state})")
        self._in_flight.pop(eval_id, None)
        events: list[dict] = []
        if not self.config.ordered:
            self._integrate(eval_id, result, events)
            return events
        if eval_id != self.integrated:
            self._buffer[eval_id] = result
            return events
        self._integrate(eval_id, result, events)
        self._generate_ready()
        buf = self._buffer
        while self.integrated in buf:
            self._integrate(self.integrated, buf.pop(self.integrated), events)
            self._generate_ready()
        return events

    def _next_gen_or_init(self) -> int:
        return self._next_gen if self._next_init >= self.n_initial else self._next_init

    def _integrate(self, k: int, result: EvalResult, events: list[dict]) -> None:
        p = self._pending.pop(k)
        f = result.effective_fitness
        isl = p.island
        ring = self.rings[isl]
        self.integrated += 1
        if p.position < 0:  # initial individual: fills its slot whatever its fitness
            slot = k - isl * self.config.pop_size
            ring.replace(slot, p.genome, f)
            self._init_integrated += 1
            self._note_champion(p.genome, f, k)
            events.append({"type": "init", "eval_id": k, "island": isl, "slot": slot,
                           "fitness": f, "failed": f == -math.inf})
            return
        if p.variation in (REEVAL, CONFIRM):
            self._reevaluated(k, p, f, events)
        elif f == -math.inf:
            events.append({"type": "discard", "eval_id": k, "island": isl,
                           "position": p.position, "variation": p.variation,
                           "reason": result.reason or "non-finite fitness"})
        else:
            rng = event_rng(self.seed, isl, k, INTEGRATION)
            slot = ring.anti_select(p.position, rng)
            old = ring.fitness[slot]
            ring.replace(slot, p.genome, f)
            self._note_champion(p.genome, f, k)
            events.append({"type": "replace", "eval_id": k, "island": isl,
                           "position": p.position, "parents": list(p.parents),
                           "variation": p.variation, "slot": slot, "fitness": f,
                           "replaced_fitness": old})
        self._offspring_done[isl] += 1
        m = self.config.migration_interval
        if m and self.config.n_islands > 1 and self._offspring_done[isl] % m == 0:
            events.extend(islands.migrate(self.rings, isl, self.config.n_migrants, self.seed,
                                          k))

    def _reevaluated(self, k: int, p: _Pending, f: float, events: list[dict]) -> None:
        """Fold a re-evaluation into its individual, unless the slot no longer holds that
        genome (replaced between the ask and the integration: the window ``W``)."""
        slot, ring = p.parents[0], self.rings[p.island]
        held = ring.genomes[slot]
        e = {"type": "reeval", "eval_id": k, "island": p.island, "position": p.position,
             "slot": slot, "sample": f}
        if p.variation == CONFIRM:
            e["confirm"] = True
        if not _same(p.genome, held):
            e.update(stale=True)
        else:
            ring.add_evaluation(slot, f)
            e.update(stale=False, fitness=ring.fitness[slot],
                     evaluations=ring.evaluations[slot])
            self._note_champion(p.genome, ring.fitness[slot], k, ring.evaluations[slot])
        events.append(e)

    def _note_champion(self, genome: Genome, f: float, k: int, n: int = 1) -> None:
        need = self.config.champion_evaluations
        if self._champion is None or champion_key(f, n, need) > champion_key(
                self._champion[1], self._champion[3], need):
            self._champion = (genome, f, k, n)

    # ------------------------------------------------------------------- migration
    def emigrants(self, island: int, k: int | None = None) -> list[dict]:
        """``k`` (default ``n_migrants``) tournament-selected migrants of ``island``.

        For exchange with islands of other coordinators. Each call uses the stream
        ``[seed, island, c, 4]`` with ``c`` this island's emigration call counter.
        Returns msgpack-ready ``{"genome": wire, "fitness": f, "island": i, "slot": s}``.
        """
        self._check_island(island)
        if self._init_integrated < self.n_initial:
            raise EvolverError("no emigrants before the initial population is integrated")
        n = self.config.n_migrants if k is None else int(k)
        c = self._emigrations[island]
        self._emigrations[island] += 1
        return islands.select_emigrants(self.rings[island], island, n, self.seed, c)

    def immigrate(self, island: int, migrants: Iterable[Mapping]) -> list[dict]:
        """Insert migrants from outside: each replaces an anti-selected individual.

        ``migrants`` are :meth:`emigrants` dicts (``genome`` in wire form or a Genome,
        ``fitness``). A migrant whose genome is malformed or does not match the spec
        gives a ``migrant_rejected`` event and changes nothing. Stream:
        ``[seed, island, c, 5]`` with ``c`` this island's immigration call counter.
        """
        self._check_island(island)
        if self._init_integrated < self.n_initial:
            raise EvolverError("cannot immigrate before the initial population is integrated")
        c = self._immigrations[island]
        self._immigrations[island] += 1
        return islands.insert_immigrants(self.rings[island], island, self.spec, migrants,
                                         self.seed, c, lambda g, f: self._note_champion(g, f, -1))

    def _check_island(self, island: int) -> None:
        if not 0 <= island < self.config.n_islands:
            raise EvolverError(f"island {island} out of range 0..{self.config.n_islands - 1}")

    # ------------------------------------------------------------------ inspection
    def champion(self) -> tuple[Genome, float]:
        """Best genome integrated so far (earliest on ties) and its fitness."""
        if self._champion is None:
            raise EvolverError("no result integrated yet: no champion")
        return self._champion[0], self._champion[1]

    def champion_evaluations(self) -> int:
        """How many evaluations the champion's fitness is the mean of (0: none yet)."""
        return 0 if self._champion is None else self._champion[3]

    def stats(self) -> dict:
        """Best and median fitness over all islands' current populations."""
        return islands.stats(self.rings)

    def state_digest(self) -> str:
        """Hex sha256 of every island's genomes (content hashes) and fitness bits."""
        return islands.digest(self.rings)

    # ------------------------------------------------------------------ snapshot
    def snapshot(self, genome_form: Callable[[Genome], Any] | None = None) -> dict:
        """The complete state, msgpack-ready (:func:`.checkpoint.snapshot`)."""
        return checkpoint.snapshot(self, genome_form)

    def restore(self, state: Mapping) -> None:
        """Take the state a :meth:`snapshot` describes (:func:`.checkpoint.restore`)."""
        checkpoint.restore(self, state)

    # ---------------------------------------------------------------------- replay
    @classmethod
    def replay(cls, config: EAConfig, spec: GenomeSpec, seed: int, budget: int,
               results: Iterable[tuple[int, EvalResult]]) -> Evolver:
        """Re-create a run and feed it logged ``(eval_id, result)`` pairs.

        The log may be in arrival order and may lack results (a crash tail): tasks are
        regenerated by ``ask`` and told when their result is known; the rest stay in
        flight (see :meth:`outstanding`) for the caller to re-issue. The first result of
        an id wins. In ordered mode this gives exactly the state of the original run
        after the same results; in unordered mode only if the original ask/tell
        interleaving was itself sequential (see module docstring).
        """
        ev = cls(config, spec, seed, budget)
        known: dict[int, EvalResult] = {}
        for k, r in results:
            known.setdefault(int(k), r)
        progressed = True
        while progressed:
            progressed = False
            task = ev.ask()
            while task is not None:
                r = known.pop(task.eval_id, None)
                if r is not None:
                    ev.tell(task.eval_id, r)
                    progressed = True
                task = ev.ask()
        return ev


def _same(a: Genome | None, b: Genome | None) -> bool:
    """The same genome (identity, or equal content after a restore)."""
    return a is b or a == b


def champion_key(fitness: float, evaluations: int, needed: int) -> tuple[bool, float]:
    """What champions are ranked by: an individual evaluated at least ``needed`` times
    (:attr:`EAConfig.champion_evaluations`) with a finite mean outranks every other; then
    the fitness (earlier on ties: a later one must rank strictly higher)."""
    return (evaluations >= needed and fitness > -math.inf, fitness)


__all__ = ["CONFIRM", "REEVAL", "SNAPSHOT_FORMAT", "Evolver", "champion_key", "continues_to"]
