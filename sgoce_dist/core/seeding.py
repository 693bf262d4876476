"""The per-event random streams of the EA (docs/ea.md, reproducibility contract).

All randomness of event ``k`` on island ``i`` comes from
``Generator(PCG64(SeedSequence([seed, i, k, purpose])))``; the purposes are below.
"""

from __future__ import annotations

import numpy as np
from numpy.random import PCG64, Generator, SeedSequence

GENERATION, INTEGRATION, MIGRATION, EVAL_SEED, EMIGRATION, IMMIGRATION = range(6)
"""Purposes of the per-event random streams."""


def event_rng(seed: int, island: int, k: int, purpose: int) -> Generator:
    """``Generator(PCG64(SeedSequence([seed, island, k, purpose])))``."""
    return Generator(PCG64(SeedSequence([seed, island, k, purpose])))


def eval_seed(seed: int, island: int, eval_id: int) -> int:
    """The simulation seed of an evaluation: 63 bits of ``[seed, island, id, 3]``."""
    lo, hi = SeedSequence([seed, island, eval_id, EVAL_SEED]).generate_state(2, np.uint32)
    return ((int(hi) << 32) | int(lo)) >> 1


__all__ = ["EMIGRATION", "EVAL_SEED", "GENERATION", "IMMIGRATION", "INTEGRATION", "MIGRATION",
           "eval_seed", "event_rng"]
