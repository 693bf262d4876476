"""The fast per-event streams equal numpy's SeedSequence streams, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.random import PCG64, Generator, SeedSequence

from sgoce_dist.core.seeding import EVAL_SEED, eval_seed, event_rng, seed_states

WORD = st.integers(0, 2**32 - 1)
ANY = st.integers(0, 2**70)


def reference_rng(*entropy: int) -> Generator:
    return Generator(PCG64(SeedSequence(list(entropy))))


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(WORD, WORD, WORD, WORD), min_size=1, max_size=8))
def test_seed_states_equal_seedsequence_generate_state(rows):
    got = seed_states(np.array(rows, dtype=np.uint32))
    want = np.stack([SeedSequence(list(r)).generate_state(4, np.uint64) for r in rows])
    assert got.dtype == np.uint64 and np.array_equal(got, want)


@settings(max_examples=200, deadline=None)
@given(ANY, st.integers(0, 7), ANY, st.integers(0, 5))
def test_event_rng_draws_equal_numpy(seed, island, k, purpose):
    """Within and beyond 32 bits (numpy's own path), every kind of draw agrees."""
    a, b = event_rng(seed, island, k, purpose), reference_rng(seed, island, k, purpose)
    assert a.integers(0, 2**62, size=5).tolist() == b.integers(0, 2**62, size=5).tolist()
    assert a.normal(size=3).tolist() == b.normal(size=3).tolist()
    assert a.binomial(6, 0.5) == b.binomial(6, 0.5)
    assert a.random() == b.random()


@settings(max_examples=200, deadline=None)
@given(ANY, st.integers(0, 7), ANY)
def test_eval_seed_is_63_bits_of_the_seedsequence(seed, island, eid):
    lo, hi = SeedSequence([seed, island, eid, EVAL_SEED]).generate_state(2, np.uint32)
    s = eval_seed(seed, island, eid)
    assert s == ((int(hi) << 32) | int(lo)) >> 1 and 0 <= s < 2**63


def test_block_edges_and_numpy_ints():
    """Events at block edges, and numpy integer arguments, give the same streams."""
    for k in (0, 255, 256, 257, 2**32 - 1, 2**32):
        assert event_rng(np.int64(9), 0, k, 1).random() == reference_rng(9, 0, k, 1).random()


def test_negative_entropy_is_refused_as_numpy_does():
    with pytest.raises(ValueError):
        event_rng(-1, 0, 0, 0)
    with pytest.raises(ValueError):
        eval_seed(1, 0, -3)
