"""Confirmation (``EAConfig.confirm_top``): a ring's top individuals do not stay on fewer
than ``champion_min_evals`` evaluations; which events confirm, checked against the rule
re-derived from the event stream."""

from __future__ import annotations

import math

import pytest

from sgoce_dist.core.evolve import EAConfig, Evolver

from .test_evolve import SPEC3, run, run_held
from .test_reevaluate import noisy


def expected_target(fitness: list[float], evals: list[int], q: float, need: int) -> int | None:
    """The rule by hand: the best of the top ceil(q·N) by mean (finite, lower slot on
    ties) with fewer than ``need`` evaluations."""
    top = sorted((i for i, f in enumerate(fitness) if f > -math.inf),
                 key=lambda i: (-fitness[i], i))[:math.ceil(q * len(fitness))]
    return next((i for i in top if evals[i] < need), None)


@pytest.mark.parametrize("q, need, reevaluate", [(0.2, 2, 0.0), (0.1, 4, 0.0), (0.3, 3, 0.2)])
def test_each_event_confirms_exactly_when_the_rule_says(q: float, need: int,
                                                        reevaluate: float) -> None:
    """With W = 1 nothing is in flight when event k is made, so the ring the events leave
    after k − 1 decides it: a confirm event re-evaluates the rule's slot, and no other
    event is made while the rule names one."""
    n = 10
    cfg = EAConfig(pop_size=n, confirm_top=q, champion_min_evals=need,
                   reevaluate=reevaluate)
    ev, events, _ = run(cfg, 5, 300, fitness=noisy)
    fit, evals = [-math.inf] * n, [0] * n
    confirms = 0
    for e in events:
        t = e["type"]
        if t == "init":
            fit[e["slot"]], evals[e["slot"]] = e["fitness"], 1
            continue
        want = expected_target(fit, evals, q, need) if e["eval_id"] >= n else None
        if want is not None:
            assert t == "reeval" and e.get("confirm") is True and e["slot"] == want
            confirms += 1
        else:
            assert not e.get("confirm", False)
        if t == "replace":
            fit[e["slot"]], evals[e["slot"]] = e["fitness"], 1
        elif t == "reeval":
            assert not e["stale"]               # W = 1: nothing replaced in between
            fit[e["slot"]], evals[e["slot"]] = e["fitness"], e["evaluations"]
    assert fit == ev.rings[0].fitness and evals == ev.rings[0].evaluations
    assert 20 < confirms < 300 and ev.offspring_integrated == 300   # they spend budget
    # the final ring's top is confirmed unless the last events just put someone there
    assert expected_target(fit, evals, q, need) is None or events[-1]["type"] == "replace"


def test_no_genome_is_confirmed_twice_at_once() -> None:
    """With a window, an individual whose re-evaluation is in flight is passed over."""
    cfg = EAConfig(pop_size=16, window=8, confirm_top=0.25, champion_min_evals=3)
    e = Evolver(cfg, SPEC3, 2, 200)
    flight: dict[int, tuple[int, int]] = {}
    together = 0                        # confirmations asked beside another in flight
    while not e.done:
        batch = []
        while (t := e.ask()) is not None:
            batch.append(t)
        for t in batch:
            p = e._pending[t.eval_id]
            if p.variation == "confirm":
                key = (p.island, p.parents[0])
                assert all(v != key or e.rings[key[0]].genomes[key[1]] != t.genome
                           for v in flight.values())
                together += bool(flight)
                flight[t.eval_id] = key
        for t in batch:
            flight.pop(t.eval_id, None)
            e.tell(t.eval_id, noisy(t))
    assert e.done and together > 10     # the check above was put to the test


def test_ordered_mode_with_confirmation_is_invariant_to_arrival_order() -> None:
    cfg = EAConfig(pop_size=16, window=6, confirm_top=0.2, champion_min_evals=3)
    ref, ref_events, _ = run(cfg, 11, 200, fitness=noisy)
    assert any(e.get("confirm") for e in ref_events)
    for order_seed in (1, 2):
        ev, events, _ = run_held(cfg, 11, 200, order_seed, fitness=noisy)
        assert ev.state_digest() == ref.state_digest()
        assert sorted(map(repr, events)) == sorted(map(repr, ref_events))


def test_off_is_the_default_and_on_makes_the_champion_a_mean() -> None:
    base, _, _ = run(EAConfig(pop_size=10), 3, 120, fitness=noisy)
    off, _, _ = run(EAConfig(pop_size=10, confirm_top=0.0), 3, 120, fitness=noisy)
    assert off.state_digest() == base.state_digest()
    cfg = EAConfig(pop_size=10, confirm_top=0.1, champion_min_evals=3)
    assert cfg.champion_evaluations == 3
    ev, _, _ = run(cfg, 3, 120, fitness=noisy)
    assert ev.champion_evaluations() >= 3


@pytest.mark.parametrize("bad", [-0.1, 1.5, math.nan, True, "0.1"])
def test_confirm_top_is_validated(bad: object) -> None:
    with pytest.raises(ValueError, match="confirm_top"):
        EAConfig(confirm_top=bad)  # type: ignore[arg-type]
