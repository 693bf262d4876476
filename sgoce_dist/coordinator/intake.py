"""What comes in: worker tokens, results and refusals, turned into scheduler and Evolver
calls.

A mixin of :class:`~.node.Coordinator`, called from its main loop only (Zenoh callbacks
just queue raw bytes in ``inbox``). It uses the coordinator's ``evolver``, ``sched``,
``stats``, ``log``, ``robots``, ``rejections``, ``run``, ``cid``, ``result_cls``,
``accept_kinds``, ``stop_event`` and its ``_dispatch``, ``_maybe_emigrate`` and
``_handle_migrants``.
"""

from __future__ import annotations

import logging
import math
import queue
import time
from typing import Any

from .. import protocol as P
from .replay import result_obj
from .scheduler import Outcome

log = logging.getLogger("sgoce.coordinator")

REJECTIONS_LOGGED = 20  # /rejection records per reason before only every 1000th is logged
RESULT_CHUNK = 16       # results integrated between two dispatches (see _handle_results)
INBOX_BATCH = 512       # inbox items handled before the loop checks deadlines and the log


class Intake:
    def _drain_inbox(self, now: float) -> float:
        """Handle what the callbacks queued: wait up to 10 ms for the first item, then
        take up to :data:`INBOX_BATCH` without waiting; returns the time of the last."""
        try:
            item = self.inbox.get(timeout=0.01)
        except queue.Empty:
            return now
        for k in range(INBOX_BATCH):
            if k:
                try:
                    item = self.inbox.get_nowait()
                except queue.Empty:
                    break
            now = time.monotonic()
            if item[0] == "res":
                self._handle_results(item[1], now)
            elif item[0] == "alive":
                self._handle_alive(item[1], item[2])
            elif item[0] == "mig":
                self._handle_migrants(item[1])
        return now

    # ============================================================ state changes
    def _reject(self, rej: P.Rejection, source: str) -> None:
        """Count a refused message; log a ``/rejection`` record for the first
        :data:`REJECTIONS_LOGGED` of each reason and every 1000th after (``count``: that
        reason's running count, ``total``: all reasons'), so that a hostile peer cannot
        flood the log."""
        self.rejections.add(rej, source)
        n = self.rejections.counts[rej.reason]
        if self.log and (n <= REJECTIONS_LOGGED or n % 1000 == 0):
            self.log.write("/rejection", {"source": source, "reason": rej.reason,
                                          "detail": rej.detail, "count": n,
                                          "total": self.rejections.total})

    def _tell(self, eid: int, result: Any, replaying: bool = False) -> list:
        events = self.evolver.tell(eid, result)
        self._count_told(eid, result.failed, result.fitness)
        if not replaying:
            if events:
                self._handle_events(eid, events)
            self._maybe_emigrate()
        return events

    def _count_told(self, eid: int, failed: bool, fitness: float) -> None:
        """An evaluation the Evolver has been told (now, or in a restored snapshot)."""
        self.sched.done_ids.add(eid)
        self.stats.integrated += 1
        if failed:
            self.stats.failures += 1
        elif fitness > self.best:
            self.best = fitness

    def _handle_events(self, eid: int, events: list) -> None:
        if self.log and events:
            self._events.extend(events)

    def _flush_events(self) -> None:
        if self._events and self.log:
            self.log.write("/event", {"events": self._events})
        self._events = []

    def _offspring_integrated(self) -> int:
        n = getattr(self.evolver, "offspring_integrated", None)
        return int(n) if n is not None else self.stats.integrated

    def _record(self, topic: str, rec: dict) -> None:
        if self.log:
            self.log.write(topic, rec)

    def _finish(self, out: Outcome) -> None:
        """An evaluation is over (the scheduler's decision): tell the Evolver."""
        rec = out.record
        if rec is None:
            self._tell(out.eval_id, result_obj(self.result_cls, -math.inf, {}, True,
                                                out.reason))
            return
        self._count_failure(rec)
        if self.robots is not None:
            self.robots.offer(out.eval_id, out.task.genome.to_wire(), out.task.seed, rec)
        self._tell(out.eval_id, result_obj(self.result_cls, rec["fitness"],
                                            dict(rec["terms"]), rec["failed"], rec["reason"]))

    def _worker_joined(self, tok: P.WorkerToken, key: str = "") -> None:
        if tok.kind == "robot" and self.robots is not None:
            self.robots.joined(tok, key)  # chosen evaluations only, never the population's
            return
        w = self.sched.workers.get(tok.wid)
        if w is not None and w.alive:
            return
        if self.accept_kinds is not None and tok.kind not in self.accept_kinds:
            self._reject(P.Rejection("kind", f"worker {tok.wid} of kind {tok.kind} not used"),
                         tok.wid)
            return
        self.sched.join(tok, key)

    # ============================================================ inbox handling
    def _handle_alive(self, key: str, kind: str) -> None:
        if "DELETE" in kind.upper():
            # only the token a worker was admitted with removes it: withdrawing another
            # (a refused one, a second process's) under the same id changes nothing
            if not self.sched.withdraw(key) and self.robots is not None:
                self.robots.left(key)
            return
        tok = P.parse_worker_token(self.run, key)
        if not isinstance(tok, P.WorkerToken):
            self._reject(tok, key)
            return
        self._worker_joined(tok, key)

    def _handle_results(self, data: bytes, now: float) -> None:
        msg = P.decode(data, ("eval_res", "eval_nack"), run=self.run)
        if not msg:
            self._reject(msg, "results")
            return
        wid = msg["worker"]
        if msg["coord"] != self.cid:
            self._reject(P.Rejection("wrong_coordinator", f"for {msg['coord']}"), wid)
            return
        if self.robots is not None and self.robots.handle(msg):
            return
        if msg["t"] == "eval_nack":
            self.sched.on_nack(msg, now)
            return
        # integrated in parts of RESULT_CHUNK, dispatching after each: the credits the
        # first results free go out at once, so the worker evaluates while the rest is
        # integrated (else a worker holding one batch waits for the whole answer's
        # breeding, and answers queued behind it for theirs)
        items = msg["items"]
        for k in range(0, len(items), RESULT_CHUNK):
            part = msg if len(items) <= RESULT_CHUNK else \
                {**msg, "items": items[k:k + RESULT_CHUNK]}
            self.sched.on_results(part, now)
            self._dispatch(now)

    def _count_failure(self, rec: dict) -> None:
        """Stop the run when its first ``fail_fast`` results all failed (a fresh run)."""
        self._n_res += 1
        if rec["failed"]:
            self._n_failed += 1
            self._first_failure = self._first_failure or rec["reason"]
        if (self.fail_fast and self._n_res == self.fail_fast
                and self._n_failed == self._n_res and not self._integrated_at_start):
            self.all_failed = (f"all of the first {self._n_res} evaluations failed; the first "
                               f"said: {self._first_failure}")
            log.error("coordinator %s: %s: stopping", self.cid, self.all_failed)
            self.stop_event.set()
