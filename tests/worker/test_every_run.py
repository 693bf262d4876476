"""A worker started without ``--run`` serves every run whose coordinator it sees, and takes
a request only for a run it serves, on that run's own key (the two-run process test is in
``tests/coordinator/test_router.py``)."""

from __future__ import annotations

from sgoce_dist import protocol as P
from sgoce_dist.worker.node import COORDINATOR, Worker


def test_a_request_is_taken_only_for_a_served_run_on_its_own_key():
    w = Worker(wid="w")  # serving every run, none seen yet
    w.wid = "w.00000001"
    item = {"eval_id": 1, "attempt": 1, "seed": 1, "deadline": 4e9,
            "genome": {"subprograms": []}}
    req = P.make_eval_request("ra", "c0", w.wid, "0" * 32, [item])
    w._handle(("ra", P.pack(req)))  # no coordinator of run ra seen: not ours (yet)
    w._handle(("rb", P.pack(req)))  # came on run rb's key but names run ra
    w._handle(("coordinator", P.pack(req)))  # a run named "coordinator" is just a run
    assert w.rejections.as_dict() == {"wrong_run": 3}
    w._session = FakeSession()
    w._handle((COORDINATOR, "ra", "c0", False))  # a coordinator of run ra appears
    assert w.runs == ["ra"] and w._session.tokens == [P.key_alive_worker("ra", w.wid, "sim", 1)]
    w._handle(("ra", P.pack(req)))  # now taken: no config to be had, so nacked to ra's c0
    dest, kind, item = w.outbox.get_nowait()
    assert dest == ("ra", "c0") and kind == "nack" and "unavailable" in item["reason"]
    w._handle((COORDINATOR, "ra", "c0", True))  # its last coordinator left
    assert w.runs == [] and w._session.undeclared == 1


class FakeSession:
    """What ``Worker`` asks of a Zenoh session here: tokens and config queries."""

    def __init__(self) -> None:
        self.tokens: list[str] = []
        self.undeclared = 0

    def liveliness(self):
        return self

    def declare_token(self, key: str):
        self.tokens.append(key)
        session = self

        class Token:
            def undeclare(self) -> None:
                session.undeclared += 1

        return Token()

    def get(self, key: str, timeout: float):
        return []
