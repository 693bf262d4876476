"""The scheduler alone: no Zenoh, an injected clock, its decisions collected in lists.

Expected values are derived by hand from the rules in ``coordinator/scheduler.py``:
credits ``slots * depth``, fair shares ``ceil(queued / workers)``, deadline ``now +
deadline_s``, re-issue up to ``max_attempts``, first valid result wins.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sgoce_dist import protocol as P
from sgoce_dist.coordinator.scheduler import Outcome, Scheduler
from sgoce_dist.coordinator.settings import RuntimeConfig

RUN = "s"


class _Genome:
    packed = msgpack.packb({"subprograms": []})


@dataclass
class _Task:
    eval_id: int
    seed: int = 0
    island: int = 0
    genome: _Genome = _Genome()


class Desk:
    """A scheduler whose records, rejections and outcomes land in lists."""

    def __init__(self, **cfg) -> None:
        self.records: list[tuple[str, dict]] = []
        self.rejected: list[tuple[str, str]] = []
        self.over: list[Outcome] = []
        self.s = Scheduler(RuntimeConfig(**{"deadline_s": 10.0, "depth": 1, **cfg}),
                           emit=lambda t, r: self.records.append((t, r)),
                           reject=lambda rej, src: self.rejected.append((rej.reason, src)),
                           finish=self.over.append, wall=lambda: 1000.0)

    def join(self, wid: str, slots: int = 1) -> None:
        self.s.join(P.WorkerToken(wid=wid, kind="sim", slots=slots, version=P.VERSION),
                    P.key_alive_worker(RUN, wid, "sim", slots))

    def add(self, *eids: int) -> None:
        for e in eids:
            self.s.add(_Task(e, seed=100 + e))

    def result(self, wid: str, eid: int, att: int, now: float, fitness: float = 1.0) -> None:
        it = {"eval_id": eid, "attempt": att, "fitness": fitness, "terms": {"x": fitness},
              "failed": False, "reason": "", "t_recv": 0.0, "t_start": 0.0, "t_end": 0.0}
        self.s.on_results({"worker": wid, "items": [it]}, now)

    def nack(self, wid: str, eid: int, att: int, now: float, leaving: bool = False) -> None:
        self.s.on_nack({"worker": wid, "leaving": leaving,
                        "items": [{"eval_id": eid, "attempt": att, "reason": "no"}]}, now)

    def topic(self, t: str) -> list[dict]:
        return [r for k, r in self.records if k == t]


def ids(batch: list[dict]) -> list[tuple[int, int]]:
    return [(it["eval_id"], it["attempt"]) for it in batch]


def test_credits_fair_shares_and_the_request_items():
    d = Desk(deadline_s=7.0)
    d.join("wa", slots=2)
    d.join("wb", slots=1)
    d.add(0, 1, 2, 3, 4)
    assert d.s.free_credits(0.0) == 3                     # 2 slots x depth 1, + 1
    b = d.s.assign(5.0)
    # the freest worker first, share min(free, ceil(5 / 2)) = 2, then wb's one credit
    assert ids(b["wa"]) == [(0, 1), (1, 1)] and ids(b["wb"]) == [(2, 1)]
    assert list(d.s.ready) == [3, 4] and d.s.free_credits(5.0) == 0
    assert b["wa"][0] == {"eval_id": 0, "attempt": 1, "seed": 100,
                          "genome": P.Packed(_Genome.packed),
                          "deadline": 1000.0 + 7.0}     # the injected wall clock + deadline
    assert d.s.workers["wa"].outstanding == {(0, 1): 12.0, (1, 1): 12.0}
    assert d.s.stats.requests == 3 and d.s.stats.messages_out == 2


def test_batch_max_bounds_one_message():
    d = Desk(depth=1, batch_max=4)
    d.join("wa", slots=10)
    d.add(*range(10))
    assert [len(v) for v in d.s.assign(0.0).values()] == [4]
    assert [len(v) for v in d.s.assign(0.0).values()] == [4]   # the next loop: 4 more


def test_first_valid_result_wins_and_a_late_one_is_dropped():
    d = Desk()
    d.join("wa")
    d.join("wb")
    d.add(0)
    assert ids(d.s.assign(0.0)["wa"]) == [(0, 1)]
    d.s.check_deadlines(10.5)                             # due at 10.0: re-queued
    assert d.s.stats.expired == 1 and list(d.s.ready) == [0]
    assert ids(d.s.assign(10.6)["wb"]) == [(0, 2)]       # wa rests after its incident
    d.result("wa", 0, 1, now=11.0, fitness=2.5)           # the first attempt's late answer
    assert [(o.eval_id, o.record["attempt"], o.record["fitness"]) for o in d.over] == [(0, 1, 2.5)]
    assert d.s.stats.late_accepted == 1 and not d.s.workers["wb"].outstanding  # released
    d.result("wb", 0, 2, now=12.0)                        # the second: a duplicate
    assert len(d.over) == 1 and d.s.stats.duplicates == 1
    assert d.topic("/dropped") == [{"eval_id": 0, "attempt": 2, "worker": "wb",
                                    "why": "duplicate"}]
    assert d.topic("/result")[0]["latency"] == 11.0 - 0.0 and not d.s.open


def test_results_not_assigned_to_the_sender_or_never_issued_are_rejected():
    d = Desk()
    d.join("wa")
    d.join("wb")
    d.add(0)
    d.s.assign(0.0)
    d.result("wb", 0, 1, now=1.0)                         # attempt 1 belongs to wa
    d.result("wa", 99, 1, now=1.0)
    d.result("wa", 0, 1, now=1.0, fitness=math.nan)       # invalid: re-issued at once
    assert d.rejected == [("unassigned", "wb"), ("unknown_id", "wa"), ("non_finite", "wa")]
    assert not d.over and list(d.s.ready) == [0] and d.s.workers["wa"].expired_streak == 1


def test_lost_attempts_are_reissued_up_to_max_attempts_then_given_up():
    d = Desk(max_attempts=2)
    for k, wid in enumerate(("wa", "wb")):
        d.join(wid)
        d.add(0) if k == 0 else None
        assert ids(d.s.assign(float(k))[wid]) == [(0, k + 1)]
        d.s.leave(wid)
    (o,) = d.over
    assert o.eval_id == 0 and o.record is None
    assert o.reason == "gave up after 2 attempts; last: worker wb vanished"
    assert d.topic("/failure") == [{"eval_id": 0, "attempts": 2, "reason": o.reason}]
    assert d.s.stats.reissued == 1 and 0 in d.s.done_ids
    assert [r["event"] for r in d.topic("/worker")] == ["joined", "left", "joined", "left"]


def test_leaving_nacks_are_no_incident_other_nacks_rest_the_worker():
    d = Desk()
    d.join("wa", slots=2)
    d.add(0, 1)
    d.s.assign(0.0)
    d.nack("wa", 0, 1, now=1.0, leaving=True)
    wa = d.s.workers["wa"]
    assert wa.leaving and wa.expired_streak == 0 and wa.free(1.0) == 0
    d.join("wb", slots=2)
    d.nack("wb", 1, 1, now=1.0)                           # not wb's: unknown for it
    assert d.rejected == [("unknown_id", "wb")]
    assert ids(d.s.assign(1.0)["wb"]) == [(0, 2)]
    d.nack("wb", 0, 2, now=2.0)
    assert d.s.workers["wb"].penalty_until == 2.0 + 5.0   # rest min(deadline 10, 5 s)
    assert list(d.s.ready) == [0] and d.s.stats.nacks == 2


def test_when_every_worker_is_quarantined_the_quarantine_is_lifted():
    d = Desk()
    d.join("wa")
    d.add(0)
    w = d.s.workers["wa"]
    w.quarantined, w.penalty_until = True, 1e9
    assert d.s.free_credits(0.0) == 0                     # this loop: nothing, but ...
    assert not w.quarantined and d.s.free_credits(0.0) == 1


def test_only_the_admitted_token_withdraws_a_worker():
    d = Desk()
    d.join("wa")
    assert not d.s.withdraw(P.key_alive_worker(RUN, "wa", "sim", 3))
    assert d.s.withdraw(P.key_alive_worker(RUN, "wa", "sim", 1)) and not d.s.workers


OPS = st.lists(st.tuples(st.sampled_from(["assign", "ok", "nan", "nack", "tick", "leave",
                                          "join"]),
                         st.integers(0, 2), st.integers(0, 50)), max_size=60)


def _drive(ops: list[tuple[str, int, int]], n: int = 12) -> tuple[list, list]:
    d = Desk(max_attempts=3, deadline_s=5.0)
    wids = ["w0", "w1", "w2"]
    for w in wids:
        d.join(w, slots=2)
    d.add(*range(n))
    now = 0.0
    for op, k, pick in ops:
        now += 0.7
        wid = wids[k]
        held = sorted(d.s.workers[wid].outstanding) if wid in d.s.workers else []
        if op == "assign":
            d.s.assign(now)
        elif op in ("ok", "nan", "nack") and held:
            eid, att = held[pick % len(held)]
            if op == "nack":
                d.nack(wid, eid, att, now)
            else:
                d.result(wid, eid, att, now, fitness=math.nan if op == "nan" else float(eid))
        elif op == "tick":
            now += 3.0
            d.s.check_deadlines(now)
        elif op == "leave":
            d.s.leave(wid)
        elif op == "join":
            d.join(wid, slots=2)
    # then a healthy worker finishes whatever is left
    d.join("fine", slots=4)
    for _ in range(200):
        if not d.s.open:
            break
        now += 100.0                                      # past every rest and quarantine
        d.s.check_deadlines(now)
        d.s.free_credits(now)
        for wid, batch in d.s.assign(now).items():
            for it in batch:
                d.result(wid, it["eval_id"], it["attempt"], now, fitness=float(it["eval_id"]))
    return [(o.eval_id, o.record and o.record["attempt"], o.reason) for o in d.over], d.records


@settings(max_examples=60, deadline=None)
@given(OPS)
def test_any_fault_sequence_ends_every_evaluation_exactly_once_and_deterministically(ops):
    over, records = _drive(ops)
    assert sorted(e for e, _a, _r in over) == list(range(12))   # each once, none lost
    for _e, att, reason in over:
        assert att is not None or reason.startswith("gave up after 3 attempts")
    assert (over, records) == _drive(ops)                       # same inputs, same decisions


def test_a_busy_worker_is_topped_up_once_a_quarter_of_its_credits_is_free():
    """4 slots x depth 2 = 8 credits; topup 0.25: a busy worker wants min(8 // 4,
    8 - 4) = 2 free credits before the next request, an idle one any (max_depth 2: the
    depth does not adapt)."""
    d = Desk(depth=2, max_depth=2, topup=0.25)
    d.join("wa", slots=4)
    d.add(*range(20))
    assert ids(d.s.assign(0.0)["wa"]) == [(e, 1) for e in range(8)]
    d.result("wa", 0, 1, now=1.0)
    assert d.s.assign(1.0) == {}                            # 1 free of the 2 it waits for
    d.result("wa", 1, 1, now=2.0)
    assert ids(d.s.assign(2.0)["wa"]) == [(8, 1), (9, 1)]  # one message, two items
    assert d.s.stats.messages_out == 2


def test_top_up_never_lets_a_slot_wait():
    """depth 1: credits = slots, so credits - slots = 0 free is the most it may wait
    for: every freed credit is refilled at once, as with topup = 0."""
    for cfg in ({"depth": 1, "max_depth": 1, "topup": 0.25},
                {"depth": 2, "max_depth": 2, "topup": 0.0}):
        d = Desk(**cfg)
        d.join("wa", slots=4)
        d.add(*range(20))
        first = d.s.assign(0.0)["wa"]
        d.result("wa", 0, 1, now=1.0)
        assert ids(d.s.assign(1.0)["wa"]) == [(len(first), 1)]
    with pytest.raises(ValueError, match="topup"):
        RuntimeConfig(topup=1.5)
