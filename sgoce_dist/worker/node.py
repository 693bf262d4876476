"""The stateless evaluation worker.

Identity: a worker is a process. Its address ``wid`` is its label (``--id``, default
``w-<host>-<pid>``) plus ``.`` and the first 8 hex digits of its Zenoh session id, so two
processes started with the same ``--id`` are two workers, and a token that vanishes (a
killed or hung process's lease) only ever removes the process that held it.

Runs: a worker started with a run name serves that run; without one it serves every run
it can see (and is authorised for): each time a coordinator of a new run appears it
declares its token in that run, and withdraws it when the run's last coordinator is gone.
Its slots are shared by all the runs it serves: each coordinator keeps at most its
credits (slots x depth) in flight at the worker, and the worker takes requests first come,
first served, so runs that keep it busy share it about equally.

A worker subscribes to ``sgoce/<run>/worker/<wid>/eval`` (``<run>`` = ``*`` when it serves
every run), then declares its liveliness token
(``alive/worker/<wid>/<kind>/<slots>/<version>``), so a coordinator that sees the token
can already reach it. A request is taken only if the run in its message is the run in the
key it came on (what an ACL authorised) and one the worker serves. Each request message
carries one or more evaluations (``items``) and names the experiment config by content
hash; a config not yet cached is fetched once from ``sgoce/<run>/config/<hash>`` and its
hash checked. Results are sent, batched, to ``sgoce/<run>/results/<coord>`` with eval
id, attempt, worker id and timings.

An evaluation whose deadline (the coordinator's wall clock, in the request) has passed
when it arrives or when its batch would start is dropped unanswered: the coordinator has
already re-issued it.

Zenoh callbacks only enqueue bytes; decoding, config fetches and dispatch happen in the
worker's main loop; evaluations run inline (``null`` evaluator), in threads (``sleep``,
or evaluators that release the GIL) or in a spawned process pool (CPU-bound kinds).
Malformed messages are counted and logged (``RejectionCounter``), never fatal.

Leaving (``stop()``: SIGTERM / SIGINT): the worker hands back at once, as a nack marked
``leaving``, every evaluation it holds that has not started and every request that
arrives afterwards (the coordinator re-issues them elsewhere and sends it nothing more),
lets the running ones finish for up to ``drain_s`` (default 10 s) and sends their
results, nacks what is still running then, and exits. A second ``stop()`` (a second
signal) exits at once; the coordinator re-issues what was lost when the token vanishes.
"""

from __future__ import annotations

import logging
import os
import queue
import socket
import threading
import time
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from typing import Any

from .. import protocol as P
from .answers import Answers
from .configs import Configs
from .evaluators import make_batch_evaluator, pool_evaluate
from .leave import Leaving
from .presence import COORDINATOR, REACH_CHECK_S, Presence

log = logging.getLogger("sgoce.worker")
LABEL_MAX = 55  # --id length: the address adds "." and 8 hex digits (ids are <= 64)


def default_worker_id() -> str:
    host = "".join(c if c.isalnum() or c in "-_." else "-" for c in socket.gethostname())[:40]
    return f"w-{host}-{os.getpid()}"


class Worker(Answers, Configs, Presence, Leaving):
    def __init__(self, *, run: str | None = None, connect: list[str] | None = None,
                 listen: list[str] | None = None, slots: int = 1, wid: str | None = None,
                 kind: str = "sim", pool: str = "auto", lease_ms: int | None = None,
                 zenoh_config_file: str | None = None, zenoh_extra: dict | None = None,
                 parent_pid: int | None = None, config_timeout_s: float = 5.0,
                 drain_s: float = 10.0, coalesce_s: float = 0.002):
        self.run = P.check_id(run, "run") if run is not None else None  # None: every run
        self.label = P.check_id(wid or default_worker_id(), "worker id")
        if len(self.label) > LABEL_MAX:
            raise ValueError(f"invalid worker id {self.label!r}: at most {LABEL_MAX} "
                             "characters (the process suffix takes the rest of 64)")
        self.wid = self.label  # + ".<session>" once the Zenoh session is open
        self.kind = P.check_id(kind, "kind")
        self.slots = max(1, int(slots))
        self.pool_mode = pool
        self.connect, self.listen = connect, listen
        self.lease_ms = lease_ms
        self.zcfg_file, self.zextra = zenoh_config_file, zenoh_extra
        self.parent_pid = parent_pid
        self.config_timeout_s = config_timeout_s
        if not 0.0 <= coalesce_s <= 1.0:
            raise ValueError(f"coalesce time must be in [0, 1] s, got {coalesce_s!r}")
        self.coalesce_s = coalesce_s   # results wait at most this long for company
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self.outbox: queue.SimpleQueue = queue.SimpleQueue()  # (coord, kind, item)
        self.rejections = P.RejectionCounter(log, f"worker {self.wid}: ")
        self.dropped = 0  # evaluations dropped past their deadline
        self._seen_coords: set[tuple[str, str]] = set()  # (run, coordinator) seen alive
        self._tokens: dict[str, Any] = {}  # run -> our liveliness token in it
        self.configs: dict[str, dict] = {}
        self.evaluators: dict[str, Any] = {}
        self.executors: dict[str, Executor] = {}
        self.stop_event = threading.Event()
        self.abort_event = threading.Event()
        self.drain_s = float(drain_s)
        self.leaving = False
        # a destination is (run, coordinator id)
        self._running: dict[Future, tuple[tuple[str, str], list[dict]]] = {}  # submitted
        self._coords: set[tuple[str, str]] = set()  # sent us requests (told on leaving)
        self._lock = threading.Lock()
        self.n_done = 0
        self._session = None
        # how requests' configs become evaluators (the robot endpoint has its own)
        self.make_evaluator = make_batch_evaluator

    # -------------------------------------------------------------- zenoh plumbing
    def _on_request(self, sample: Any) -> None:
        try:  # the run the key names (sgoce/<run>/worker/...), which is what ACLs check
            run = str(sample.key_expr).split("/", 2)[1]
            self.inbox.put((run, bytes(sample.payload.to_bytes())))
        except Exception as e:  # never let an exception escape into Zenoh's thread
            self.rejections.add(P.Rejection("malformed", f"unreadable sample: {e}"))

    @property
    def runs(self) -> list[str]:
        """The runs this worker serves now."""
        return sorted(self._tokens)

    # -------------------------------------------------------------- request handling
    def _wake(self) -> None:
        self.inbox.put(None)

    def stop(self) -> None:
        """Leave gracefully (see the module docstring); a second call aborts."""
        if self.stop_event.is_set():
            self.abort_event.set()
        self.stop_event.set()
        self._wake()

    def _handle(self, data: tuple) -> None:
        if data[0] is COORDINATOR:  # a liveliness change, from Zenoh's thread
            self._coordinator_seen(*data[1:])
            return
        run, raw = data
        msg = P.decode(raw, "eval_req", run=run)
        if not msg:
            self.rejections.add(msg, "request")
            return
        if msg["worker"] != self.wid:
            self.rejections.add(P.Rejection("wrong_worker", f"addressed to {msg['worker']}"))
            return
        if run not in self._tokens:
            self.rejections.add(P.Rejection("wrong_run", f"run {run!r} is not served here"))
            return
        coord = (run, msg["coord"])
        if self.leaving:
            self._nack(coord, msg["items"], "worker leaving", leaving=True)
            return
        refused = self._refuse(msg)
        if refused:
            self._nack(coord, msg["items"], refused)
            return
        self._coords.add(coord)
        t_recv = time.time()
        h = msg["config"]
        got = self._evaluator_for(run, h)
        if isinstance(got, str):
            self._nack(coord, msg["items"], got)
            return
        exp, ev = got
        ex = self._executor_for(h, exp)
        items = self._live(msg["items"], t_recv)
        if ex is None:
            for it in items:
                t0 = time.time()
                if t0 > it["deadline"]:
                    self._expired([it], t0)
                    continue
                r = ev([it["genome"]], [it["seed"]])[0]
                self._emit(coord, it["eval_id"], it["attempt"], r, t_recv, t0, time.time())
            return
        # One batch per slot: the sim evaluates a batch together (about twice the
        # throughput of one at a time, identical results); every item of a batch reports
        # the batch's start and end times.
        n = min(self.slots, len(items))
        for k in range(n):
            chunk = items[k * len(items) // n:(k + 1) * len(items) // n]
            genomes, seeds = [it["genome"] for it in chunk], [it["seed"] for it in chunk]
            deadline = max(it["deadline"] for it in chunk)
            if isinstance(ex, ProcessPoolExecutor):
                fut = ex.submit(pool_evaluate, h, exp, genomes, seeds, deadline)
            else:
                fut = ex.submit(self._timed, ev, genomes, seeds, deadline)
            with self._lock:
                self._running[fut] = (coord, chunk)
            fut.add_done_callback(self._pool_done(coord, chunk, t_recv))

    def _refuse(self, msg: dict) -> str:
        """Why this request is not taken ("" = taken); the robot endpoint refuses a second
        coordinator and requests while its e-stop is latched."""
        return ""

    def _on_session(self, session: Any) -> list:
        """Extra declarations once the session is open (undeclared at exit)."""
        return []

    # -------------------------------------------------------------- main loop
    def serve(self) -> int:
        import zenoh

        # client mode: a worker talks only to what it connects to (a coordinator or a
        # router, which routes for clients); peers would need direct links to each other
        mode = "client" if self.connect and not self.listen else "peer"
        extra = dict(self.zextra or {})
        if mode == "client":  # try each endpoint for a few seconds, then say so and retry
            extra.setdefault("connect/timeout_ms", int(REACH_CHECK_S * 1000))
        cfg = P.zenoh_config(listen=self.listen, connect=self.connect, lease_ms=self.lease_ms,
                             mode=mode, config_file=self.zcfg_file, extra=extra)
        self._block = zenoh.CongestionControl.BLOCK
        session = self._open(cfg)
        if session is None:  # stopped before anything was reachable
            return 0
        with session:
            self._session = session
            self.wid = f"{self.label}.{str(session.info.zid())[:8]}"
            self.rejections = P.RejectionCounter(log, f"worker {self.wid}: ")
            sub = session.declare_subscriber(P.key_worker_eval(self.run or "*", self.wid),
                                             self._on_request)
            if self.run is not None:
                self._declare(self.run)
            log.info("worker %s ready (%s, kind %s, %d slots, protocol %d.%d)", self.wid,
                     f"run {self.run}" if self.run else "every run it sees", self.kind,
                     self.slots, P.PROTOCOL_MAJOR, P.PROTOCOL_MINOR)
            coords = session.liveliness().declare_subscriber(
                P.key_alive_coordinator(self.run or "*", "*"), self._on_coordinator,
                history=True)
            extra_decl = self._on_session(session)
            last_parent_check = time.monotonic()
            reach_check = last_parent_check + REACH_CHECK_S
            try:
                due: float | None = None   # when the waiting results must go
                while not self.stop_event.is_set():
                    # block until a request or a finished evaluation (None) wakes us: no
                    # polling, so hundreds of idle workers cost nothing
                    wait = 0.25 if due is None else max(0.0, due - time.monotonic())
                    try:
                        data = self.inbox.get(timeout=wait)
                    except queue.Empty:
                        data = None
                    if data is not None:
                        self._handle(data)
                    # drain what else is queued before flushing: natural batching
                    for _ in range(256):
                        try:
                            more = self.inbox.get_nowait()
                        except queue.Empty:
                            break
                        if more is not None:
                            self._handle(more)
                    # results finishing within coalesce_s of each other share one message
                    # (with many slots each would otherwise go alone)
                    now = time.monotonic()
                    if due is None and not self.outbox.empty():
                        due = now + self.coalesce_s
                    if due is not None and now >= due:
                        self._flush()
                        due = None
                    if reach_check and now >= reach_check:
                        reach_check = 0.0
                        self._say_reach(session)
                    if self.parent_pid and now - last_parent_check > 0.5:
                        last_parent_check = now
                        if os.getppid() != self.parent_pid:
                            log.warning("worker %s: parent %d gone, exiting", self.wid,
                                        self.parent_pid)
                            self.abort_event.set()
                            break
                if not self.abort_event.is_set():
                    self._drain()
            finally:
                for ex in self.executors.values():
                    # pool processes still evaluating after the drain are stopped: the
                    # process exits without waiting for them (no orphans). Take the list
                    # first: shutdown() forgets it, and a pool left to its manager thread
                    # outlives a worker that exits at once (os._exit)
                    pool = list((getattr(ex, "_processes", None) or {}).values())
                    ex.shutdown(wait=False, cancel_futures=True)
                    for proc in pool:
                        proc.terminate()
                    for proc in pool:
                        proc.join(timeout=2.0)
                self._flush()
                for d in extra_decl:
                    d.undeclare()
                for token in self._tokens.values():
                    token.undeclare()
                self._tokens.clear()
                coords.undeclare()
                sub.undeclare()
                self._session = None
        log.info("worker %s stopped after %d evaluations; rejections: %s", self.wid,
                 self.n_done, self.rejections.as_dict())
        return 0
