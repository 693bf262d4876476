"""The steady-state SGOCE evolutionary algorithm behind an ask/tell seam (docs/ea.md).

:class:`Evolver` owns ``n_islands`` rings of ``pop_size`` genomes. Evaluation ids are
global and dense: ids ``0 .. N·I − 1`` are the initial populations (island ``i`` holds
ids ``i·N .. (i+1)·N − 1``, slot = id − i·N), all askable at once; ids from ``N·I`` on
are offspring events, assigned to islands round-robin (offspring ``o = id − N·I`` goes
to island ``o mod I``). ``budget`` counts offspring events only; the evaluations used
are ``N·I + budget``.

Ordered mode (default): ``tell`` buffers results and integrates them strictly in id
order. Offspring ``k`` is generated right after result ``k − W`` is integrated (and
never before the whole initial population is integrated), i.e. from the population
state after integrating exactly ``0 .. max(k − W, N·I − 1)``. All randomness of event
``k`` on island ``i`` comes from ``Generator(PCG64(SeedSequence([seed, i, k, purpose])))``
with purpose 0 = generation (initial genome, or position/parents/variation),
1 = integration (anti-selection), 2 = migration triggered by event ``k``,
3 = the evaluation seed, 4/5 = external emigration/immigration (``k`` = call counter).
Hence the run is a pure function of (config, seed, W) whatever the arrival order.

Unordered mode (``EAConfig.ordered = False``): results are integrated as they arrive and
offspring are generated when asked, from the population of that moment; the random
streams are the same, but the decisions depend on timing, so a run is **not**
reproducible across timings (only a replay of the exact ask/tell interleaving is).
"""

from __future__ import annotations

import hashlib
import math
import struct
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict, dataclass, field, fields

import numpy as np
from numpy.random import PCG64, Generator, SeedSequence

from .operators import GenomeSpec
from .population import Neighbourhood, Ring
from .tree import Genome, TreeError

GENERATION, INTEGRATION, MIGRATION, EVAL_SEED, EMIGRATION, IMMIGRATION = range(6)
"""Purposes of the per-event random streams."""


def event_rng(seed: int, island: int, k: int, purpose: int) -> Generator:
    """``Generator(PCG64(SeedSequence([seed, island, k, purpose])))``."""
    return Generator(PCG64(SeedSequence([seed, island, k, purpose])))


def eval_seed(seed: int, island: int, eval_id: int) -> int:
    """The simulation seed of an evaluation: 63 bits of ``[seed, island, id, 3]``."""
    lo, hi = SeedSequence([seed, island, eval_id, EVAL_SEED]).generate_state(2, np.uint32)
    return ((int(hi) << 32) | int(lo)) >> 1


class EvolverError(ValueError):
    """Misuse of the ask/tell seam (unknown or duplicate eval id, bad migrant...)."""


# ------------------------------------------------------------------------------ config
@dataclass(frozen=True)
class EAConfig:
    """Parameters of the EA; defaults are the paper's (§3.3) or ours (docs/ea.md).

    Attributes:
        pop_size: ``N`` individuals per island (ring).
        radius: ``R`` of the neighbourhood law ``p_s = max(R − d, 0)/R²``.
        p_crossover: probability of crossover ``p_c``.
        p_mutation: probability of subtree mutation ``p_m``.
        binom_n, binom_p: the Binomial(n, p) number of parameters to perturb.
        param_sigma: Gaussian σ of a parameter perturbation as a fraction of its range.
        n_islands: number of rings owned by this Evolver.
        migration_interval: ``M`` offspring events integrated on an island between two
            of its emigrations to the next island (0 = never).
        n_migrants: ``k`` migrants per migration.
        window: ``W`` (ordered mode): offspring ``k`` needs results ``0..k−W`` integrated.
        ordered: ordered (reproducible) or unordered integration.
    """

    pop_size: int = 200
    radius: float = 4
    p_crossover: float = 0.6
    p_mutation: float = 0.2
    binom_n: int = 6
    binom_p: float = 0.5
    param_sigma: float = 0.1
    n_islands: int = 1
    migration_interval: int = 1000
    n_migrants: int = 2
    window: int = 1
    ordered: bool = True

    def __post_init__(self) -> None:
        def err(name: str, want: str) -> None:
            raise ValueError(f"EAConfig.{name} must be {want}, got {getattr(self, name)!r}")

        def is_int(v: object) -> bool:
            return isinstance(v, (int, np.integer)) and not isinstance(v, bool)

        for name, lo in (("pop_size", 2), ("binom_n", 0), ("n_islands", 1),
                         ("migration_interval", 0), ("n_migrants", 0), ("window", 1)):
            v = getattr(self, name)
            if not is_int(v) or v < lo:
                err(name, f"an integer >= {lo}")
        for name in ("p_crossover", "p_mutation", "binom_p"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
                err(name, "a number in [0, 1]")
        r = self.radius
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not (
                math.isfinite(r) and r > 0):
            err("radius", "a finite number > 0")
        s = self.param_sigma
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not (
                math.isfinite(s) and s >= 0):
            err("param_sigma", "a finite number >= 0")
        if not isinstance(self.ordered, bool):
            err("ordered", "a bool")
        if self.n_migrants > self.pop_size:
            err("n_migrants", f"<= pop_size ({self.pop_size})")

    @classmethod
    def from_dict(cls, d: Mapping[str, object]) -> EAConfig:
        """Build from a mapping (e.g. a TOML table); unknown keys are an error."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown EAConfig keys {unknown}; known: {sorted(known)}")
        return cls(**d)  # type: ignore[arg-type]

    def to_dict(self) -> dict:
        """Plain dict (msgpack/TOML-ready); ``from_dict`` inverts it."""
        return asdict(self)


# ------------------------------------------------------------------------- task/result
@dataclass(frozen=True)
class EvalTask:
    """An evaluation request (docs/interfaces.md)."""

    eval_id: int          # global, dense, starts at 0 (initial population first)
    island: int
    genome: Genome
    seed: int             # derived from (run seed, eval_id); seeds the simulation noise


@dataclass(frozen=True)
class EvalResult:
    """An evaluation outcome. ``fitness`` is maximised; ``−inf`` = failed evaluation."""

    fitness: float                      # total; -inf for a failed evaluation
    terms: Mapping[str, float] = field(default_factory=dict)  # named fitness terms
    failed: bool = False
    reason: str = ""

    @classmethod
    def failure(cls, reason: str) -> EvalResult:
        """A failed evaluation (fitness ``−inf``)."""
        return cls(-math.inf, {}, True, reason)

    @property
    def effective_fitness(self) -> float:
        """The fitness the population uses: ``−inf`` if failed, NaN or ``+inf``."""
        f = float(self.fitness)
        if self.failed or math.isnan(f) or f == math.inf:
            return -math.inf
        return f

    def to_dict(self) -> dict:
        """Msgpack-ready form."""
        return {"fitness": float(self.fitness), "terms": dict(self.terms),
                "failed": self.failed, "reason": self.reason}

    @classmethod
    def from_dict(cls, d: Mapping) -> EvalResult:
        """Inverse of :meth:`to_dict`."""
        return cls(float(d["fitness"]), dict(d.get("terms", {})), bool(d.get("failed", False)),
                   str(d.get("reason", "")))


@dataclass
class _Pending:
    island: int
    position: int            # P (-1 for an initial individual)
    genome: Genome
    variation: str           # operators applied ("init" for the initial population)
    parents: tuple[int, int]  # slots of parents A and B (-1 for initial)


# ----------------------------------------------------------------------------- evolver
class Evolver:
    """Ask/tell steady-state ring EA with islands (module docstring).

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
        self.total = self.n_initial + self.budget
        hood = Neighbourhood(n, config.radius)
        self.rings: list[Ring] = []
        for _ in range(n_isl):
            r = Ring(n, config.radius)
            r.hood = hood
            self.rings.append(r)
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
        self._champion: tuple[Genome, float, int] | None = None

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
        genome = self.spec.random_genome(event_rng(self.seed, isl, k, GENERATION))
        self._pending[k] = _Pending(isl, -1, genome, "init", (-1, -1))
        return EvalTask(k, isl, genome, eval_seed(self.seed, isl, k))

    def _offspring_task(self, k: int) -> EvalTask:
        cfg = self.config
        isl = (k - self.n_initial) % cfg.n_islands
        ring = self.rings[isl]
        rng = event_rng(self.seed, isl, k, GENERATION)
        pos = int(rng.integers(cfg.pop_size))
        a = ring.select(pos, rng)
        b = ring.select(pos, rng)
        genome, var = self.spec.vary_info(ring.genomes[a], ring.genomes[b], rng,  # type: ignore[arg-type]
                                          cfg)
        self._pending[k] = _Pending(isl, pos, genome, var.code(), (a, b))
        return EvalTask(k, isl, genome, eval_seed(self.seed, isl, k))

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
        if f == -math.inf:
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
            self._migrate(isl, k, events)

    def _note_champion(self, genome: Genome, f: float, k: int) -> None:
        if self._champion is None or f > self._champion[1]:
            self._champion = (genome, f, k)

    # ------------------------------------------------------------------- migration
    def _migrate(self, isl: int, k: int, events: list[dict]) -> None:
        cfg = self.config
        dst_isl = (isl + 1) % cfg.n_islands
        src, dst = self.rings[isl], self.rings[dst_isl]
        rng = event_rng(self.seed, isl, k, MIGRATION)
        chosen = []
        for _ in range(cfg.n_migrants):
            s = src.select(int(rng.integers(cfg.pop_size)), rng)
            chosen.append((s, src.genomes[s], src.fitness[s]))
        for s, g, f in chosen:
            t = dst.anti_select(int(rng.integers(cfg.pop_size)), rng)
            old = dst.fitness[t]
            dst.replace(t, g, f)  # type: ignore[arg-type]
            events.append({"type": "migrate", "eval_id": k, "source": "local",
                           "island_from": isl, "island_to": dst_isl, "slot_from": s,
                           "slot_to": t, "fitness": f, "replaced_fitness": old})

    def emigrants(self, island: int, k: int | None = None) -> list[dict]:
        """``k`` (default ``n_migrants``) tournament-selected migrants of ``island``.

        For exchange with islands of other coordinators. Each call uses the stream
        ``[seed, island, c, 4]`` with ``c`` this island's emigration call counter.
        Returns msgpack-ready ``{"genome": wire, "fitness": f, "island": i, "slot": s}``.
        """
        self._check_island(island)
        ring = self.rings[island]
        if self._init_integrated < self.n_initial:
            raise EvolverError("no emigrants before the initial population is integrated")
        n = self.config.n_migrants if k is None else int(k)
        rng = event_rng(self.seed, island, self._emigrations[island], EMIGRATION)
        self._emigrations[island] += 1
        out = []
        for _ in range(n):
            s = ring.select(int(rng.integers(self.config.pop_size)), rng)
            out.append({"genome": ring.genomes[s].to_wire(),  # type: ignore[union-attr]
                        "fitness": ring.fitness[s], "island": island, "slot": s})
        return out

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
        ring = self.rings[island]
        rng = event_rng(self.seed, island, self._immigrations[island], IMMIGRATION)
        self._immigrations[island] += 1
        events: list[dict] = []
        for m in migrants:
            try:
                g = m["genome"]
                genome = g if isinstance(g, Genome) else Genome.from_wire(g)
                self.spec.validate(genome)
                f = float(m["fitness"])
                if math.isnan(f) or f == math.inf:
                    raise ValueError(f"bad fitness {f}")
            except (KeyError, TypeError, ValueError, TreeError) as exc:
                events.append({"type": "migrant_rejected", "island_to": island,
                               "reason": str(exc)})
                continue
            t = ring.anti_select(int(rng.integers(self.config.pop_size)), rng)
            old = ring.fitness[t]
            ring.replace(t, genome, f)
            self._note_champion(genome, f, -1)
            events.append({"type": "migrate", "source": "external",
                           "island_from": m.get("island"), "island_to": island,
                           "slot_to": t, "fitness": f, "replaced_fitness": old})
        return events

    def _check_island(self, island: int) -> None:
        if not 0 <= island < self.config.n_islands:
            raise EvolverError(f"island {island} out of range 0..{self.config.n_islands - 1}")

    # ------------------------------------------------------------------ inspection
    def champion(self) -> tuple[Genome, float]:
        """Best genome integrated so far (earliest on ties) and its fitness."""
        if self._champion is None:
            raise EvolverError("no result integrated yet: no champion")
        return self._champion[0], self._champion[1]

    def stats(self) -> dict:
        """Best and median fitness over all islands' current populations."""
        f = np.concatenate([np.asarray(r.fitness, dtype=float) for r in self.rings])
        return {"best": float(f.max()), "median": float(np.median(f))}

    def state_digest(self) -> str:
        """Hex sha256 of every island's genomes (content hashes) and fitness bits."""
        h = hashlib.sha256()
        for r in self.rings:
            for g, f in zip(r.genomes, r.fitness, strict=True):
                h.update((g.content_hash() if g is not None else "-").encode())
                h.update(struct.pack("<d", f))
        return h.hexdigest()

    def snapshot(self) -> dict:
        """Msgpack-ready population state (genomes in wire form) for logs/monitoring."""
        champ = None
        if self._champion is not None:
            g, f, k = self._champion
            champ = {"genome": g.to_wire(), "fitness": f, "eval_id": k}
        return {
            "format": "sgoce-ea-snapshot/1", "seed": self.seed, "budget": self.budget,
            "config": self.config.to_dict(), "integrated": self.integrated,
            "generated": self._next_gen_or_init(),
            "islands": [{"genomes": [None if g is None else g.to_wire() for g in r.genomes],
                         "fitness": list(r.fitness),
                         "offspring_integrated": self._offspring_done[i]}
                        for i, r in enumerate(self.rings)],
            "champion": champ, "digest": self.state_digest(),
        }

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


# ------------------------------------------------------------------------------ driver
@dataclass(frozen=True)
class EvolutionResult:
    """Outcome of :func:`evolve`.

    Attributes:
        genome, fitness: the champion (best integrated genome).
        history: ``{"events", "evaluations", "best", "median"}`` after the initial
            population and every ``pop_size`` offspring events (and at the end).
        evaluations: evaluations used, ``N·I + budget``.
        digest: :meth:`Evolver.state_digest` of the final populations.
    """

    genome: Genome
    fitness: float
    history: list[dict]
    evaluations: int
    digest: str


def evolve(spec: GenomeSpec, evaluate: Callable[[EvalTask], EvalResult], budget: int,
           seed: int, config: EAConfig | None = None,
           progress: Callable[[dict], None] | None = None) -> EvolutionResult:
    """Run the EA in-process: ask, evaluate, tell, one at a time.

    With the default ``window = 1`` this is the paper's sequential algorithm and makes
    exactly the decisions of a distributed ordered run with ``W = 1`` (any ``W`` in
    ordered mode gives that ``W``'s run). ``progress`` gets each history record.
    """
    cfg = config if config is not None else EAConfig()
    ev = Evolver(cfg, spec, seed, budget)
    history: list[dict] = []
    every = cfg.pop_size

    def record() -> None:
        rec = {"events": ev.offspring_integrated, "evaluations": ev.integrated, **ev.stats()}
        history.append(rec)
        if progress is not None:
            progress(rec)

    last = -1
    while not ev.done:
        task = ev.ask()
        if task is None:  # cannot happen sequentially; guard against a logic error
            raise RuntimeError("evolver stalled with no task to ask")
        ev.tell(task.eval_id, evaluate(task))
        n_off = ev.offspring_integrated
        if ev.integrated >= ev.n_initial and n_off != last and n_off % every == 0:
            record()
            last = n_off
    if not history or history[-1]["events"] != ev.offspring_integrated:
        record()
    g, f = ev.champion()
    return EvolutionResult(g, f, history, ev.integrated, ev.state_digest())


__all__ = ["EAConfig", "EvalResult", "EvalTask", "EvolutionResult", "Evolver",
           "EvolverError", "event_rng", "eval_seed", "evolve"]
