"""Which evaluation goes to which worker, and what happens when an attempt is lost.

No Zenoh, no log file and no clock of its own: every method that depends on time takes
``now`` (monotonic seconds), the wall clock that request deadlines are stamped with is
injected (``wall``), and what the scheduler decides leaves through three callbacks:
``emit(topic, record)`` for log records, ``reject(rejection, source)`` for refused
messages and ``finish(outcome)`` for an evaluation that is over (accepted result, or given
up). The coordinator wires them to its log and its Evolver; the tests to lists
(``tests/coordinator/test_scheduler.py``).

- **Credits** (:mod:`.workers`): a worker holds at most ``slots * d`` attempts; each
  :meth:`Scheduler.assign` fills free credits, re-issued attempts first, in fair shares
  per worker, at most ``batch_max`` items per worker and call. A busy worker is topped
  up once ``topup`` of its credits are free (never so late that a slot would wait).
- **Faults**: an attempt whose worker left, whose deadline passed, that was nacked or
  answered with an invalid result is re-issued (attempt + 1) up to ``max_attempts``;
  then the evaluation is over, failed. Deadlines, nacks and invalid results are
  incidents of their worker (rest, then quarantine: :func:`.workers.record_incident`).
- **First valid result wins**: a late result of an earlier attempt is accepted while the
  evaluation is still open; one for a finished evaluation is dropped (``/dropped``);
  one claiming an attempt not assigned to its sender is rejected.
"""

from __future__ import annotations

import logging
import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from .. import protocol as P
from .settings import DEFAULTS, RuntimeConfig
from .workers import (
    HealthPolicy,
    WorkerState,
    adapt_depth,
    new_worker,
    record_incident,
    record_valid,
)

log = logging.getLogger("sgoce.coordinator")


@dataclass
class OpenEval:
    """An evaluation asked of the Evolver and not yet over."""

    task: Any
    wire: P.Packed                         # the genome's msgpack form, packed once
    attempt: int = 0                       # last attempt issued
    assigned: dict[int, str] = field(default_factory=dict)   # attempt -> worker id
    sent: dict[int, float] = field(default_factory=dict)      # attempt -> monotonic send time
    first_sent: float | None = None         # monotonic time of attempt 1


@dataclass(frozen=True)
class Outcome:
    """An evaluation that is over: ``record`` is the accepted ``/result`` record, or None
    when it was given up after ``max_attempts`` (``reason`` says why)."""

    eval_id: int
    task: Any
    record: dict | None
    reason: str = ""


@dataclass
class Stats:
    integrated: int = 0
    failures: int = 0
    reissued: int = 0
    duplicates: int = 0
    late_accepted: int = 0
    expired: int = 0
    nacks: int = 0
    requests: int = 0
    messages_out: int = 0


def _nothing(*_a: Any) -> None:
    return None


class Scheduler:
    """The credit scheduler and its fault rules (module docstring)."""

    def __init__(self, cfg: RuntimeConfig = DEFAULTS, *, name: str = "c0",
                 emit: Callable[[str, dict], None] = _nothing,
                 reject: Callable[[P.Rejection, str], None] = _nothing,
                 finish: Callable[[Outcome], None] = _nothing,
                 wall: Callable[[], float] = time.time) -> None:
        self.cfg, self.name = cfg, name
        self.policy = HealthPolicy(deadline_s=cfg.deadline_s, depth=cfg.depth,
                                   max_depth=max(cfg.depth, cfg.max_depth))
        self.emit, self.reject, self.finish, self.wall = emit, reject, finish, wall
        self.workers: dict[str, WorkerState] = {}
        self.open: dict[int, OpenEval] = {}
        self.done_ids: set[int] = set()
        self.ready: deque[int] = deque()       # eval ids waiting for a worker
        self.stats = Stats()

    # ------------------------------------------------------------ evaluations
    def add(self, task: Any) -> None:
        """A new evaluation (``task.eval_id``, ``task.genome``, ``task.seed``) to issue."""
        g = task.genome   # a Genome's bytes are cached; any other object packs its wire form
        packed = g.packed if hasattr(g, "packed") else P.pack(g.to_wire())
        self.open[task.eval_id] = OpenEval(task=task, wire=P.Packed(packed))
        self.ready.append(task.eval_id)

    def in_flight(self) -> int:
        return sum(len(w.outstanding) for w in self.workers.values())

    def _over(self, eid: int, ev: OpenEval, record: dict | None, reason: str = "") -> None:
        del self.open[eid]
        self.done_ids.add(eid)
        self.finish(Outcome(eid, ev.task, record, reason))

    def _reissue(self, eid: int, why: str) -> None:
        ev = self.open.get(eid)
        if ev is None:
            return
        if ev.attempt >= self.cfg.max_attempts:
            reason = f"gave up after {ev.attempt} attempts; last: {why}"
            log.warning("coordinator %s: eval %d failed: %s", self.name, eid, reason)
            self.emit("/failure", {"eval_id": eid, "attempts": ev.attempt, "reason": reason})
            self._over(eid, ev, None, reason)
            return
        self.stats.reissued += 1
        self.ready.appendleft(eid)

    def _release(self, wid: str, eid: int, att: int) -> bool:
        w = self.workers.get(wid)
        return w is not None and w.outstanding.pop((eid, att), None) is not None

    # ------------------------------------------------------------ membership
    def join(self, tok: P.WorkerToken, key: str = "") -> None:
        """A worker's liveliness token appeared (a live worker of that id is kept)."""
        w = self.workers.get(tok.wid)
        if w is not None and w.alive:
            return
        self.workers[tok.wid] = new_worker(tok.wid, tok.kind, tok.slots, key, self.policy)
        log.info("coordinator %s: worker %s joined (%s, %d slots)", self.name, tok.wid,
                 tok.kind, tok.slots)
        self.emit("/worker", {"worker": tok.wid, "event": "joined", "kind": tok.kind,
                              "slots": tok.slots})

    def withdraw(self, key: str) -> bool:
        """A liveliness token vanished: only the one a worker was admitted with removes
        it (a refused token, or a second process's under the same id, changes nothing)."""
        w = next((w for w in self.workers.values() if w.token == key), None)
        if w is None:
            return False
        self.leave(w.wid)
        return True

    def leave(self, wid: str) -> None:
        """``wid`` is gone: its attempts in flight are re-issued."""
        w = self.workers.pop(wid, None)
        if w is None:
            return
        w.alive = False
        lost = sorted(w.outstanding)
        log.warning("coordinator %s: worker %s left with %d evaluations in flight", self.name,
                    wid, len(lost))
        self.emit("/worker", {"worker": wid, "event": "left", "in_flight": len(lost)})
        for eid, att in lost:
            ev = self.open.get(eid)
            if ev is not None and ev.attempt == att:
                self._reissue(eid, f"worker {wid} vanished")

    # ------------------------------------------------------------ worker health
    def _cleared(self, w: WorkerState) -> None:
        """A valid result from ``w``: its incidents are forgiven, quarantine lifted."""
        if record_valid(w):
            log.info("coordinator %s: worker %s answers again: quarantine lifted", self.name,
                     w.wid)
            self.emit("/worker", {"worker": w.wid, "event": "released"})

    def _incident(self, w: WorkerState, now: float, what: str) -> None:
        """``w`` lost an attempt (deadline passed, nack, invalid result); a new quarantine
        is logged."""
        others = any(o is not w and o.alive and o.penalty_until <= now
                     for o in self.workers.values())
        if record_incident(w, others, now, self.policy):
            log.warning("coordinator %s: worker %s quarantined for %.0f s after %d "
                        "incidents (last: %s)", self.name, w.wid, self.policy.quarantine_s,
                        w.expired_streak, what)
            self.emit("/worker", {"worker": w.wid, "event": "quarantined"})

    def check_deadlines(self, now: float) -> None:
        """Expire attempts past their deadline (each an incident of its worker) and
        re-issue them."""
        for w in list(self.workers.values()):
            expired = [k for k, dl in w.outstanding.items() if dl < now]
            for eid, att in expired:
                del w.outstanding[(eid, att)]
                self.stats.expired += 1
                self._incident(w, now, "deadline")
                self.emit("/worker", {"worker": w.wid, "event": "deadline", "eval_id": eid,
                                      "attempt": att})
                ev = self.open.get(eid)
                if ev is not None and ev.attempt == att:
                    self._reissue(eid, f"deadline passed on {w.wid}")

    # ------------------------------------------------------------ answers
    def on_nack(self, msg: dict, now: float) -> None:
        """A decoded ``eval_nack``: the items go back to the queue; the worker's incident
        unless it said it is leaving (then it gets no new work)."""
        wid = msg["worker"]
        w = self.workers.get(wid)
        if msg.get("leaving") and w is not None and not w.leaving:
            w.leaving = True
            log.info("coordinator %s: worker %s is leaving", self.name, wid)
            self.emit("/worker", {"worker": wid, "event": "leaving",
                                  "in_flight": len(w.outstanding)})
        for it in msg["items"]:
            eid, att = it["eval_id"], it["attempt"]
            ev = self.open.get(eid)
            if ev is None or ev.assigned.get(att) != wid:
                if eid not in self.done_ids:
                    self.reject(P.Rejection("unknown_id", f"nack for eval {eid} attempt "
                                            f"{att}, not assigned to {wid}"), wid)
                continue
            self.stats.nacks += 1
            if w is not None and not msg.get("leaving"):
                self._incident(w, now, "nack")
            if self._release(wid, eid, att) and ev.attempt == att:
                self._reissue(eid, f"nack from {wid}: {it['reason']}")

    def on_results(self, msg: dict, now: float) -> None:
        """A decoded ``eval_res``: each valid item for an open evaluation, assigned to its
        sender, is over (``finish``); the rest are rejected or dropped."""
        wid = msg["worker"]
        w = self.workers.get(wid)
        for it in msg["items"]:
            bad = P.check_result_item(it)
            eid, att = it.get("eval_id"), it.get("attempt")
            if not isinstance(eid, int) or not isinstance(att, int):
                self.reject(bad or P.Rejection("wrong_type", "ids"), wid)
                continue
            ev = self.open.get(eid)
            if bad is not None:
                # invalid (NaN, wrong types...): never reaches the population; if it was a
                # live assignment of this worker, re-issue now rather than at the deadline
                self.reject(bad, wid)
                if (ev is not None and ev.assigned.get(att) == wid
                        and self._release(wid, eid, att) and ev.attempt == att):
                    if w is not None:
                        self._incident(w, now, "invalid result")
                    self._reissue(eid, f"invalid result from {wid}: {bad.reason}")
                continue
            if ev is None:
                if eid in self.done_ids:
                    self.stats.duplicates += 1
                    self._release(wid, eid, att)
                    if w is not None:
                        self._cleared(w)  # a valid result, even late: it works again
                    self.emit("/dropped", {"eval_id": eid, "attempt": att, "worker": wid,
                                           "why": "duplicate"})
                else:
                    self.reject(P.Rejection("unknown_id", f"eval {eid} was never issued"), wid)
                continue
            if ev.assigned.get(att) != wid:
                self.reject(P.Rejection("unassigned", f"eval {eid} attempt {att} was not "
                                        f"assigned to {wid}"), wid)
                continue
            self._accept(ev, it, wid, w, now)

    def _accept(self, ev: OpenEval, it: dict, wid: str, w: WorkerState | None,
                now: float) -> None:
        eid, att = it["eval_id"], it["attempt"]
        for a, aw in ev.assigned.items():
            self._release(aw, eid, a)
        if att < ev.attempt:
            self.stats.late_accepted += 1
        if w is not None:
            w.n_results += 1
            self._cleared(w)
            sent = ev.sent.get(att)
            if sent is not None:
                adapt_depth(w, now - sent, it["t_recv"], it["t_start"], it["t_end"],
                            self.policy)
        first = ev.first_sent if ev.first_sent is not None else now  # set: it was assigned
        rec = {"eval_id": eid, "attempt": att, "worker": wid, "fitness": float(it["fitness"]),
               "terms": it["terms"], "failed": it["failed"], "reason": it["reason"],
               "t_recv": it["t_recv"], "t_start": it["t_start"], "t_end": it["t_end"],
               "latency": now - first, "island": int(getattr(ev.task, "island", 0))}
        self.emit("/result", rec)
        self._over(eid, ev, rec)

    # ------------------------------------------------------------ dispatch
    def free_credits(self, now: float) -> int:
        """Attempts the workers can take now. With work waiting and every live worker in
        quarantine, the quarantine is lifted: better a suspect than nobody."""
        free = sum(max(0, w.free(now)) for w in self.workers.values())
        if free == 0:
            alive = [w for w in self.workers.values() if w.alive]
            if self.ready and alive and all(w.quarantined for w in alive):
                for w in alive:
                    w.penalty_until = 0.0
                    w.quarantined = False
        return free

    def assign(self, now: float) -> dict[str, list[dict]]:
        """Hand queued attempts to workers with free credits, a fair share per worker
        per round; returns each worker's request items (its batch)."""
        topup = self.cfg.topup
        live = sorted((w for w in self.workers.values() if w.wants(now, topup) > 0),
                      key=lambda w: -w.free(now))
        batches: dict[str, list[dict]] = {}
        if not live or not self.ready:
            return batches
        deadline_wall = self.wall() + self.cfg.deadline_s
        progressed = True
        while self.ready and progressed:
            progressed = False
            for w in live:
                n = min(w.free(now), self.cfg.batch_max - len(batches.get(w.wid, ())))
                if n <= 0:
                    continue
                share = max(1, min(n, math.ceil(len(self.ready) / len(live))))
                for _ in range(share):
                    if not self.ready:
                        break
                    eid = self.ready.popleft()
                    ev = self.open.get(eid)
                    if ev is None:
                        continue
                    ev.attempt += 1
                    ev.assigned[ev.attempt] = w.wid
                    ev.sent[ev.attempt] = now
                    if ev.first_sent is None:
                        ev.first_sent = now
                    w.outstanding[(eid, ev.attempt)] = now + self.cfg.deadline_s
                    batches.setdefault(w.wid, []).append(
                        {"eval_id": eid, "attempt": ev.attempt, "seed": int(ev.task.seed),
                         "deadline": deadline_wall, "genome": ev.wire})
                    progressed = True
        for items in batches.values():
            self.stats.requests += len(items)
            self.stats.messages_out += 1
        return batches
