"""A worker's graceful leave.

A mixin of :class:`~.node.Worker`: on ``stop()`` the worker hands back (nacks marked
``leaving``) what has not started, tells every coordinator that sent it work to send
nothing more, lets the running evaluations finish for up to ``drain_s``, and nacks what is
still running then. It uses the worker's ``inbox``, ``wid``, ``drain_s``, ``leaving``,
``abort_event``, ``_session``, ``_block``, ``_lock``, ``_running``, ``_coords`` and its
``_handle``, ``_nack`` and ``_flush``.
"""

from __future__ import annotations

import logging
import queue
import time

from .. import protocol as P

log = logging.getLogger("sgoce.worker")
LEAVE_GRACE_S = 0.3  # a leaving worker keeps its token this long after its notices


class Leaving:
    """Hand back what waits, let the rest finish (bounded)."""

    def _hand_back(self, started_too: bool) -> int:
        """Nack (leaving) the chunks not yet started, and with ``started_too`` the rest."""
        with self._lock:
            held = list(self._running.items())
        n = 0
        for fut, (coord, chunk) in held:
            if fut.cancel() or started_too:
                with self._lock:
                    if self._running.pop(fut, None) is None:
                        continue  # finished meanwhile: its results are on their way
                reason = "worker leaving" if not started_too else \
                    f"worker leaving: not finished within {self.drain_s:g} s"
                self._nack(coord, chunk, reason, leaving=True)
                n += len(chunk)
        return n

    def _drain(self) -> None:
        """The graceful leave: hand back what waits, let the rest finish (bounded)."""
        self.leaving = True
        queued = self._hand_back(started_too=False)
        for run, coord in sorted(self._coords):  # "send me nothing more", even if idle
            try:
                self._session.put(P.key_results(run, coord), P.pack(P.make_eval_nack(
                    run, coord, self.wid, [], leaving=True)), congestion_control=self._block)
            except Exception as e:
                log.warning("worker %s: cannot tell %s it leaves: %s", self.wid, coord, e)
        with self._lock:
            running = sum(len(c) for _, c in self._running.values())
        log.info("worker %s leaving: %d evaluations handed back, %d running (up to %g s)",
                 self.wid, queued, running, self.drain_s)
        end = time.monotonic() + self.drain_s
        # Stay at least LEAVE_GRACE_S: the token's deletion can overtake the "leaving"
        # notice through a router, and the coordinator would see a departure, not a leave.
        grace = time.monotonic() + LEAVE_GRACE_S
        while not self.abort_event.is_set() and time.monotonic() < end:
            with self._lock:
                if not self._running and time.monotonic() >= grace:
                    break
            try:
                data = self.inbox.get(timeout=0.1)
            except queue.Empty:
                data = None
            if data is not None:
                self._handle(data)  # nacked: leaving
            self._flush()
        self._hand_back(started_too=True)
        self._flush()
