"""Deadline incidents, quarantine and leaving, driven directly with an injected clock
(no Zenoh: the coordinator's state changes are plain method calls)."""

from __future__ import annotations

import math

import pytest

from sgoce_dist import protocol as P
from sgoce_dist.coordinator.node import Coordinator
from sgoce_dist.coordinator.scheduler import OpenEval
from sgoce_dist.coordinator.settings import RuntimeConfig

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
                    runtime=RuntimeConfig(deadline_s=10.0, max_attempts=1000, depth=2))
    for wid in ("wa.00000001", "wb.00000002"):
        join(c, wid)
    return c


def join(c: Coordinator, wid: str, slots: int = 4, kind: str = "sim") -> str:
    """``wid`` declares its liveliness token; returns the token's key."""
    key = P.key_alive_worker(RUN, wid, kind, slots)
    c._handle_alive(key, "SampleKind.PUT")
    return key


def hold(c: Coordinator, wid: str, ids: range, deadline: float, attempt: int = 1) -> None:
    """``wid`` holds attempt ``attempt`` of each eval id, due at ``deadline``."""
    for eid in ids:
        ev = c.sched.open.setdefault(eid, OpenEval(task=_Task(eid), wire=None))
        ev.attempt = attempt
        ev.assigned[attempt] = wid
        c.sched.workers[wid].outstanding[(eid, attempt)] = deadline


def result(c: Coordinator, wid: str, eid: int, attempt: int, now: float) -> None:
    item = {"eval_id": eid, "attempt": attempt, "fitness": 1.0, "terms": {}, "failed": False,
            "reason": "", "t_recv": 0.0, "t_start": 0.0, "t_end": 0.0}
    c._handle_results(P.pack(P.make_eval_result(RUN, CID, wid, [item])), now)


def test_one_stall_holding_many_items_is_one_incident(coord):
    wa = coord.sched.workers["wa.00000001"]
    hold(coord, wa.wid, range(0, 9), deadline=100.0)       # 9 items, one stall
    hold(coord, wa.wid, range(9, 12), deadline=100.5)      # sent a moment later
    coord.sched.check_deadlines(100.2)
    coord.sched.check_deadlines(101.0)
    assert coord.stats.expired == 12
    assert wa.expired_streak == 1 and not wa.quarantined
    assert wa.penalty_until == pytest.approx(101.0 + 5.0)  # min(deadline, 5 s) rest
    assert len(coord.sched.ready) == 12                          # all re-issued


def test_three_incidents_quarantine_and_any_valid_result_lifts_it(coord):
    wa = coord.sched.workers["wa.00000001"]
    for k, t in enumerate((100.0, 120.0, 140.0)):          # three stalls, a deadline apart
        hold(coord, wa.wid, range(10 * k, 10 * k + 5), deadline=t)
        coord.sched.check_deadlines(t + 0.1)
    assert wa.expired_streak == 3 and wa.quarantined
    assert wa.penalty_until == pytest.approx(140.1 + coord.sched.policy.quarantine_s)
    assert wa.free(141.0) == 0
    # a late result for an evaluation that another worker has already done: still valid
    del coord.sched.open[3]
    coord.sched.done_ids.add(3)
    result(coord, wa.wid, 3, 1, now=150.0)
    assert coord.stats.duplicates == 1
    assert not wa.quarantined and wa.expired_streak == 0 and wa.free(150.0) > 0


def test_incidents_are_counted_per_process(coord):
    """Two processes of the same label are two workers: one's stalls never touch the other."""
    join(coord, "wa.00000003")
    old, new = coord.sched.workers["wa.00000001"], coord.sched.workers["wa.00000003"]
    for k, t in enumerate((100.0, 120.0, 140.0)):
        hold(coord, old.wid, range(10 * k, 10 * k + 5), deadline=t)
        coord.sched.check_deadlines(t + 0.1)
    assert old.quarantined and not new.quarantined and new.free(141.0) == new.credits
    coord._handle_alive(P.key_alive_worker(RUN, old.wid, "sim", 4), "SampleKind.DELETE")
    assert "wa.00000001" not in coord.sched.workers and "wa.00000003" in coord.sched.workers


def test_a_leaving_worker_gets_no_new_work_and_its_handed_back_items_are_reissued(coord):
    wa = coord.sched.workers["wa.00000001"]
    hold(coord, wa.wid, range(0, 3), deadline=1e9)
    items = [{"eval_id": e, "attempt": 1, "reason": "worker leaving"} for e in (1, 2)]
    msg = P.make_eval_nack(RUN, CID, wa.wid, items, leaving=True)
    coord._handle_results(P.pack(msg), 10.0)
    assert wa.leaving and wa.free(10.0) == 0
    assert sorted(coord.sched.ready) == [1, 2] and (0, 1) in wa.outstanding
    result(coord, wa.wid, 0, 1, now=11.0)                  # what it finishes still counts
    assert 0 not in coord.sched.open and not wa.outstanding and coord.evolver.told == [0]


class _Log:
    def __init__(self) -> None:
        self.records: list[tuple[str, dict]] = []

    def write(self, topic: str, m: dict) -> None:
        self.records.append((topic, m))

    def topic(self, t: str) -> list[dict]:
        return [m for k, m in self.records if k == t]


class _Session:
    """Collects the requests the coordinator puts: (worker, [(eval_id, attempt)])."""

    def __init__(self) -> None:
        self.sent: list[tuple[str, list[tuple[int, int]]]] = []

    def put(self, key: str, data: bytes, **kw) -> None:
        m = P.decode(data, "eval_req", run=RUN)
        self.sent.append((m["worker"], [(it["eval_id"], it["attempt"]) for it in m["items"]]))


class _Ask(_Evolver):
    """Hands out ``n`` tasks."""

    def __init__(self, n: int) -> None:
        super().__init__()
        self.left = list(range(n))

    def ask(self):
        if not self.left:
            return None
        t = _Task(self.left.pop(0))
        t.seed, t.genome = t.eval_id, _Genome()
        return t


class _Genome:
    def to_wire(self) -> dict:
        return {"subprograms": [{"o": ["DIE"], "a": [0], "p": [[]], "v": [None]}]}


def live_coord(n_tasks: int, *wids: str, slots: int = 1) -> Coordinator:
    c = Coordinator({"experiment": {"name": "t"}}, evolver=_Ask(n_tasks), run=RUN, cid=CID,
                    runtime=RuntimeConfig(deadline_s=10.0, max_attempts=3, depth=1),
                    runlog=_Log())
    c._session, c._block = _Session(), None
    for wid in wids:
        join(c, wid, slots=slots)
    return c


def test_absurd_timings_neither_crash_nor_blow_up_the_depth():
    c = live_coord(4, "wa.00000001")
    c._dispatch(100.0)
    (wid, [(eid, att)]), = c._session.sent
    item = {"eval_id": eid, "attempt": att, "fitness": 1.0, "terms": {}, "failed": False,
            "reason": "", "t_recv": -1e308, "t_start": -1e308, "t_end": 1e308}
    c._handle_results(P.pack(P.make_eval_result(RUN, CID, wid, [item])), 100.5)
    w = c.sched.workers[wid]
    assert c.evolver.told == [eid]
    assert all(map(math.isfinite, (w.ewma_eval, w.ewma_overhead)))
    assert w.ewma_eval <= 0.5 and c.runtime.depth <= w.credits <= c.runtime.max_depth


def test_a_big_answer_is_integrated_in_parts_with_dispatches_between():
    """A worker holding one full batch answers it in one message: the credits its first
    RESULT_CHUNK results free go out before the rest is integrated, so the worker is
    never left waiting for the whole answer's breeding."""
    from sgoce_dist.coordinator.intake import RESULT_CHUNK

    c = Coordinator({"experiment": {"name": "t"}}, evolver=_Ask(200), run=RUN, cid=CID,
                    runtime=RuntimeConfig(depth=64, max_depth=64, batch_max=64, topup=0.25),
                    runlog=_Log())
    c._session, c._block = _Session(), None
    join(c, "wa.00000001", slots=1)
    c._dispatch(100.0)
    (wid, first), = c._session.sent
    assert len(first) == 64
    told_at_send = []
    put = c._session.put

    def spy(key, data, **kw):
        told_at_send.append(len(c.evolver.told))
        put(key, data, **kw)

    c._session.put = spy
    items = [{"eval_id": e, "attempt": a, "fitness": 1.0, "terms": {}, "failed": False,
              "reason": "", "t_recv": 100.1, "t_start": 100.1, "t_end": 100.2}
             for e, a in first]
    c._handle_results(P.pack(P.make_eval_result(RUN, CID, wid, items)), 100.3)
    assert c.evolver.told == [e for e, _ in first]
    # a request after every RESULT_CHUNK results told, each of the credits just freed
    assert told_at_send == list(range(RESULT_CHUNK, 65, RESULT_CHUNK))
    assert [len(i) for _, i in c._session.sent[1:]] == [RESULT_CHUNK] * (64 // RESULT_CHUNK)


def test_a_nacking_worker_is_penalised_and_its_items_go_elsewhere():
    c = live_coord(1, "wa.00000001")
    c._dispatch(100.0)
    (wid, [(eid, att)]), = c._session.sent
    nack = P.make_eval_nack(RUN, CID, wid, [{"eval_id": eid, "attempt": att,
                                             "reason": "cannot build evaluator"}])
    c._handle_results(P.pack(nack), 100.001)
    c._dispatch(100.002)   # alone, the nacker gets no new attempt straight back
    assert len(c._session.sent) == 1 and list(c.sched.ready) == [eid]
    assert not c.log.topic("/failure")
    join(c, "wb.00000002")
    c._dispatch(100.003)   # a newcomer takes it
    assert c._session.sent[-1] == ("wb.00000002", [(eid, att + 1)])


def test_invalid_results_count_as_incidents_and_lead_to_quarantine():
    c = live_coord(3, "wa.00000001", "wb.00000002")
    wa = c.sched.workers["wa.00000001"]
    for k, now in enumerate((100.0, 120.0, 140.0)):
        mine = [(e, a) for w, items in c._session.sent for e, a in items if w == wa.wid]
        if not mine:
            wa.penalty_until = 0.0
            c._dispatch(now)
            mine = [(e, a) for w, items in c._session.sent for e, a in items if w == wa.wid]
        e, a = mine[-1]
        item = {"eval_id": e, "attempt": a, "fitness": math.nan, "terms": {}, "failed": False,
                "reason": "", "t_recv": 0.0, "t_start": 0.0, "t_end": 0.0}
        c._handle_results(P.pack(P.make_eval_result(RUN, CID, wa.wid, [item])), now + 0.1)
        assert wa.expired_streak == k + 1 and wa.free(now + 0.2) == 0
        c._session.sent = [(w, i) for w, i in c._session.sent if w != wa.wid]
    assert wa.quarantined and c.log.topic("/worker")[-1]["event"] == "quarantined"


def test_only_the_admitted_token_removes_a_worker(coord):
    wa = coord.sched.workers["wa.00000001"]
    other = join(coord, wa.wid, slots=7)      # same address, other slots: ignored
    assert coord.sched.workers[wa.wid] is wa and wa.slots == 4
    coord._handle_alive(other, "SampleKind.DELETE")
    assert coord.sched.workers.get(wa.wid) is wa     # withdrawing the ignored token: no effect
    coord._handle_alive(P.key_alive_worker(RUN, wa.wid, "sim", 4), "SampleKind.DELETE")
    assert wa.wid not in coord.sched.workers


def test_rejection_records_are_rate_limited_and_the_summary_has_the_count():
    c = live_coord(0, "wa.00000001")
    items = [{"eval_id": 10_000 + i, "attempt": 1, "reason": "x"} for i in range(P.MAX_ITEMS)]
    c._handle_results(P.pack(P.make_eval_nack(RUN, CID, "wa.00000001", items)), 1.0)
    recs = c.log.topic("/rejection")
    assert c.rejections.counts["unknown_id"] == P.MAX_ITEMS
    assert [r["count"] for r in recs] == [*range(1, 21), 1000, 2000, 3000, 4000]
    assert recs[-1]["total"] == 4000


def test_a_worker_of_a_kind_the_run_does_not_use_is_refused():
    c = Coordinator({"experiment": {"name": "t"}}, evolver=_Evolver(), run=RUN, cid=CID,
                    accept_kinds=("sim",), runlog=_Log())
    join(c, "robot1.00000001", slots=1, kind="robot")
    assert not c.sched.workers and c.log.topic("/rejection")[0]["reason"] == "kind"
