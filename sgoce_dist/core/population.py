"""Ring population, circular neighbourhood law, tournament selection (paper §3.3).

``N`` individuals sit on a circle. Around an event position ``P`` the individual at
signed circular offset ``d`` is drawn with probability

    p_s(d) = max(R − |d|, 0) / S,   S = Σ_d max(R − |d|, 0)

over the integer offsets ``|d| < R``. For integer ``R`` the paper's normaliser ``R²``
is exact: ``S = R + 2·Σ_{d=1}^{R−1}(R − d) = R + R(R − 1) = R²`` (``R = 4``: the
weights 1,2,3,4,3,2,1 over d = −3..3 sum to 16). For non-integer ``R`` we divide by
``S`` so that the law is a distribution. When the ring is smaller than the window
(``N < 2⌈R⌉ − 1``) offsets that land on the same individual are merged (their
probabilities add up: the law is folded modulo ``N``), so the law stays a distribution
over the ``min(N, 2⌈R⌉ − 1)`` distinct neighbours.

Tournaments draw **two distinct individuals** (without replacement): the first from
``p_s``, the second from ``p_s`` restricted to the others and renormalised; only a
neighbourhood with a single individual (``N = 1`` or ``R ≤ 1``) draws the same one
twice. Selection keeps the fitter (maximisation), anti-selection the less fit. Equal
fitness (including two failed individuals, fitness ``−inf``) is broken by a fair coin
``rng.random() < 0.5`` (a draw made only on ties). A failed individual (``−inf``) is
therefore never chosen as the better of a pair unless both failed.

With ``prior_evals = k > 0`` tournaments compare each individual's mean ``f`` of ``n``
evaluations shrunk towards the ring's median ``m`` (over its finite fitnesses) as if it
had ``k`` more evaluations scoring ``m``: ``(n f + k m) / (n + k)``, the posterior mean
of a normal prior centred on the population. One lucky draw then ranks below a mean of
many that is almost as good; ``k = 0`` compares the raw means.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Collection
from dataclasses import dataclass, field

import numpy as np

from .tree import Genome


@dataclass(frozen=True)
class Neighbourhood:
    """The folded neighbourhood law of a ring of ``size`` individuals, radius ``radius``.

    Attributes:
        size: ring size ``N``.
        radius: ``R`` (> 0).
        offsets: distinct ring offsets ``d`` (in ``−(N−1)//2 .. N//2`` after folding),
            ascending by their unfolded value.
        probs: their probabilities (sum 1).
    """

    size: int
    radius: float
    offsets: tuple[int, ...] = field(init=False)
    probs: tuple[float, ...] = field(init=False)

    def __post_init__(self) -> None:
        if int(self.size) != self.size or self.size < 1:
            raise ValueError(f"ring size must be a positive integer, got {self.size}")
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"neighbourhood radius must be finite and > 0, got {self.radius}")
        weights = neighbourhood_weights(self.radius)
        folded: dict[int, float] = {}
        for d, w in weights.items():
            r = d % self.size
            if r > self.size // 2:
                r -= self.size
            folded[r] = folded.get(r, 0.0) + w
        total = sum(folded.values())
        offs = sorted(folded)
        object.__setattr__(self, "offsets", tuple(offs))
        object.__setattr__(self, "probs", tuple(folded[d] / total for d in offs))
        cdf = np.cumsum(self.probs)
        cdf[-1] = 1.0
        object.__setattr__(self, "_cdf", tuple(float(c) for c in cdf))
        # per first offset, the running sums the second draw compares with (summed in the
        # same order as a linear scan would, so a bisection gives the same index)
        rest = []
        for first in range(len(offs)):
            acc, sums = 0.0, []
            for k, pk in enumerate(self.probs):
                if k != first:
                    acc += pk
                    sums.append(acc)
            rest.append(tuple(sums))
        object.__setattr__(self, "_rest", tuple(rest))

    def prob(self, d: int) -> float:
        """Probability of the individual at ring offset ``d`` from the centre."""
        r = d % self.size
        if r > self.size // 2:
            r -= self.size
        try:
            return self.probs[self.offsets.index(r)]
        except ValueError:
            return 0.0

    def draw(self, centre: int, rng: np.random.Generator) -> int:
        """One individual's index drawn from the law around ``centre``."""
        k = min(bisect_right(self._cdf, rng.random()), len(self.offsets) - 1)  # type: ignore[attr-defined]
        return (centre + self.offsets[k]) % self.size

    def draw_pair(self, centre: int, rng: np.random.Generator) -> tuple[int, int]:
        """Two distinct individuals (see module docstring); 2 uniform draws."""
        offs, probs = self.offsets, self.probs
        n = len(offs)
        if n == 1:
            rng.random()
            rng.random()
            return centre % self.size, centre % self.size
        u = rng.random()
        first = min(bisect_right(self._cdf, u), n - 1)  # type: ignore[attr-defined]
        # second: from the law restricted to offsets != first (k-th of the others)
        v = rng.random() * (1.0 - probs[first])
        j = min(bisect_right(self._rest[first], v), n - 2)  # type: ignore[attr-defined]
        second = j if j < first else j + 1
        return (centre + offs[first]) % self.size, (centre + offs[second]) % self.size


def neighbourhood_weights(radius: float) -> dict[int, float]:
    """Unnormalised weights ``max(R − |d|, 0)`` for the integer offsets ``|d| < R``."""
    m = math.ceil(radius) - 1
    return {d: radius - abs(d) for d in range(-m, m + 1) if radius - abs(d) > 0}


def circular_distance(i: int, j: int, n: int) -> int:
    """Distance between positions ``i`` and ``j`` on a circle of ``n``."""
    d = (i - j) % n
    return min(d, n - d)


def better(fa: float, fb: float, rng: np.random.Generator) -> bool:
    """True if ``a`` wins a selection tournament against ``b`` (ties: fair coin)."""
    if fa > fb:
        return True
    if fa < fb:
        return False
    return bool(rng.random() < 0.5)


def shrunk(f: float, n: int, m: float, k: float) -> float:
    """A mean ``f`` of ``n`` evaluations with ``k`` pseudo-evaluations scoring ``m``
    (``−inf`` stays ``−inf``)."""
    if f == -math.inf:
        return f
    return (n * f + k * m) / (n + k)


class Ring:
    """A steady-state ring of genomes with fitnesses (mutable; owned by an island).

    Attributes:
        genomes: ``N`` genomes (None for a slot not yet filled).
        fitness: their fitnesses (``−inf`` = failed or not yet evaluated): the mean of
            their evaluations.
        evaluations: how many evaluations each fitness is the mean of (0: empty slot).
        prior_evals: the weight, in evaluations, of the ring's median in the fitness
            tournaments compare (0: the raw means; see the module docstring).
    """

    def __init__(self, size: int, radius: float, prior_evals: float = 0.0) -> None:
        self.hood = Neighbourhood(size, radius)
        self.size = size
        self.prior_evals = prior_evals
        self.genomes: list[Genome | None] = [None] * size
        self.fitness: list[float] = [-math.inf] * size
        self.evaluations: list[int] = [0] * size

    def ranked(self, a: int, b: int) -> tuple[float, float]:
        """The fitnesses a tournament compares for slots ``a`` and ``b``."""
        fa, fb = self.fitness[a], self.fitness[b]
        k = self.prior_evals
        if not k:
            return fa, fb
        finite = [f for f in self.fitness if f != -math.inf]
        if not finite:
            return fa, fb
        m = float(np.median(finite))
        na, nb = self.evaluations[a], self.evaluations[b]
        return shrunk(fa, na, m, k), shrunk(fb, nb, m, k)

    def select(self, centre: int, rng: np.random.Generator) -> int:
        """Two-tournament selection around ``centre``: the fitter of two (index)."""
        a, b = self.hood.draw_pair(centre, rng)
        return a if better(*self.ranked(a, b), rng) else b

    def anti_select(self, centre: int, rng: np.random.Generator) -> int:
        """Two-tournament anti-selection around ``centre``: the less fit of two (index)."""
        a, b = self.hood.draw_pair(centre, rng)
        return b if better(*self.ranked(a, b), rng) else a

    def replace(self, slot: int, genome: Genome, fitness: float, evaluations: int = 1) -> None:
        """Put ``genome`` with ``fitness`` (the mean of ``evaluations``) at ``slot``."""
        self.genomes[slot] = genome
        self.fitness[slot] = fitness
        self.evaluations[slot] = evaluations

    def add_evaluation(self, slot: int, fitness: float) -> None:
        """Fold one more evaluation into ``slot``'s mean (``−inf`` stays ``−inf``)."""
        n = self.evaluations[slot]
        old = self.fitness[slot]
        if old == -math.inf or fitness == -math.inf:
            self.fitness[slot] = -math.inf
        else:
            self.fitness[slot] = (old * n + fitness) / (n + 1)
        self.evaluations[slot] = n + 1

    def unconfirmed(self, share: float, need: int, busy: Collection[int] = ()) -> int | None:
        """The best of the ring's top ``ceil(share · N)`` by mean (finite fitnesses,
        lower index on ties) evaluated fewer than ``need`` times and not in ``busy``."""
        f = self.fitness
        top = sorted((i for i in range(self.size) if f[i] > -math.inf),
                     key=lambda i: (-f[i], i))[:math.ceil(share * self.size)]
        return next((i for i in top if self.evaluations[i] < need and i not in busy), None)

    def best(self) -> int:
        """Index of the fittest individual (lowest index on ties)."""
        f = self.fitness
        return max(range(self.size), key=lambda i: (f[i], -i))

    def median(self) -> float:
        """Median fitness (failed individuals count as ``−inf``)."""
        return float(np.median(np.asarray(self.fitness, dtype=float)))


__all__ = ["Neighbourhood", "Ring", "better", "circular_distance", "neighbourhood_weights",
           "shrunk"]
