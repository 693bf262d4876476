"""Deadline incidents, quarantine and leaving, driven directly with an injected clock
(no Zenoh: the coordinator's state changes are plain method calls)."""

from __future__ import annotations

import pytest

from sgoce_dist import protocol as P
from sgoce_dist.coordinator.node import Coordinator, _Eval

RUN, CID = "h", "c0"


class _Task:
    def __init__(self, eid: int) -> None:
        self.eval_id, self.island = eid, 0


class _Evolver:
    """Records what the coordinator tells it."""

    def __init__(self) -> None:
        self.told: list[int] = []

    def tell(self, eid: int, result) -> list:
        self.told.append(eid)
        return []


@pytest.fixture
def coord() -> Coordinator:
    c = Coordinator({"experiment": {"name": "t"}}, evolver=_Evolver(), run=RUN, cid=CID,
                    deadline_s=10.0, max_attempts=1000)
    for wid in ("wa.00000001", "wb.00000002"):
        c._worker_joined(P.WorkerToken(wid, "sim", 4, P.VERSION))
    return c


def hold(c: Coordinator, wid: str, ids: range, deadline: float, attempt: int = 1) -> None:
    """``wid`` holds attempt ``attempt`` of each eval id, due at ``deadline``."""
    for eid in ids:
        ev = c.open.setdefault(eid, _Eval(task=_Task(eid), wire=None))
        ev.attempt = attempt
        ev.assigned[attempt] = wid
        c.workers[wid].outstanding[(eid, attempt)] = deadline


def result(c: Coordinator, wid: str, eid: int, attempt: int, now: float) -> None:
    item = {"eval_id": eid, "attempt": attempt, "fitness": 1.0, "terms": {}, "failed": False,
            "reason": "", "t_recv": 0.0, "t_start": 0.0, "t_end": 0.0}
    c._handle_results(P.pack(P.make_eval_result(RUN, CID, wid, [item])), now)


def test_one_stall_holding_many_items_is_one_incident(coord):
    wa = coord.workers["wa.00000001"]
    hold(coord, wa.wid, range(0, 9), deadline=100.0)       # 9 items, one stall
    hold(coord, wa.wid, range(9, 12), deadline=100.5)      # sent a moment later
    coord._check_deadlines(100.2)
    coord._check_deadlines(101.0)
    assert coord.stats.expired == 12
    assert wa.expired_streak == 1 and not wa.quarantined
    assert wa.penalty_until == pytest.approx(101.0 + 5.0)  # min(deadline, 5 s) rest
    assert len(coord.ready) == 12                          # all re-issued


def test_three_incidents_quarantine_and_any_valid_result_lifts_it(coord):
    wa = coord.workers["wa.00000001"]
    for k, t in enumerate((100.0, 120.0, 140.0)):          # three stalls, a deadline apart
        hold(coord, wa.wid, range(10 * k, 10 * k + 5), deadline=t)
        coord._check_deadlines(t + 0.1)
    assert wa.expired_streak == 3 and wa.quarantined
    assert wa.penalty_until == pytest.approx(140.1 + coord.quarantine_s)
    assert wa.free(141.0) == 0
    # a late result for an evaluation that another worker has already done: still valid
    del coord.open[3]
    coord.done_ids.add(3)
    result(coord, wa.wid, 3, 1, now=150.0)
    assert coord.stats.duplicates == 1
    assert not wa.quarantined and wa.expired_streak == 0 and wa.free(150.0) > 0


def test_incidents_are_counted_per_process(coord):
    """Two processes of the same label are two workers: one's stalls never touch the other."""
    coord._worker_joined(P.WorkerToken("wa.00000003", "sim", 4, P.VERSION))
    old, new = coord.workers["wa.00000001"], coord.workers["wa.00000003"]
    for k, t in enumerate((100.0, 120.0, 140.0)):
        hold(coord, old.wid, range(10 * k, 10 * k + 5), deadline=t)
        coord._check_deadlines(t + 0.1)
    assert old.quarantined and not new.quarantined and new.free(141.0) == new.credits
    coord._handle_alive(P.key_alive_worker(RUN, old.wid, "sim", 4), "SampleKind.DELETE")
    assert "wa.00000001" not in coord.workers and "wa.00000003" in coord.workers


def test_a_leaving_worker_gets_no_new_work_and_its_handed_back_items_are_reissued(coord):
    wa = coord.workers["wa.00000001"]
    hold(coord, wa.wid, range(0, 3), deadline=1e9)
    items = [{"eval_id": e, "attempt": 1, "reason": "worker leaving"} for e in (1, 2)]
    msg = P.make_eval_nack(RUN, CID, wa.wid, items, leaving=True)
    coord._handle_results(P.pack(msg), 10.0)
    assert wa.leaving and wa.free(10.0) == 0
    assert sorted(coord.ready) == [1, 2] and (0, 1) in wa.outstanding
    result(coord, wa.wid, 0, 1, now=11.0)                  # what it finishes still counts
    assert 0 not in coord.open and not wa.outstanding and coord.evolver.told == [0]
