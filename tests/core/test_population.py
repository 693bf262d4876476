"""Ring population: neighbourhood law, tournaments, anti-selection (fixed seeds)."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sgoce_dist.core.population import (
    Neighbourhood,
    Ring,
    better,
    circular_distance,
    neighbourhood_weights,
    shrunk,
)

CHI2_999 = {1: 10.83, 2: 13.82, 3: 16.27, 4: 18.47, 5: 20.52, 6: 22.46, 7: 24.32, 8: 26.12,
            12: 32.91}
"""Chi-square critical values at p = 0.001 by degrees of freedom."""


def _chi2(observed: dict[int, int], expected: dict[int, float]) -> float:
    return sum((observed.get(k, 0) - e) ** 2 / e for k, e in expected.items())


@pytest.mark.parametrize("r", range(1, 11))
def test_integer_radius_normaliser_is_r_squared(r: int) -> None:
    w = neighbourhood_weights(r)
    assert sorted(w) == list(range(-(r - 1), r))
    assert sum(w.values()) == r * r                       # exact: R + R(R-1) = R²
    hood = Neighbourhood(200, r)
    for d in range(-(r + 2), r + 3):
        assert hood.prob(d) == pytest.approx(max(r - abs(d), 0) / r**2, abs=1e-15)


def test_paper_law_r4() -> None:
    hood = Neighbourhood(200, 4)
    assert hood.offsets == (-3, -2, -1, 0, 1, 2, 3)
    assert hood.probs == tuple(x / 16 for x in (1, 2, 3, 4, 3, 2, 1))


def test_non_integer_radius_is_normalised() -> None:
    hood = Neighbourhood(50, 2.5)
    assert hood.offsets == (-2, -1, 0, 1, 2)
    s = 2.5 + 2 * (1.5 + 0.5)
    assert hood.probs == pytest.approx([0.5 / s, 1.5 / s, 2.5 / s, 1.5 / s, 0.5 / s])
    assert sum(hood.probs) == pytest.approx(1.0)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6, 7])
def test_small_ring_folds_the_law(n: int) -> None:
    hood = Neighbourhood(n, 4)
    assert len(hood.offsets) == min(n, 7)
    assert sum(hood.probs) == pytest.approx(1.0)
    # each individual gets the sum of the unfolded weights that land on it
    want = Counter()
    for d, w in neighbourhood_weights(4).items():
        want[d % n] += w / 16
    for off, p in zip(hood.offsets, hood.probs, strict=True):
        assert p == pytest.approx(want[off % n])
    rng = np.random.default_rng(0)
    for _ in range(200):
        a, b = hood.draw_pair(0, rng)
        assert 0 <= a < n and 0 <= b < n
        assert (a != b) or n == 1


def test_bad_parameters() -> None:
    with pytest.raises(ValueError, match="ring size"):
        Neighbourhood(0, 4)
    with pytest.raises(ValueError, match="radius"):
        Neighbourhood(10, 0)
    with pytest.raises(ValueError, match="radius"):
        Neighbourhood(10, math.inf)


def test_circular_distance() -> None:
    assert circular_distance(0, 199, 200) == 1
    assert circular_distance(5, 2, 200) == 3
    assert circular_distance(0, 100, 200) == 100


def test_draw_frequencies_match_ps_chi_square() -> None:
    """100k single draws around P = 1 (wrapping at 0) follow p_s."""
    hood, rng, n = Neighbourhood(200, 4), np.random.default_rng(1234), 100_000
    obs = Counter(hood.draw(1, rng) for _ in range(n))
    exp = {(1 + d) % 200: n * max(4 - abs(d), 0) / 16 for d in range(-3, 4)}
    assert set(obs) == set(exp)
    assert _chi2(obs, exp) < CHI2_999[6]


def test_pair_is_without_replacement_chi_square() -> None:
    hood, rng, n = Neighbourhood(200, 4), np.random.default_rng(99), 100_000
    p = {d: max(4 - abs(d), 0) / 16 for d in range(-3, 4)}
    obs: Counter = Counter()
    for _ in range(n):
        a, b = hood.draw_pair(50, rng)
        assert a != b
        obs[(a - 50, b - 50)] += 1
    exp = {(i, j): n * p[i] * p[j] / (1 - p[i]) for i in p for j in p if i != j}
    keys = {k: i for i, k in enumerate(exp)}
    chi = _chi2({keys[k]: v for k, v in obs.items()}, {keys[k]: v for k, v in exp.items()})
    # 42 cells, 41 dof: critical value at 0.001 is about 74.7
    assert chi < 74.7


def _tournament_law(fit: dict[int, float], p: dict[int, float], best: bool) -> dict[int, float]:
    out = dict.fromkeys(p, 0.0)
    for i in p:
        for j in p:
            if i == j:
                continue
            pr = p[i] * p[j] / (1 - p[i])
            win = i if (fit[i] > fit[j]) == best else j
            out[win] += pr
    return out


@pytest.mark.parametrize("best", [True, False])
def test_tournament_picks_with_the_right_probability(best: bool) -> None:
    ring = Ring(20, 4)
    rng = np.random.default_rng(7)
    fits = rng.permutation(20).astype(float)
    ring.fitness = list(fits)
    centre, n = 10, 100_000
    pick = ring.select if best else ring.anti_select
    obs = Counter(pick(centre, rng) - centre for _ in range(n))
    p = {d: max(4 - abs(d), 0) / 16 for d in range(-3, 4)}
    law = _tournament_law({d: fits[centre + d] for d in p}, p, best)
    exp = {d: n * q for d, q in law.items() if q > 0}
    assert set(obs) <= set(exp)
    assert _chi2(obs, exp) < CHI2_999[len(exp) - 1]


def test_failed_individuals_and_ties() -> None:
    rng = np.random.default_rng(0)
    assert better(1.0, -math.inf, rng) and not better(-math.inf, -1e300, rng)
    coin = [better(-math.inf, -math.inf, rng) for _ in range(20000)]
    assert abs(np.mean(coin) - 0.5) < 0.02
    ring = Ring(10, 4)
    ring.fitness = [0.0] * 10
    ring.fitness[3] = -math.inf
    for _ in range(2000):
        assert ring.select(3, rng) != 3           # never the better of a pair
    picks = Counter(ring.anti_select(3, rng) for _ in range(5000))
    assert picks.most_common(1)[0][0] == 3       # always lost its tournaments


def test_ring_replace_best_median() -> None:
    ring = Ring(5, 4)
    for i, f in enumerate([3.0, 1.0, 7.0, 7.0, -math.inf]):
        ring.replace(i, None, f)  # type: ignore[arg-type]
    assert ring.best() == 2
    assert ring.median() == 3.0


def _scan_pair(h, centre, rng):
    """The definition by linear scans: first k with u < cdf[k]; the second from the
    running sums of the other offsets' probabilities."""
    offs, probs, n = h.offsets, h.probs, len(h.offsets)
    if n == 1:
        rng.random()
        rng.random()
        return centre % h.size, centre % h.size
    u = rng.random()
    first = next((k for k, c in enumerate(h._cdf) if u < c), n - 1)
    v = rng.random() * (1.0 - probs[first])
    acc, second = 0.0, (n - 1 if first != n - 1 else n - 2)
    for k in range(n):
        if k == first:
            continue
        acc += probs[k]
        if v < acc:
            second = k
            break
    return (centre + offs[first]) % h.size, (centre + offs[second]) % h.size


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 80), st.floats(0.3, 30.0), st.integers(0, 2**32 - 1))
def test_draw_pair_bisection_equals_the_linear_scans(size, radius, seed):
    h = Neighbourhood(size, radius)
    a, b = np.random.default_rng(seed), np.random.default_rng(seed)
    for c in range(40):
        assert h.draw_pair(c, a) == _scan_pair(h, c, b)


def test_shrunk_by_hand() -> None:
    assert shrunk(-1.0, 1, -5.0, 2.0) == pytest.approx(-11 / 3)   # (−1 − 10) / 3
    assert shrunk(-3.0, 9, -5.0, 1.0) == pytest.approx(-3.2)      # (−27 − 5) / 10
    assert shrunk(-math.inf, 4, -5.0, 2.0) == -math.inf
    assert shrunk(2.5, 3, -5.0, 0.0) == 2.5


def _two_of_a_ring(prior_evals: float) -> tuple[Ring, int, int]:
    """A ring of 5 (radius 4 reaches all) with one lucky draw (slot 0: −1.4, 1
    evaluation), one mean of ten almost as good (slot 1: −2.0) and three at −6.0, the
    median."""
    ring = Ring(5, 4, prior_evals)
    for slot, (f, n) in enumerate([(-1.4, 1), (-2.0, 10), (-6.0, 3), (-6.0, 3), (-6.0, 3)]):
        ring.replace(slot, None, f, n)  # type: ignore[arg-type]
    return ring, 0, 1


def test_prior_evals_ranks_a_mean_of_many_above_one_lucky_draw() -> None:
    """k = 2: slot 0 ranks (−1.4 − 12) / 3 = −4.47, slot 1 (−20 − 12) / 12 = −2.67, so slot
    1 wins every tournament between them; with k = 0 slot 0 does (the raw means)."""
    shrink, a, b = _two_of_a_ring(2.0)
    assert shrink.ranked(a, b) == pytest.approx(((-1.4 - 12) / 3, (-20 - 12) / 12))
    raw, _, _ = _two_of_a_ring(0.0)
    assert raw.ranked(a, b) == (-1.4, -2.0)
    rng = np.random.default_rng(3)
    for ring, winner in ((shrink, b), (raw, a)):
        picks = Counter()
        for _ in range(4000):
            x, y = ring.hood.draw_pair(2, rng)
            if {x, y} == {a, b}:
                picks[winner == (x if better(*ring.ranked(x, y), rng) else y)] += 1
        assert picks[False] == 0 and picks[True] > 100
    # the median is over the finite fitnesses: with slot 4 failed it is that of
    # −1.4, −2, −6, −6, i.e. −4 (with −inf counted it would stay −6)
    shrink.replace(4, None, -math.inf)  # type: ignore[arg-type]
    assert shrink.ranked(a, b) == pytest.approx(((-1.4 - 8) / 3, (-20 - 8) / 12))


def test_unconfirmed_is_the_best_of_the_top_share_short_of_evaluations() -> None:
    ring = Ring(10, 4)
    fit = [1.0, 5.0, -math.inf, 5.0, 3.0, 0.0, 4.0, 2.0, 2.5, 1.5]
    for i, f in enumerate(fit):
        ring.replace(i, None, f, evaluations=4 if i == 1 else 1)  # type: ignore[arg-type]
    # top 3 by mean, lower index on ties: 1 (5.0, confirmed), 3 (5.0), 6 (4.0)
    assert ring.unconfirmed(0.3, 4) == 3
    assert ring.unconfirmed(0.3, 4, busy={3}) == 6
    assert ring.unconfirmed(0.3, 4, busy={3, 6}) is None       # 4 (3.0) is not in the top 3
    assert ring.unconfirmed(0.21, 4, busy={3}) == 6            # ceil(2.1) = 3
    assert ring.unconfirmed(0.1, 4) is None                    # top 1: slot 1, confirmed
    assert ring.unconfirmed(0.1, 5) == 1                       # ... unless 5 are needed
    assert ring.unconfirmed(1.0, 2, busy={0, 3, 4, 5, 6, 7, 8, 9}) is None  # 2 (−inf) never
