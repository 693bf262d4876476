"""The per-event random streams of the EA (docs/ea.md, reproducibility contract).

All randomness of event ``k`` on island ``i`` comes from
``Generator(PCG64(SeedSequence([seed, i, k, purpose])))``; the purposes are below.

numpy's ``SeedSequence`` costs ~35 us to build and ~25 us to expand, two thirds of
an offspring's randomness cost. Its hash is simple 32-bit arithmetic, so here it is
computed for a block of 256 consecutive events at once in vectorised numpy (the
mixing steps are the same for every event of the block) and the PCG64 state handed
over through a precomputed seed sequence: the same streams, bit for bit
(tests/core/test_seeding.py checks them against numpy's own on random entropies).
Entropy words >= 2**32 take numpy's own path.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.random import PCG64, Generator, SeedSequence
from numpy.random.bit_generator import ISeedSequence

GENERATION, INTEGRATION, MIGRATION, EVAL_SEED, EMIGRATION, IMMIGRATION = range(6)
"""Purposes of the per-event random streams."""

_M32 = 0xFFFFFFFF
_INIT_A, _MULT_A, _INIT_B, _MULT_B = 0x43B0D7E5, 0x931E8875, 0x8B51F9DD, 0x58F38DED
_MIX_L, _MIX_R = 0xCA01F9DD, 0x4973F715
_BLOCK = 256


def _constants(init: int, mult: int, n: int) -> list[tuple[np.uint32, np.uint32]]:
    """The (xor, multiplier) pairs of n successive hashmix calls: the hash constant
    evolves independently of the data, so every call's constants are known upfront."""
    out, h = [], init
    for _ in range(n):
        nxt = (h * mult) & _M32
        out.append((np.uint32(h), np.uint32(nxt)))
        h = nxt
    return out


_HASH_A = _constants(_INIT_A, _MULT_A, 16)   # 4 entropy words + 12 mixing calls
_HASH_B = _constants(_INIT_B, _MULT_B, 8)    # the 8 output words (4 uint64)
_XOR_B = np.array([a for a, _ in _HASH_B], np.uint32)
_MUL_B = np.array([b for _, b in _HASH_B], np.uint32)
_S16 = np.uint32(16)


def _hashmix(v: np.ndarray, c: tuple[np.uint32, np.uint32]) -> np.ndarray:
    v = (v ^ c[0]) * c[1]
    return v ^ (v >> _S16)


def _mix(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    r = np.uint32(_MIX_L) * x - np.uint32(_MIX_R) * y
    return r ^ (r >> _S16)


def seed_states(entropy: np.ndarray) -> np.ndarray:
    """``SeedSequence(row).generate_state(4, np.uint64)`` for each row of a ``(n, 4)``
    uint32 array of entropy words (each value < 2**32), vectorised over the rows."""
    ent = np.asarray(entropy, np.uint32)
    mixer = [_hashmix(ent[:, i], _HASH_A[i]) for i in range(4)]
    c = 4
    for s in range(4):
        for d in range(4):
            if s != d:
                mixer[d] = _mix(mixer[d], _hashmix(mixer[s], _HASH_A[c]))
                c += 1
    pool = np.stack(mixer, axis=1)                       # (n, 4)
    v = (pool[:, np.arange(8) % 4] ^ _XOR_B) * _MUL_B     # (n, 8)
    v ^= v >> _S16
    return np.ascontiguousarray(v).view(np.uint64)        # (n, 4), little-endian pairs


@lru_cache(maxsize=512)   # 8 KiB each: three purposes for up to ~170 islands
def _block(seed: int, island: int, block: int, purpose: int) -> np.ndarray:
    ks = np.arange(block * _BLOCK, (block + 1) * _BLOCK, dtype=np.int64)
    ent = np.empty((_BLOCK, 4), np.uint32)
    ent[:, 0], ent[:, 1], ent[:, 2], ent[:, 3] = seed, island, ks, purpose
    out = seed_states(ent)
    out.setflags(write=False)
    return out


class _Expanded(ISeedSequence):
    """A seed sequence whose 4-word uint64 state is already computed."""

    __slots__ = ("_state",)

    def __init__(self, state: np.ndarray) -> None:
        self._state = state

    def generate_state(self, n_words: int, dtype: type = np.uint32) -> np.ndarray:
        if n_words != 4 or dtype is not np.uint64:   # only PCG64's request is served
            raise ValueError("precomputed state serves generate_state(4, np.uint64)")
        return self._state.copy()


def event_rng(seed: int, island: int, k: int, purpose: int) -> Generator:
    """``Generator(PCG64(SeedSequence([seed, island, k, purpose])))``."""
    if not (0 <= seed <= _M32 and 0 <= island <= _M32 and 0 <= k <= _M32
            and 0 <= purpose <= _M32):
        return Generator(PCG64(SeedSequence([seed, island, k, purpose])))
    return Generator(PCG64(_Expanded(_block(seed, island, k // _BLOCK, purpose)[k % _BLOCK])))


def eval_seed(seed: int, island: int, eval_id: int) -> int:
    """The simulation seed of an evaluation: 63 bits of ``[seed, island, id, 3]``."""
    if not (0 <= seed <= _M32 and 0 <= island <= _M32 and 0 <= eval_id <= _M32):
        lo, hi = SeedSequence([seed, island, eval_id, EVAL_SEED]).generate_state(2, np.uint32)
        return ((int(hi) << 32) | int(lo)) >> 1
    return int(_block(seed, island, eval_id // _BLOCK, EVAL_SEED)[eval_id % _BLOCK, 0]) >> 1


__all__ = ["EMIGRATION", "EVAL_SEED", "GENERATION", "IMMIGRATION", "INTEGRATION", "MIGRATION",
           "eval_seed", "event_rng", "seed_states"]
