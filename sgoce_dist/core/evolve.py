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

This module is the EA's public entry point and the sequential driver :func:`evolve`; the
parts are :mod:`.eatypes` (config, task, result), :mod:`.seeding` (the streams),
:mod:`.evolver` (:class:`Evolver`), :mod:`.checkpoint` (its snapshot and restore) and
:mod:`.islands` (rings, migration).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from .eatypes import EAConfig, EvalResult, EvalTask, EvolverError
from .evolver import Evolver
from .operators import GenomeSpec
from .seeding import EMIGRATION as EMIGRATION
from .seeding import EVAL_SEED as EVAL_SEED
from .seeding import GENERATION as GENERATION
from .seeding import IMMIGRATION as IMMIGRATION
from .seeding import INTEGRATION as INTEGRATION
from .seeding import MIGRATION as MIGRATION
from .seeding import eval_seed, event_rng
from .tree import Genome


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
           progress: Callable[[dict], None] | None = None,
           record: Callable[[str, dict], None] | None = None) -> EvolutionResult:
    """Run the EA in-process: ask, evaluate, tell, one at a time.

    With the default ``window = 1`` this is the paper's sequential algorithm and makes
    exactly the decisions of a distributed ordered run with ``W = 1`` (any ``W`` in
    ordered mode gives that ``W``'s run). ``progress`` gets each history record.
    ``record(topic, message)`` gets the run-log records a coordinator would write for the
    same run (``/request`` at each ask, ``/result`` and the Evolver's ``/event`` at each
    tell; plain dicts, so the core stays free of any log format).
    """
    cfg = config if config is not None else EAConfig()
    ev = Evolver(cfg, spec, seed, budget)
    history: list[dict] = []
    every = cfg.pop_size

    def snapshot_history() -> None:
        rec = {"events": ev.offspring_integrated, "evaluations": ev.integrated, **ev.stats()}
        history.append(rec)
        if progress is not None:
            progress(rec)

    last = -1
    while not ev.done:
        task = ev.ask()
        if task is None:  # cannot happen sequentially; guard against a logic error
            raise RuntimeError("evolver stalled with no task to ask")
        if record is not None:
            record("/request", {"eval_id": task.eval_id, "attempt": 0, "island": task.island,
                                "seed": task.seed, "worker": "", "new": True,
                                "genome": task.genome.to_wire()})
        result = evaluate(task)
        events = ev.tell(task.eval_id, result)
        if record is not None:
            record("/result", {"eval_id": task.eval_id, "attempt": 1, "worker": "in-process",
                               "fitness": float(result.fitness), "terms": dict(result.terms),
                               "failed": bool(result.failed), "reason": str(result.reason),
                               "island": task.island})
            if events:
                record("/event", {"events": events})
        n_off = ev.offspring_integrated
        if ev.integrated >= ev.n_initial and n_off != last and n_off % every == 0:
            snapshot_history()
            last = n_off
    if not history or history[-1]["events"] != ev.offspring_integrated:
        snapshot_history()
    g, f = ev.champion()
    return EvolutionResult(g, f, history, ev.integrated, ev.state_digest())


__all__ = ["EAConfig", "EvalResult", "EvalTask", "EvolutionResult", "Evolver",
           "EvolverError", "event_rng", "eval_seed", "evolve"]
