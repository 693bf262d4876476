"""An :class:`~.evolver.Evolver`'s whole state as a msgpack-ready snapshot, and back.

:func:`snapshot` is what the run log's ``/snapshot`` records hold; :func:`restore` puts
it into a fresh Evolver of the same run, which then continues with the same asks, events
and digest as a run never stopped (docs/ea.md, Resume). The two reach into the Evolver's
private state: they are its methods ``snapshot``/``restore``, kept here for size.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

from .eatypes import EAConfig, EvalResult, EvalTask, EvolverError
from .seeding import eval_seed
from .tree import Genome

if TYPE_CHECKING:
    from .evolver import Evolver

SNAPSHOT_FORMAT = "sgoce-ea-snapshot/2"
"""Version 2 adds what :meth:`Evolver.restore` needs (pending offspring, ordered buffer,
counters) to version 1's populations and champion. Each island's ``evaluations`` and the
champion's (re-evaluation) are optional: a snapshot without them holds one evaluation per
filled slot."""


def continues_to(state: Mapping, budget: int) -> bool:
    """Whether a snapshot is the state a run of ``budget`` offspring events would have had
    at that point: a snapshot of the same budget, or of a smaller one taken before the
    run had generated its last offspring (so a finished run can be extended exactly)."""
    old = int(state["budget"])
    if old == budget:
        return True
    cfg = EAConfig.from_dict(dict(state["config"]))
    return old < budget and int(state["next_gen"]) < cfg.pop_size * cfg.n_islands + old


def snapshot(self: Evolver, genome_form: Callable[[Genome], Any] | None = None) -> dict:
    """The complete state, msgpack-ready (genomes in wire form): the populations and
    champion for logs and monitoring, and everything :func:`restore` needs to continue
    the run exactly (the same asks, events and digest as a run never stopped).
    ``genome_form``: what stands for each genome instead of its wire form (a log's
    reference to a genome it holds)."""
    form = Genome.to_wire if genome_form is None else genome_form

    def gw(g: Genome | None) -> Any:
        return None if g is None else form(g)

    champ = None
    if self._champion is not None:
        g, f, k, n = self._champion
        champ = {"genome": form(g), "fitness": f, "eval_id": k, "evaluations": n}
    return {
        "format": SNAPSHOT_FORMAT, "seed": self.seed, "budget": self.budget,
        "config": self.config.to_dict(), "integrated": self.integrated,
        "generated": self._next_gen_or_init(),
        "islands": [{"genomes": [gw(g) for g in r.genomes],
                     "fitness": list(r.fitness),
                     "evaluations": list(r.evaluations),
                     "offspring_integrated": self._offspring_done[i]}
                    for i, r in enumerate(self.rings)],
        "champion": champ, "digest": self.state_digest(),
        "next_init": self._next_init, "next_gen": self._next_gen,
        "init_integrated": self._init_integrated,
        "pending": [[k, p.island, p.position, gw(p.genome), p.variation,
                     list(p.parents)] for k, p in self._pending.items()],
        "ready": [t.eval_id for t in self._ready],
        "in_flight": sorted(self._in_flight),
        "buffer": [[k, r.fitness, dict(r.terms), r.failed, r.reason]
                   for k, r in self._buffer.items()],
        "emigrations": list(self._emigrations),
        "immigrations": list(self._immigrations),
    }


def restore(self: Evolver, state: Mapping) -> None:
    """Take the state a :func:`snapshot` describes, on a fresh Evolver of the same run
    (EvolverError if this one has started, or the snapshot is of another run: another
    format, seed or EA configuration, a budget it does not :func:`continue to
    <continues_to>`, or a digest that does not match its populations; the Evolver is
    then unchanged)."""
    if self.integrated or self._next_init or self._pending:
        raise EvolverError("restore needs a fresh Evolver (nothing asked yet)")
    if state.get("format") != SNAPSHOT_FORMAT:
        raise EvolverError(f"not a restorable Evolver snapshot: format "
                           f"{state.get('format')!r} (expected {SNAPSHOT_FORMAT})")
    if state["seed"] != self.seed \
            or EAConfig.from_dict(dict(state["config"])) != self.config:
        raise EvolverError("the snapshot is of another run (seed or EA config)")
    if not continues_to(state, self.budget):
        raise EvolverError(f"the snapshot is of another run: budget {state['budget']}"
                           f"{' at its end' if state['budget'] < self.budget else ''}, "
                           f"not {self.budget}")
    from .evolver import _Pending

    ev = type(self)(self.config, self.spec, self.seed, self.budget)
    g = Genome.from_wire
    ev.integrated = int(state["integrated"])
    ev._next_init, ev._next_gen = int(state["next_init"]), int(state["next_gen"])
    ev._init_integrated = int(state["init_integrated"])
    for ring, r in zip(ev.rings, state["islands"], strict=True):
        ring.genomes = [None if w is None else g(w) for w in r["genomes"]]
        ring.fitness = [float(f) for f in r["fitness"]]
        ring.evaluations = [int(n) for n in r.get("evaluations") or
                            [0 if w is None else 1 for w in r["genomes"]]]
    for k, isl, pos, w, var, parents in state["pending"]:
        ev._pending[int(k)] = _Pending(int(isl), int(pos), g(w), str(var),
                                       (int(parents[0]), int(parents[1])))

    def task(k: int) -> EvalTask:
        p = ev._pending[k]
        return EvalTask(k, p.island, p.genome, eval_seed(ev.seed, p.island, k))

    ev._ready = deque(task(int(k)) for k in state["ready"])
    ev._in_flight = {int(k): task(int(k)) for k in state["in_flight"]}
    ev._buffer = {int(k): EvalResult(float(f), dict(t), bool(fl), str(why))
                  for k, f, t, fl, why in state["buffer"]}
    ev._offspring_done = [int(r["offspring_integrated"]) for r in state["islands"]]
    ev._emigrations = [int(n) for n in state["emigrations"]]
    ev._immigrations = [int(n) for n in state["immigrations"]]
    if state["champion"] is not None:
        c = state["champion"]
        ev._champion = (g(c["genome"]), float(c["fitness"]), int(c["eval_id"]),
                        int(c.get("evaluations", 1)))
    if ev.state_digest() != state["digest"]:
        raise EvolverError("the snapshot's populations do not match its digest")
    self.__dict__.update(ev.__dict__)


__all__ = ["SNAPSHOT_FORMAT", "continues_to", "restore", "snapshot"]
