"""The island rings of an :class:`~sgoce_dist.core.evolver.Evolver` (docs/ea.md).

Ring creation, migration (ring to ring, and to/from other coordinators' islands) and
whole-population statistics and digest. Migration functions return the integration
events (msgpack-ready dicts) for the log; their draws come from the streams of
:mod:`.seeding` (purposes 2, 4, 5). Draw order per migrant: a uniform position on the
ring, then the tournament (``select`` / ``anti_select``) around it.
"""

from __future__ import annotations

import hashlib
import math
import struct
from collections.abc import Callable, Iterable, Mapping

import numpy as np

from .operators import GenomeSpec
from .population import Neighbourhood, Ring
from .seeding import EMIGRATION, IMMIGRATION, MIGRATION, event_rng
from .tree import Genome, TreeError


def make_rings(n_islands: int, size: int, radius: float, prior_evals: float = 0.0
               ) -> list[Ring]:
    """``n_islands`` empty rings of ``size`` individuals sharing one neighbourhood law
    (``prior_evals``: :class:`Ring`'s)."""
    hood = Neighbourhood(size, radius)
    rings: list[Ring] = []
    for _ in range(n_islands):
        r = Ring(size, radius, prior_evals)
        r.hood = hood
        rings.append(r)
    return rings


def migrate(rings: list[Ring], island: int, n: int, seed: int, k: int) -> list[dict]:
    """``n`` selected individuals of ``island`` replace anti-selected ones of the next.

    Triggered by event ``k`` (stream ``[seed, island, k, 2]``); all ``n`` migrants are
    selected first, then placed.
    """
    dst_isl = (island + 1) % len(rings)
    src, dst = rings[island], rings[dst_isl]
    rng = event_rng(seed, island, k, MIGRATION)
    chosen = []
    for _ in range(n):
        s = src.select(int(rng.integers(src.size)), rng)
        chosen.append((s, src.genomes[s], src.fitness[s], src.evaluations[s]))
    events = []
    for s, g, f, n_evals in chosen:
        t = dst.anti_select(int(rng.integers(dst.size)), rng)
        old = dst.fitness[t]
        dst.replace(t, g, f, n_evals)  # type: ignore[arg-type]
        events.append({"type": "migrate", "eval_id": k, "source": "local",
                       "island_from": island, "island_to": dst_isl, "slot_from": s,
                       "slot_to": t, "fitness": f, "replaced_fitness": old})
    return events


def select_emigrants(ring: Ring, island: int, n: int, seed: int, c: int) -> list[dict]:
    """``n`` selected individuals of ``ring`` (stream ``[seed, island, c, 4]``) as
    ``{"genome": wire, "fitness", "island", "slot"}`` dicts; the ring is unchanged."""
    rng = event_rng(seed, island, c, EMIGRATION)
    out = []
    for _ in range(n):
        s = ring.select(int(rng.integers(ring.size)), rng)
        out.append({"genome": ring.genomes[s].to_wire(),  # type: ignore[union-attr]
                    "fitness": ring.fitness[s], "island": island, "slot": s})
    return out


def insert_immigrants(ring: Ring, island: int, spec: GenomeSpec, migrants: Iterable[Mapping],
                      seed: int, c: int, accepted: Callable[[Genome, float], None]
                      ) -> list[dict]:
    """Each valid migrant replaces an anti-selected individual (stream ``[seed, island, c, 5]``).

    A migrant whose genome is malformed or does not match ``spec``, or whose fitness is
    NaN or ``+inf``, gives a ``migrant_rejected`` event and draws nothing. ``accepted``
    is called with each inserted genome and fitness.
    """
    rng = event_rng(seed, island, c, IMMIGRATION)
    events: list[dict] = []
    for m in migrants:
        try:
            g = m["genome"]
            genome = g if isinstance(g, Genome) else Genome.from_wire(g)
            spec.validate(genome)
            f = float(m["fitness"])
            if math.isnan(f) or f == math.inf:
                raise ValueError(f"bad fitness {f}")
        except (KeyError, TypeError, ValueError, TreeError) as exc:
            events.append({"type": "migrant_rejected", "island_to": island,
                           "reason": str(exc)})
            continue
        t = ring.anti_select(int(rng.integers(ring.size)), rng)
        old = ring.fitness[t]
        ring.replace(t, genome, f)
        accepted(genome, f)
        events.append({"type": "migrate", "source": "external",
                       "island_from": m.get("island"), "island_to": island,
                       "slot_to": t, "fitness": f, "replaced_fitness": old})
    return events


def stats(rings: list[Ring]) -> dict:
    """Best and median fitness over all rings' current populations."""
    f = np.concatenate([np.asarray(r.fitness, dtype=float) for r in rings])
    return {"best": float(f.max()), "median": float(np.median(f))}


def digest(rings: list[Ring]) -> str:
    """Hex sha256 of every ring's genomes (content hashes) and fitness bits."""
    h = hashlib.sha256()
    for r in rings:
        for g, f in zip(r.genomes, r.fitness, strict=True):
            h.update((g.content_hash() if g is not None else "-").encode())
            h.update(struct.pack("<d", f))
    return h.hexdigest()


__all__ = ["digest", "insert_immigrants", "make_rings", "migrate", "select_emigrants", "stats"]
