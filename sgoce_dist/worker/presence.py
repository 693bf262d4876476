"""How a worker finds its runs and says what it reaches.

A mixin of :class:`~.node.Worker`. Coordinators' liveliness tokens come in through
Zenoh's thread as ``(COORDINATOR, run, cid, gone)`` inbox items, handled in the main loop:
a worker serving every run declares its own token in a run when that run's first
coordinator appears and withdraws it when the last one is gone. A few seconds after start
the worker says whether it reached anyone and, if not, what to check. Opening the session
is retried with backoff while nothing is reachable. It uses the worker's ``inbox``,
``run``, ``label``, ``wid``, ``kind``, ``slots``, ``connect``, ``listen``, ``parent_pid``,
``leaving``, ``stop_event``, ``_session``, ``_tokens`` and ``_seen_coords``.
"""

from __future__ import annotations

import logging
import os
from typing import Any

from .. import protocol as P

log = logging.getLogger("sgoce.worker")
REACH_CHECK_S = 3.0  # after this, the worker says whether it reached anyone
COORDINATOR = object()  # marks a liveliness change in the inbox (a run name never is it)


class Presence:
    """Coordinators seen, the worker's tokens in their runs, and reachability."""

    def _on_coordinator(self, sample: Any) -> None:
        """A coordinator appeared or left (liveliness): handled in the main loop."""
        try:  # sgoce/<run>/alive/coordinator/<cid>
            parts = str(sample.key_expr).split("/")
            run, cid = parts[1], parts[-1]
            gone = "DELETE" in str(sample.kind).upper()
            self.inbox.put((COORDINATOR, run, cid, gone))
        except Exception:  # noqa: BLE001 (a callback must never raise)
            return

    def _coordinator_seen(self, run: str, cid: str, gone: bool) -> None:
        """Say so, once each; serving every run, join a new run or leave a finished one."""
        if gone:
            self._seen_coords.discard((run, cid))
            log.warning("worker %s: coordinator %s of run %s is gone; waiting for another",
                        self.wid, cid, run)
            if self.run is None and not any(r == run for r, _ in self._seen_coords):
                token = self._tokens.pop(run, None)
                if token is not None:
                    token.undeclare()
                    log.info("worker %s: no coordinator of run %s left; serving %s", self.wid,
                             run, ", ".join(self.runs) or "no run yet")
        elif (run, cid) not in self._seen_coords:
            if self.leaving:  # no new run while leaving
                return
            self._seen_coords.add((run, cid))
            if run not in self._tokens:
                self._declare(run)
            log.info("worker %s: serving run %s for coordinator %s", self.wid, run, cid)

    def _declare(self, run: str) -> None:
        """Declare this worker's liveliness token in ``run`` (coordinators then use it)."""
        self._tokens[run] = self._session.liveliness().declare_token(
            P.key_alive_worker(run, self.wid, self.kind, self.slots))

    def _say_reach(self, session: Any) -> None:
        """A few seconds after start: whether anything is reachable, and what to check."""
        try:
            peers = list(session.info.peers_zid()) + list(session.info.routers_zid())
        except Exception:  # noqa: BLE001
            return
        if not peers and not self.connect:  # listening only: the others connect to us
            log.info("worker %s: nobody connected yet to %s; waiting", self.wid,
                     ", ".join(self.listen or ["(no --listen)"]))
        elif not peers:
            log.warning("worker %s: nothing reachable at %s after %.0f s (is a coordinator "
                        "or router listening there? a firewall?); retrying every second",
                        self.wid, ", ".join(self.connect), REACH_CHECK_S)
        elif not self._seen_coords and self.run is not None:
            log.warning("worker %s: connected, but no coordinator of run %s yet (wrong "
                        "--run? the coordinator prints its run name); waiting", self.wid,
                        self.run)
        elif not self._seen_coords:
            log.warning("worker %s: connected, but no coordinator of any run it may serve "
                        "yet; waiting", self.wid)

    def _open(self, cfg: Any) -> Any:
        """The Zenoh session, retried with backoff (1, 2, 4 ... 10 s; every second for a
        worker started by a coordinator, which listens as soon as it has read or replayed
        its log) while nothing is reachable; None if the worker is stopped meanwhile."""
        import zenoh

        delay = 1.0
        while True:
            try:
                return zenoh.open(cfg)
            except zenoh.ZError as exc:
                if self.stop_event.is_set():
                    return None
                if self.parent_pid and os.getppid() != self.parent_pid:
                    log.warning("worker %s: parent %d gone before anything was reachable, "
                                "exiting", self.label, self.parent_pid)
                    return None
                log.warning("worker %s: nothing reachable at %s (%s); is a coordinator or "
                            "router listening there? retrying in %.0f s", self.label,
                            ", ".join(self.connect or []), str(exc).split(" at ")[0][:200],
                            delay)
                if self.stop_event.wait(delay):
                    return None
                delay = min(1.0 if self.parent_pid else 10.0, 2 * delay)
