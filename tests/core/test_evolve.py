"""Evolver: ask/tell seam, ordered-mode determinism, replay, islands, sequential driver."""

from __future__ import annotations

import math

import msgpack
import numpy as np
import pytest

from sgoce_dist.core.evolve import (
    EAConfig,
    EvalResult,
    EvalTask,
    Evolver,
    EvolverError,
    eval_seed,
    evolve,
)
from sgoce_dist.core.grammar import GRAM1, GRAM3
from sgoce_dist.core.operators import GenomeSpec
from sgoce_dist.core.tree import Genome

SPEC3 = GenomeSpec.single(GRAM3)   # small trees: fast tests
SPEC1 = GenomeSpec.single(GRAM1)


def bias_sum(task: EvalTask) -> EvalResult:
    """Deterministic toy fitness: sum of the SETBIAS parameters (+ GROW2 count)."""
    t = task.genome.subprograms[0]
    s = sum(p[0] for op, p in zip(t.ops, t.params, strict=True) if op == "SETBIAS")
    return EvalResult(s + 0.1 * t.ops.count("GROW2"), {"bias": s})


def flaky(task: EvalTask) -> EvalResult:
    """Fails for about one eval in five (deterministically by eval seed)."""
    if task.seed % 5 == 0:
        return EvalResult.failure("diverged")
    return bias_sum(task)


def run(config: EAConfig, seed: int, budget: int, fitness=bias_sum,
        spec: GenomeSpec = SPEC3) -> tuple[Evolver, list[dict], list[tuple[int, EvalResult]]]:
    """Drive an Evolver in order: ask everything available, tell it all."""
    ev = Evolver(config, spec, seed, budget)
    events: list[dict] = []
    log: list[tuple[int, EvalResult]] = []
    while not ev.done:
        batch = []
        while (t := ev.ask()) is not None:
            batch.append(t)
        assert batch, "stalled"
        for t in batch:
            r = fitness(t)
            log.append((t.eval_id, r))
            events.extend(ev.tell(t.eval_id, r))
    return ev, events, log


def run_held(config: EAConfig, seed: int, budget: int, order_seed: int,
             fitness=bias_sum) -> tuple[Evolver, list[dict], list[tuple[int, EvalResult]]]:
    """Like run(), but tells a random subset of the in-flight tasks, in random order."""
    ev = Evolver(config, SPEC3, seed, budget)
    rng = np.random.default_rng(order_seed)
    held: list[EvalTask] = []
    events: list[dict] = []
    log: list[tuple[int, EvalResult]] = []
    while not ev.done:
        while (t := ev.ask()) is not None:
            held.append(t)
        assert held, "stalled"
        perm = rng.permutation(len(held))
        k = int(rng.integers(1, len(held) + 1))
        now = [held[i] for i in perm[:k]]
        held = [held[i] for i in perm[k:]]
        for t in now:
            r = fitness(t)
            log.append((t.eval_id, r))
            events.extend(ev.tell(t.eval_id, r))
    return ev, events, log


# ------------------------------------------------------------------------- config
def test_config_defaults_are_the_papers() -> None:
    c = EAConfig()
    assert (c.pop_size, c.radius, c.p_crossover, c.p_mutation, c.binom_n, c.binom_p,
            c.param_sigma, c.n_islands, c.window, c.ordered) == (
        200, 4, 0.6, 0.2, 6, 0.5, 0.1, 1, 1, True)
    assert EAConfig.from_dict(c.to_dict()) == c
    assert EAConfig.from_dict({"pop_size": 50, "window": 8}).window == 8


@pytest.mark.parametrize("bad", [{"pop_size": 1}, {"pop_size": 2.5}, {"radius": 0},
                                 {"p_crossover": 1.5}, {"binom_p": -0.1}, {"window": 0},
                                 {"n_islands": 0}, {"param_sigma": -1}, {"ordered": 1},
                                 {"migration_interval": -1}, {"pop_size": True},
                                 {"reevaluate": 1.0}, {"reevaluate": -0.1},
                                 {"reevaluate": True}, {"champion_min_evals": 0},
                                 {"prior_evals": -1}, {"prior_evals": math.inf},
                                 {"prior_evals": True}])
def test_config_validation(bad: dict) -> None:
    key = next(iter(bad))
    with pytest.raises(ValueError, match=f"EAConfig.{key}"):
        EAConfig(**bad)


def test_config_unknown_key() -> None:
    with pytest.raises(ValueError, match="unknown EAConfig keys.*popsize"):
        EAConfig.from_dict({"popsize": 10})


# ------------------------------------------------------------------------ ask/tell
def test_ids_dense_initial_first_and_window() -> None:
    cfg = EAConfig(pop_size=10, n_islands=2, window=4)
    ev = Evolver(cfg, SPEC3, 1, 12)
    init = []
    while (t := ev.ask()) is not None:
        init.append(t)
    assert [t.eval_id for t in init] == list(range(20))
    assert [t.island for t in init] == [0] * 10 + [1] * 10
    assert len({t.seed for t in init}) == 20
    assert init[3].seed == eval_seed(1, 0, 3)
    for t in init[:-1]:
        ev.tell(t.eval_id, bias_sum(t))
    assert ev.ask() is None             # barrier: initial population incomplete
    evs = ev.tell(19, bias_sum(init[19]))
    assert evs[-1]["type"] == "init" and ev.integrated == 20
    off = [ev.ask() for _ in range(4)]
    assert [t.eval_id for t in off] == [20, 21, 22, 23]
    assert [t.island for t in off] == [0, 1, 0, 1]
    assert ev.ask() is None             # window W = 4 full
    assert ev.tell(21, bias_sum(off[1])) == []  # buffered (20 not yet in)
    evs = ev.tell(20, bias_sum(off[0]))
    assert [e["eval_id"] for e in evs] == [20, 21]
    assert [t.eval_id for t in (ev.ask(), ev.ask())] == [24, 25]
    assert [t.eval_id for t in ev.outstanding()] == [22, 23, 24, 25]


def test_tell_errors() -> None:
    ev = Evolver(EAConfig(pop_size=4), SPEC3, 0, 2)
    t = ev.ask()
    with pytest.raises(EvolverError, match="never generated"):
        ev.tell(99, EvalResult(0.0))
    ev.tell(t.eval_id, EvalResult(1.0))
    with pytest.raises(EvolverError, match="already told"):
        ev.tell(t.eval_id, EvalResult(1.0))
    with pytest.raises(EvolverError, match="EvalResult"):
        ev.tell(1, 3.0)  # type: ignore[arg-type]
    with pytest.raises(EvolverError, match="no champion"):
        Evolver(EAConfig(pop_size=4), SPEC3, 0, 2).champion()
    with pytest.raises(ValueError, match="seed"):
        Evolver(EAConfig(pop_size=4), SPEC3, -1, 2)


def test_events_and_failed_offspring_are_discarded() -> None:
    cfg = EAConfig(pop_size=12)
    ev, events, log = run(cfg, 3, 150, fitness=flaky)
    kinds = [e["type"] for e in events]
    assert kinds[:12] == ["init"] * 12
    assert kinds.count("replace") + kinds.count("discard") == 150
    assert kinds.count("discard") > 0
    failed = {k for k, r in log if r.failed}
    for e in events:
        if e["type"] == "discard":
            assert e["eval_id"] in failed and e["reason"] == "diverged"
        if e["type"] == "replace":
            assert e["eval_id"] not in failed and math.isfinite(e["fitness"])
    assert ev.integrated == 162 and ev.done and ev.ask() is None
    msgpack.packb(events)


def test_nan_and_inf_fitness_count_as_failed() -> None:
    assert EvalResult(float("nan")).effective_fitness == -math.inf
    assert EvalResult(math.inf).effective_fitness == -math.inf
    assert EvalResult(2.0, failed=True).effective_fitness == -math.inf
    assert EvalResult.from_dict(EvalResult(1.5, {"x": 1.0}).to_dict()) == EvalResult(1.5,
                                                                                      {"x": 1.0})


# ------------------------------------------------------------------- determinism
def test_same_seed_same_state_different_seed_differs() -> None:
    cfg = EAConfig(pop_size=16)
    a, _, _ = run(cfg, 5, 200)
    b, _, _ = run(cfg, 5, 200)
    c, _, _ = run(cfg, 6, 200)
    assert a.state_digest() == b.state_digest() != c.state_digest()


@pytest.mark.parametrize("window", [1, 3, 16])
def test_ordered_mode_invariant_to_arrival_order(window: int) -> None:
    cfg = EAConfig(pop_size=16, window=window, n_islands=2, migration_interval=20)
    ref, ref_events, _ = run(cfg, 11, 240, fitness=flaky)
    for order_seed in (1, 2, 3):
        ev, events, _ = run_held(cfg, 11, 240, order_seed, fitness=flaky)
        assert ev.state_digest() == ref.state_digest()
        assert sorted(map(repr, events)) == sorted(map(repr, ref_events))
        assert ev.champion()[0] == ref.champion()[0]


def test_window_changes_the_run_but_evolve_matches_w1() -> None:
    cfg = EAConfig(pop_size=16)
    seq = evolve(SPEC3, bias_sum, 200, 4, cfg)
    ev, _, _ = run(cfg, 4, 200)
    assert seq.digest == ev.state_digest()
    w8 = evolve(SPEC3, bias_sum, 200, 4, EAConfig(pop_size=16, window=8))
    ev8, _, _ = run_held(EAConfig(pop_size=16, window=8), 4, 200, order_seed=9)
    assert w8.digest == ev8.state_digest() != seq.digest


def test_replay_equals_uninterrupted() -> None:
    cfg = EAConfig(pop_size=16, window=8, n_islands=2, migration_interval=15)
    full, _, log = run_held(cfg, 21, 300, order_seed=5, fitness=flaky)
    for cut in (0, 10, 40, 150, len(log)):
        ev = Evolver.replay(cfg, SPEC3, 21, 300, log[:cut])
        # continue: re-issue outstanding tasks, then the normal loop
        for t in ev.outstanding():
            ev.tell(t.eval_id, flaky(t))
        while not ev.done:
            t = ev.ask()
            if t is None:
                for o in ev.outstanding():
                    ev.tell(o.eval_id, flaky(o))
                continue
            ev.tell(t.eval_id, flaky(t))
        assert ev.state_digest() == full.state_digest(), cut


def test_replay_with_gap_leaves_outstanding() -> None:
    cfg = EAConfig(pop_size=8, window=4)
    full, _, log = run(cfg, 2, 40)
    missing = 10
    ev = Evolver.replay(cfg, SPEC3, 2, 40, [(k, r) for k, r in log if k != missing])
    assert missing in [t.eval_id for t in ev.outstanding()]
    assert ev.integrated == missing
    r = dict(log)
    for t in ev.outstanding():
        ev.tell(t.eval_id, r[t.eval_id])
    while not ev.done:
        t = ev.ask()
        ev.tell(t.eval_id, r[t.eval_id])
    assert ev.state_digest() == full.state_digest()


# ------------------------------------------------------------------------ islands
def test_islands_migrate_every_m_events() -> None:
    cfg = EAConfig(pop_size=10, n_islands=3, migration_interval=7, n_migrants=2)
    ev, events, _ = run(cfg, 8, 90)
    per_island = [sum(1 for e in events if e["type"] in ("replace", "discard")
                      and e["island"] == i) for i in range(3)]
    assert per_island == [30, 30, 30]
    mig = [e for e in events if e["type"] == "migrate"]
    assert len(mig) == 3 * (30 // 7) * 2
    count = [0, 0, 0]
    for e in events:
        if e["type"] in ("replace", "discard"):
            count[e["island"]] += 1
        if e["type"] == "migrate":
            i = e["island_from"]
            assert e["island_to"] == (i + 1) % 3 and count[i] % 7 == 0
            ring = ev.rings[e["island_to"]]
            assert 0 <= e["slot_to"] < ring.size
    _, ev1, _ = run(EAConfig(pop_size=10, migration_interval=3), 8, 30)
    assert not [e for e in ev1 if e["type"] == "migrate"]


def test_external_migration() -> None:
    cfg = EAConfig(pop_size=10, n_migrants=3)
    a, _, _ = run(cfg, 1, 50)
    b, _, _ = run(cfg, 2, 50)
    out = a.emigrants(0)
    assert len(out) == 3 and all(m["island"] == 0 for m in out)
    msgpack.packb(out)
    before = b.state_digest()
    evs = b.immigrate(0, out + [{"genome": {"bad": 1}, "fitness": 1.0},
                                {"genome": SPEC1.random_genome(np.random.default_rng(0)),
                                 "fitness": 1.0}])
    kinds = [e["type"] for e in evs]
    assert kinds == ["migrate"] * 3 + ["migrant_rejected"] * 2
    assert b.state_digest() != before
    hashes = {g.content_hash() for g in b.rings[0].genomes}
    assert any(Genome.from_wire(m["genome"]).content_hash() in hashes for m in out)
    with pytest.raises(EvolverError, match="island 4"):
        b.emigrants(4)


# ----------------------------------------------------------------------- unordered
def test_unordered_mode_runs_to_budget() -> None:
    cfg = EAConfig(pop_size=10, ordered=False)
    ev = Evolver(cfg, SPEC3, 0, 60)
    inflight = []
    rng = np.random.default_rng(0)
    while not ev.done:
        while len(inflight) < 12 and (t := ev.ask()) is not None:
            inflight.append(t)
        t = inflight.pop(int(rng.integers(len(inflight))))
        ev.tell(t.eval_id, bias_sum(t))
    assert ev.integrated == 70 and ev.offspring_integrated == 60 and ev.ask() is None


# --------------------------------------------------------------- snapshot/driver
def test_snapshot_is_msgpack_ready() -> None:
    ev, _, _ = run(EAConfig(pop_size=6, n_islands=2), 0, 20)
    snap = ev.snapshot()
    blob = msgpack.unpackb(msgpack.packb(snap, use_bin_type=True), raw=False)
    assert blob["digest"] == ev.state_digest() and blob["integrated"] == 32
    g = Genome.from_wire(blob["islands"][1]["genomes"][0])
    assert g == ev.rings[1].genomes[0]
    assert Genome.from_wire(blob["champion"]["genome"]) == ev.champion()[0]


def test_budget_zero() -> None:
    res = evolve(SPEC3, bias_sum, 0, 1, EAConfig(pop_size=5))
    assert res.evaluations == 5 and len(res.history) == 1


def test_toy_problem_improves_under_gram1() -> None:
    cfg = EAConfig(pop_size=30)
    seen = []

    def checked(task: EvalTask) -> EvalResult:
        SPEC1.validate(task.genome)   # every offspring derives from GRAM1
        return bias_sum(task)

    res = evolve(SPEC1, checked, 600, 3, cfg, progress=seen.append)
    assert res.evaluations == 630
    assert [h["events"] for h in res.history] == list(range(0, 601, 30))
    assert seen == res.history
    first, last = res.history[0], res.history[-1]
    assert last["best"] > first["best"] + 2.0
    assert last["median"] > first["median"] + 5.0
    assert res.fitness == pytest.approx(bias_sum(EvalTask(0, 0, res.genome, 0)).fitness)
    SPEC1.validate(res.genome)


def test_normalise_result_is_the_one_rule_for_failures_and_non_finite_numbers():
    import math

    from sgoce_dist.core.eatypes import normalise_result

    ok = normalise_result(1.5, {"x": 1.0}, False, "goal reached")
    assert ok == {"fitness": 1.5, "terms": {"x": 1.0}, "failed": False, "reason": ""}
    bad = normalise_result(2.0, {"x": 1.0, "y": math.nan}, True, "")
    assert bad == {"fitness": -math.inf, "terms": {"x": 1.0}, "failed": True,
                   "reason": "failed"}
    nan = normalise_result(math.nan, {"x": 1.0}, False, "")
    assert nan["failed"] and nan["reason"] == "non-finite fitness" and nan["terms"] == {"x": 1.0}
    inf_term = normalise_result(0.5, {"x": math.inf}, False, "")
    assert inf_term["failed"] and inf_term["fitness"] == -math.inf and inf_term["terms"] == {}
    assert len(normalise_result(0.0, {}, True, "r" * 5000)["reason"]) == 1000
