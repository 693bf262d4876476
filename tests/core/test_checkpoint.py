"""A restored Evolver snapshot continues the run exactly: the same asks, events, digest."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest

from sgoce_dist.core.evolve import EAConfig, EvalTask, Evolver, EvolverError
from sgoce_dist.core.evolver import continues_to

from .test_evolve import SPEC3, flaky


def drive(ev: Evolver, rng: np.random.Generator, held: list[EvalTask], steps: int
          ) -> list:
    """``steps`` rounds of: ask all, tell a random subset in random order (the held
    remainder stays in flight). Returns what happened, to compare two runs with."""
    seen: list = []
    for _ in range(steps):
        if ev.done:
            break
        while (t := ev.ask()) is not None:
            held.append(t)
            seen.append(("ask", t.eval_id, t.island, t.seed, t.genome.to_wire()))
        perm = rng.permutation(len(held))
        k = int(rng.integers(1, len(held) + 1)) if held else 0
        now, rest = [held[i] for i in perm[:k]], [held[i] for i in perm[k:]]
        held[:] = rest
        for t in now:
            seen.append(("events", t.eval_id, ev.tell(t.eval_id, flaky(t))))
    return seen


@pytest.mark.parametrize("reevaluate, prior_evals, confirm_top",
                         [(0.0, 0.0, 0.0), (0.3, 0.0, 0.0), (0.3, 2.0, 0.0), (0.0, 0.0, 0.25)])
@pytest.mark.parametrize("ordered", [True, False])
@pytest.mark.parametrize("cut", [0, 3, 11, 40])
def test_a_restored_checkpoint_continues_exactly(ordered, cut, reevaluate, prior_evals,
                                                 confirm_top):
    cfg = EAConfig(pop_size=12, window=6, n_islands=2, migration_interval=9,
                   ordered=ordered, reevaluate=reevaluate, prior_evals=prior_evals,
                   confirm_top=confirm_top)
    a = Evolver(cfg, SPEC3, 7, 240)
    held: list[EvalTask] = []
    drive(a, np.random.default_rng(1), held, cut)
    state = msgpack.unpackb(msgpack.packb(a.snapshot()), strict_map_key=False)
    b = Evolver(cfg, SPEC3, 7, 240)
    b.restore(state)
    assert b.state_digest() == a.state_digest() and b.integrated == a.integrated
    assert [t.eval_id for t in b.outstanding()] == [t.eval_id for t in a.outstanding()]
    held_b = [next(t for t in b.outstanding() if t.eval_id == h.eval_id) for h in held]
    rest_a = drive(a, np.random.default_rng(2), held, 10_000)
    rest_b = drive(b, np.random.default_rng(2), held_b, 10_000)
    assert rest_a == rest_b and a.done and b.done
    assert b.state_digest() == a.state_digest() and b.champion()[1] == a.champion()[1]
    assert b.champion_evaluations() == a.champion_evaluations()
    assert [r.evaluations for r in b.rings] == [r.evaluations for r in a.rings]
    assert b.emigrants(0) == a.emigrants(0)          # the emigration streams too


def test_a_checkpoint_of_another_run_is_refused():
    cfg = EAConfig(pop_size=8, window=4)
    ev = Evolver(cfg, SPEC3, 3, 20)
    drive(ev, np.random.default_rng(0), [], 2)
    state = ev.snapshot()
    for c, seed, budget in ((cfg, 4, 20), (cfg, 3, 19), (EAConfig(pop_size=8, window=5), 3, 20)):
        with pytest.raises(EvolverError, match="another run"):
            Evolver(c, SPEC3, seed, budget).restore(state)
    for bad, what in (({"digest": "0" * 64}, "digest"), ({"format": "x"}, "format")):
        fresh = Evolver(cfg, SPEC3, 3, 20)
        with pytest.raises(EvolverError, match=what):
            fresh.restore({**state, **bad})
        assert fresh.integrated == 0 and fresh.ask().eval_id == 0   # left unchanged
    with pytest.raises(EvolverError, match="fresh"):
        ev.restore(state)


@pytest.mark.parametrize("ordered", [True, False])
def test_a_snapshot_continues_to_a_larger_budget_until_its_last_offspring(ordered):
    """A run of budget 30 snapshotted before it generated offspring 30 restores into a run
    of budget 60 and continues as that run would have (same asks and events); a snapshot
    taken after (generation stopped at the smaller budget) is refused."""
    cfg = EAConfig(pop_size=10, window=4, ordered=ordered)
    small, held_s = Evolver(cfg, SPEC3, 5, 30), []
    states = []
    for step in range(200):
        if small.done:
            break
        drive(small, np.random.default_rng(step), held_s, 1)
        states.append(msgpack.unpackb(msgpack.packb(small.snapshot()), strict_map_key=False))
    assert small.done
    usable = [continues_to(s, 60) for s in states]
    assert usable[0] and not usable[-1]
    assert usable == sorted(usable, reverse=True)     # usable, then not any more
    k = usable.index(False) - 1          # the last snapshot before the end was generated
    assert states[k]["next_gen"] < 40 <= states[k + 1]["next_gen"]
    with pytest.raises(EvolverError, match="budget 30 at its end, not 60"):
        Evolver(cfg, SPEC3, 5, 60).restore(states[k + 1])
    # the big run, re-driven to snapshot k, and the small one restored there: the same run
    ref, held_r = Evolver(cfg, SPEC3, 5, 60), []
    for step in range(k + 1):
        drive(ref, np.random.default_rng(step), held_r, 1)
    ext = Evolver(cfg, SPEC3, 5, 60)
    ext.restore(states[k])
    assert ext.state_digest() == ref.state_digest()
    held_e = [next(t for t in ext.outstanding() if t.eval_id == h.eval_id) for h in held_r]
    assert drive(ext, np.random.default_rng(99), held_e, 10_000) == \
        drive(ref, np.random.default_rng(99), held_r, 10_000)
    assert ext.done and ref.done and ext.state_digest() == ref.state_digest()
