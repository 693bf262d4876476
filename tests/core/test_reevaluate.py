"""Re-evaluation (``EAConfig.reevaluate``): which events re-evaluate, the means they
leave, stale results, the champion rule, and the log readers' agreement with it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sgoce_dist.core.evolve import EAConfig, EvalResult, EvalTask, evolve
from sgoce_dist.core.evolver import champion_key
from sgoce_dist.core.seeding import GENERATION, event_rng

from .test_evolve import SPEC3, bias_sum, run, run_held


def noisy(task: EvalTask) -> EvalResult:
    """The toy fitness plus Gaussian noise of sd 1 drawn from the evaluation's seed."""
    r = bias_sum(task)
    return EvalResult(r.fitness + float(np.random.default_rng(task.seed).normal()), r.terms)


def test_off_draws_nothing_and_on_the_first_draw_decides() -> None:
    """p = 0 makes no draw (every earlier run is unchanged: same digest as the defaults);
    with p > 0, event k re-evaluates iff the first uniform of its generation stream is
    below p."""
    base, _, _ = run(EAConfig(pop_size=10), 3, 120, fitness=noisy)
    off, _, _ = run(EAConfig(pop_size=10, reevaluate=0.0), 3, 120, fitness=noisy)
    assert off.state_digest() == base.state_digest()
    p = 0.35
    ev, events, _ = run(EAConfig(pop_size=10, reevaluate=p), 3, 120, fitness=noisy)
    reeval_ids = {e["eval_id"] for e in events if e["type"] == "reeval"}
    expected = {k for k in range(10, 130)
                if event_rng(3, 0, k, GENERATION).random() < p}
    assert reeval_ids == expected and 20 < len(expected) < 70
    bred = {e["eval_id"] for e in events if e["type"] in ("replace", "discard")}
    assert bred == set(range(10, 130)) - expected      # each event does one or the other
    assert ev.offspring_integrated == 120               # both count against the budget


@pytest.mark.parametrize("window", [1, 8])
def test_each_fitness_is_the_mean_of_its_individuals_evaluations(window: int) -> None:
    """Follow every slot's samples through the events (placed, migrated, re-evaluated):
    the ring's fitness is their mean and its count their number; a stale re-evaluation
    (the slot replaced since it was asked) changes nothing."""
    cfg = EAConfig(pop_size=12, n_islands=2, migration_interval=15, window=window,
                   reevaluate=0.4)
    ev, events, _ = run(cfg, 8, 300, fitness=noisy)
    samples: dict[tuple[int, int], list[float]] = {}
    stale = 0
    for e in events:
        t = e["type"]
        if t in ("init", "replace"):
            samples[e["island"], e["slot"]] = [e["fitness"]]
        elif t == "migrate":
            samples[e["island_to"], e["slot_to"]] = list(
                samples[e["island_from"], e["slot_from"]])
        elif t == "reeval":
            s = samples[e["island"], e["slot"]]
            if e["stale"]:
                stale += 1
                assert "fitness" not in e
                continue
            s.append(e["sample"])
            assert e["evaluations"] == len(s)
            assert e["fitness"] == pytest.approx(sum(s) / len(s), rel=1e-12)
    for (isl, slot), s in samples.items():
        assert ev.rings[isl].evaluations[slot] == len(s)
        assert ev.rings[isl].fitness[slot] == pytest.approx(sum(s) / len(s), rel=1e-12)
    assert max(e.get("evaluations", 1) for e in events if e["type"] == "reeval") >= 3
    assert (stale > 0) == (window > 1)    # W = 1: nothing changes between ask and tell


def test_a_failed_reevaluation_makes_the_individual_failed() -> None:
    def fails_on_reeval(task: EvalTask) -> EvalResult:
        return EvalResult.failure("diverged") if task.eval_id in ids else noisy(task)

    cfg = EAConfig(pop_size=10, reevaluate=0.5)
    _, events, _ = run(cfg, 1, 40, fitness=noisy)
    ids = {e["eval_id"] for e in events if e["type"] == "reeval"}
    assert ids
    ev, events, _ = run(cfg, 1, 40, fitness=fails_on_reeval)
    failed = [e for e in events if e["type"] == "reeval"]
    assert {e["eval_id"] for e in failed} == ids     # the same events: only results differ
    for e in failed:
        assert e["sample"] == -math.inf and e["fitness"] == -math.inf


def test_ordered_mode_with_reevaluation_is_invariant_to_arrival_order() -> None:
    cfg = EAConfig(pop_size=16, window=6, reevaluate=0.3)
    ref, ref_events, _ = run(cfg, 11, 200, fitness=noisy)
    for order_seed in (1, 2):
        ev, events, _ = run_held(cfg, 11, 200, order_seed, fitness=noisy)
        assert ev.state_digest() == ref.state_digest()
        assert sorted(map(repr, events)) == sorted(map(repr, ref_events))
        assert ev.champion() == ref.champion()


@pytest.mark.parametrize("need", [2, 3])
def test_the_champion_is_a_mean_of_several_draws_once_one_exists(need: int) -> None:
    """Recompute the champion from the events by the documented rule; once any
    individual has ``champion_min_evals`` evaluations the champion has at least that."""
    cfg = EAConfig(pop_size=12, reevaluate=0.3, champion_min_evals=need)
    assert cfg.champion_evaluations == need
    assert EAConfig(champion_min_evals=need).champion_evaluations == 1   # no re-evaluation
    ev, events, _ = run(cfg, 4, 400, fitness=noisy)
    best: tuple[float, int] | None = None   # (fitness, evaluations)
    for e in events:
        if e["type"] in ("init", "replace") or (e["type"] == "reeval" and not e["stale"]):
            f, n = e["fitness"], e.get("evaluations", 1)
            if best is None or champion_key(f, n, need) > champion_key(*best, need):
                best = (f, n)
    assert ev.champion()[1] == best[0] and ev.champion_evaluations() == best[1] >= need
    # a lone lucky draw outscores it, as the rule intends
    assert max(e["fitness"] for e in events if e["type"] == "replace") > best[0]
    # the key by hand: without re-evaluation every finite fitness qualifies; a failed
    # mean never does
    assert champion_key(2.0, 1, 1) == (True, 2.0) and champion_key(-math.inf, 3, 2)[0] is False


@pytest.mark.parametrize("extra", [{"reevaluate": 0.3}, {"confirm_top": 0.2}])
def test_run_state_folds_the_same_champion_as_the_evolver(extra: dict) -> None:
    """The log's reader (RunState: monitor, inspect, replay --eval champion) rebuilds the
    Evolver's champion from the records a run writes, with re-evaluation or confirmation."""
    from sgoce_dist.coordinator.runstate import RunState

    cfg = EAConfig(pop_size=12, **extra)
    records: list[tuple[str, dict]] = [
        ("/run", {"experiment": {"evolution": {"pop_size": 12, **extra}}})]
    res = evolve(SPEC3, noisy, 300, 6, cfg, record=lambda t, m: records.append((t, m)))
    st = RunState()
    for i, (topic, m) in enumerate(records):
        st.apply(topic, m, i + 1)
    assert st.champion is not None and st.champion_evaluations == 2
    assert st.champion["fitness"] == res.fitness and st.champion["evaluations"] >= 2
    req = st.champion_records["request"]
    assert req["eval_id"] == st.champion["eval_id"]
    ev_events = [e for t, m in records if t == "/event" for e in m["events"]]
    made = next(e for e in ev_events if e["eval_id"] == st.champion["eval_id"])
    assert made["type"] == "reeval" and made["fitness"] == res.fitness
