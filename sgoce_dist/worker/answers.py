"""What a worker sends back: results and nacks, batched per coordinator, and the
evaluations it drops unanswered once their deadline has passed.

A mixin of :class:`~.node.Worker`; it uses the worker's ``wid``, ``outbox``, ``_lock``,
``_running``, ``_session``, ``_block``, ``dropped``, ``n_done`` and ``_wake``.
"""

from __future__ import annotations

import logging
import queue
import time
from concurrent.futures import Future
from typing import Any

from .. import protocol as P

log = logging.getLogger("sgoce.worker")


class Answers:
    @staticmethod
    def _timed(ev: Any, genomes: list, seeds: list, deadline: float) -> tuple:
        t0 = time.time()
        if t0 > deadline:  # waited in the queue past its deadline: nobody waits for it
            return None, t0, t0
        rs = ev(genomes, seeds)
        return rs, t0, time.time()

    def _live(self, items: list[dict], now: float) -> list[dict]:
        """The items whose deadline has not passed (the others are dropped, see
        :meth:`_expired`)."""
        live = [it for it in items if it["deadline"] >= now]
        if len(live) < len(items):
            self._expired([it for it in items if it["deadline"] < now], now)
        return live

    def _expired(self, items: list[dict], now: float) -> None:
        """Drop evaluations past their deadline without evaluating or answering them:
        the coordinator has already re-issued them (a late answer would only be
        discarded). Deadlines are the coordinator's wall clock, so a worker whose clock
        runs ahead drops work it could still have done: the warning says by how much."""
        self.dropped += len(items)
        late = now - min(it["deadline"] for it in items)
        log.warning("worker %s: dropped %d evaluations %.1f s past their deadline (%d so "
                    "far; if this repeats, check that this machine's clock agrees with the "
                    "coordinator's)", self.wid, len(items), late, self.dropped)

    def _pool_done(self, coord: tuple[str, str], chunk: list[dict], t_recv: float):
        def cb(fut: Future) -> None:
            if fut.cancelled():  # _hand_back cancelled it (and nacks it)
                return
            with self._lock:
                held = self._running.pop(fut, None)
            if held is None:  # handed back after the drain: its result comes too late
                self._wake()
                return
            try:
                rs, t0, t1 = fut.result()
            except Exception as e:  # a crashed pool process: report, coordinator decides
                self._nack(coord, chunk, f"pool error: {e}"[:500])
                self._wake()
                return
            if rs is None:  # started after its deadline
                self._expired(chunk, t0)
                self._wake()
                return
            for it, r in zip(chunk, rs, strict=True):
                self._emit(coord, it["eval_id"], it["attempt"], r, t_recv, t0, t1)
            self._wake()
        return cb

    def _emit(self, coord: tuple[str, str], eid: int, att: int, r: dict, t_recv: float,
              t0: float, t1: float) -> None:
        item = {"eval_id": eid, "attempt": att, "fitness": r["fitness"], "terms": r["terms"],
                "failed": r["failed"], "reason": r["reason"],
                "t_recv": t_recv, "t_start": t0, "t_end": t1}
        for k in ("trace", "info"):  # optional (protocol 1.2): a robot's own record
            if k in r:
                item[k] = r[k]
        self.outbox.put((coord, "res", item))

    def _nack(self, coord: tuple[str, str], items: list[dict], reason: str,
              leaving: bool = False) -> None:
        log.warning("worker %s: nack %d evaluations: %s", self.wid, len(items), reason)
        for it in items:
            self.outbox.put((coord, "nack" if not leaving else "leave",
                             {"eval_id": it["eval_id"], "attempt": it["attempt"],
                              "reason": reason}))

    def _flush(self) -> None:
        batches: dict[tuple[tuple[str, str], str], list[dict]] = {}
        while True:
            try:
                coord, k, item = self.outbox.get_nowait()
            except queue.Empty:
                break
            batches.setdefault((coord, k), []).append(item)
        for ((run, coord), k), items in batches.items():
            for i in range(0, len(items), P.MAX_ITEMS):
                chunk = items[i:i + P.MAX_ITEMS]
                if k == "res":
                    self.n_done += len(chunk)
                    m = P.make_eval_result(run, coord, self.wid, chunk)
                else:
                    m = P.make_eval_nack(run, coord, self.wid, chunk,
                                         leaving=k == "leave")
                try:
                    self._session.put(P.key_results(run, coord), P.pack(m),
                                      congestion_control=self._block)
                except Exception as e:
                    log.warning("worker %s: cannot send results: %s", self.wid, e)
