"""The pure worker-health rules (``coordinator/workers.py``), values derived by hand."""

from __future__ import annotations

import pytest

from sgoce_dist.coordinator.workers import (
    HealthPolicy,
    adapt_depth,
    new_worker,
    record_incident,
    record_valid,
)

POLICY = HealthPolicy(deadline_s=10.0, depth=2, max_depth=64)


def test_depth_follows_overhead_over_evaluation_time():
    w = new_worker("w.1", "sim", 2, "key", POLICY)
    assert w.credits == 4                              # slots x depth
    # held 0.3 s of a 1 s round trip, evaluating 0.2 s: overhead 0.7 s, ratio 3.5 -> +4
    adapt_depth(w, 1.0, t_recv=0.0, t_start=0.1, t_end=0.3, policy=POLICY)
    assert (w.ewma_eval, w.ewma_overhead) == pytest.approx((0.2, 0.7))
    assert w.credits == 2 * (2 + 4)
    w.n_results = 2                                    # later results move averages by 10 %
    adapt_depth(w, 1.0, t_recv=0.0, t_start=0.0, t_end=1.0, policy=POLICY)
    assert w.ewma_eval == pytest.approx(0.2 + 0.1 * (1.0 - 0.2))
    assert w.ewma_overhead == pytest.approx(0.7 + 0.1 * (0.0 - 0.7))


def test_claims_are_clamped_into_the_round_trip():
    w = new_worker("w.1", "sim", 1, "key", POLICY)
    adapt_depth(w, 0.5, t_recv=-1e308, t_start=-1e308, t_end=1e308, policy=POLICY)
    assert (w.ewma_eval, w.ewma_overhead, w.credits) == (0.5, 0.0, 2)
    adapt_depth(w, 0.5, t_recv=5.0, t_start=5.0, t_end=-5.0, policy=POLICY)  # reversed
    assert w.ewma_eval == pytest.approx(1e-6) and w.credits == 64   # capped at max_depth


def test_incidents_rest_then_quarantine_and_a_valid_result_forgives():
    w = new_worker("w.1", "sim", 1, "key", POLICY)
    assert not record_incident(w, True, 100.0, POLICY)
    assert (w.expired_streak, w.penalty_until) == (1, 105.0)       # min(10 s, 5 s) rest
    assert not record_incident(w, True, 104.0, POLICY)             # same incident
    assert w.expired_streak == 1
    assert not record_incident(w, True, 111.0, POLICY)             # a deadline later: 2nd
    assert record_incident(w, True, 122.0, POLICY)                 # 3rd: quarantined
    assert w.quarantined and w.penalty_until == 182.0 and w.free(150.0) == 0
    assert not record_incident(w, True, 133.0, POLICY)             # already quarantined
    assert record_valid(w) and not w.quarantined and w.free(133.0) == w.credits
    assert not record_valid(w)


def test_nobody_else_means_no_quarantine():
    w = new_worker("w.1", "sim", 1, "key", POLICY)
    for t in (0.0, 11.0, 22.0, 33.0):
        assert not record_incident(w, False, t, POLICY)
    assert not w.quarantined and w.penalty_until == 38.0
