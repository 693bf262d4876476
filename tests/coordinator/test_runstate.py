"""The record reducer, on a hand-written stream whose expected state is worked out here."""

from __future__ import annotations

import math

import numpy as np

from sgoce_dist.coordinator.runstate import RunState

HEADER = {"run": "r", "coordinator": "c0", "seed": 1, "budget": 4, "island_base": 2,
          "experiment": {"evolution": {"pop_size": 3, "n_islands": 2}}}


def req(eid: int, isl: int = 0) -> tuple:
    return ("/request", {"eval_id": eid, "attempt": 0, "island": isl, "seed": 10 + eid,
                         "worker": "", "genome": {"g": eid}, "new": True})


def res(eid: int, f: float, worker: str = "wa", isl: int = 0, failed: bool = False) -> tuple:
    return ("/result", {"eval_id": eid, "attempt": 1, "worker": worker, "fitness": f,
                        "terms": {"x": f}, "failed": failed, "reason": "", "t_recv": 0.0,
                        "t_start": 1.0, "t_end": 1.5, "latency": 0.75, "island": isl})


def ev(*events: dict) -> tuple:
    return ("/event", {"events": list(events)})


def put(eid: int, isl: int, slot: int, f: float, typ: str = "init") -> dict:
    return {"type": typ, "eval_id": eid, "island": isl, "slot": slot, "fitness": f}


def fold(records: list[tuple], t0: int = 1000) -> tuple[RunState, list]:
    s, seen = RunState(), []
    for k, (topic, m) in enumerate(records):
        seen += [(h.kind, h.data.get("eval_id")) for h in s.apply(topic, m, t0 + k)]
    return s, seen


def test_counts_rings_champion_and_workers():
    s, seen = fold([
        ("/run", HEADER),
        ("/worker", {"worker": "wa", "event": "joined", "kind": "sim", "slots": 1}),
        req(0), req(1), req(2, isl=1), req(3),
        res(0, 2.0), res(1, 2.0), res(2, -math.inf, isl=1, failed=True),
        ev(put(0, 0, 0, 2.0), put(1, 0, 1, 2.0), put(2, 1, 0, -math.inf)),
        ("/worker", {"worker": "wa", "event": "deadline", "eval_id": 3, "attempt": 1}),
        ("/dispatch", {"worker": "wb", "deadline": 0.0, "items": [[3, 2]]}),
        res(3, 5.0, worker="wb"),
        ev(put(3, 0, 1, 1.0, typ="discard")),
        ("/worker", {"worker": "wa", "event": "left", "in_flight": 0}),
    ])
    assert (s.n_islands, s.pop_size, s.island_base) == (2, 3, 2)
    assert (s.requested, s.results, s.failed_results, s.integrated, s.retries) == (4, 4, 1, 4, 1)
    assert np.array_equal(s.rings()[0], [2.0, 2.0, np.nan], equal_nan=True)  # slot 2 empty
    assert np.array_equal(s.rings()[1], [-np.inf, np.nan, np.nan], equal_nan=True)
    # earliest on ties: eval 1 (2.0) is not a new champion; a discarded 5.0 never is one
    assert seen == [("champion", 0)] and s.best == 2.0
    assert s.champion == {"genome": {"g": 0}, "seed": 10, "island": 2, "terms": {"x": 2.0},
                          "logged_fitness": 2.0, "worker": "wa", "eval_id": 0,
                          "fitness": 2.0, "evaluations": 1, "event": 1, "t": 1000 + 9}
    wa = s.workers["wa"]
    assert (wa.results, wa.failed, wa.deadlines, wa.alive) == (3, 1, 1, False)
    assert wa.events == ["joined", "left"] and wa.eval_s == 1.5 and wa.latency_s == 2.25
    assert s.islands[0].best == 5.0 and s.islands[1].failed == 1   # results, not the ring
    assert not s.pending    # every genome let go once its evaluation was integrated


def test_rejections_keep_running_counts_until_the_summary_gives_exact_ones():
    s, _ = fold([("/rejection", {"source": "x", "reason": "unknown_id", "detail": "",
                                 "count": 1, "total": 1}),
                 ("/rejection", {"source": "x", "reason": "unknown_id", "detail": "",
                                 "count": 1000, "total": 1003}),   # after rate limiting
                 ("/rejection", {"source": "x", "reason": "malformed", "detail": "",
                                 "count": 1, "total": 1004})])
    assert s.rejections == {"unknown_id": 1000, "malformed": 1} and s.rejections_total == 1004
    s.apply("/summary", {"rejections": {"unknown_id": 4096, "malformed": 2}}, 9)
    assert s.rejections == {"unknown_id": 4096, "malformed": 2} and s.rejections_total == 4098


def test_an_external_immigrant_can_beat_the_best_and_a_failure_frees_its_request():
    s, seen = fold([("/run", HEADER), req(0), res(0, 1.0), ev(put(0, 0, 2, 1.0)),
                    ev({"type": "migrate", "source": "external", "island_to": 1,
                        "slot_to": 2, "fitness": 7.0}),
                    req(1), ("/failure", {"eval_id": 1, "attempts": 3, "reason": "x"})])
    assert [k for k, _ in seen] == ["champion", "immigrant_best"] and s.best == 7.0
    assert s.rings()[1][2] == 7.0 and s.migrations == {"external": 1}
    assert s.failures == 1 and not s.pending


def test_a_resumed_logs_older_prefix_moves_the_start_back():
    s = RunState()
    s.apply("/run", HEADER, 5_000)
    s.apply("/result", res(0, 1.0)[1], 1_000)   # copied with its original time
    assert (s.first_ns, s.last_ns) == (1_000, 5_000)
