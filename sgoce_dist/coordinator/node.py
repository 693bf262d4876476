"""The coordinator: owns the Evolver, schedules evaluations on workers over Zenoh, logs.

Threading: Zenoh callbacks only put raw bytes / liveliness events into ``inbox``; the
single main loop owns all state (Evolver, scheduler, log), so the order of ``ask`` and
``tell`` calls is exactly the order of the log records.

Scheduling and fault handling (credits, deadlines, quarantine, re-issue, first valid
result wins) live in :class:`.scheduler.Scheduler`, which has no Zenoh and no clock of its
own; this class wires it to the session, the log and the Evolver, one request message per
worker per loop, addressed to that worker's own key (``sgoce/<run>/worker/<wid>/eval``).
"""

from __future__ import annotations

import contextlib
import logging
import math
import queue
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from .. import protocol as P
from ..core.evolver import SNAPSHOT_FORMAT, Evolver
from .genomes import GenomeTable
from .intake import Intake
from .log import RunLog
from .migration import Migration
from .replay import Replay
from .robots import RobotDesk, RobotPlan
from .scheduler import Scheduler
from .settings import DEFAULTS, RuntimeConfig

log = logging.getLogger("sgoce.coordinator")


class Coordinator(Intake, Replay, Migration):
    def __init__(self, experiment: dict, evolver: Any, *, run: str, cid: str = "c0",
                 seed: int = 0, budget: int = 0, mode: str = "ordered", window: int = 0,
                 runtime: RuntimeConfig = DEFAULTS, runlog: RunLog | None = None,
                 listen: list[str] | None = None, connect: list[str] | None = None,
                 zenoh_config_file: str | None = None, zenoh_extra: dict | None = None,
                 progress: Callable[[dict], None] | None = None,
                 result_cls: Any = None, accept_kinds: Iterable[str] | None = None,
                 header_extra: dict | None = None, island_base: int = 0,
                 migrate_to: int | None = None, migrate_every: int = 0,
                 wall: Callable[[], float] = time.time):
        self.experiment = experiment
        self.config_hash = P.config_hash(experiment)
        self.evolver = evolver
        self.run, self.cid = P.check_id(run, "run"), P.check_id(cid, "coordinator id")
        self.seed, self.budget, self.mode, self.window = seed, budget, mode, window
        self.log = runlog
        self.listen, self.connect = listen, connect
        self.runtime = runtime
        self._events: list = []                # integration events, logged once per loop
        self._started = False                  # min_workers reached
        self.zcfg_file, self.zextra = zenoh_config_file, zenoh_extra
        self.progress = progress
        if result_cls is None:
            from ..core.evolve import EvalResult as result_cls
        self.result_cls = result_cls
        self.accept_kinds = set(accept_kinds) if accept_kinds else None
        self.header_extra = header_extra or {}
        # islands across coordinators: local island i is global island island_base + i;
        # every migrate_every offspring integrated here, the last local island sends
        # Evolver.emigrants() to global island migrate_to (over sgoce/<run>/migrants/<g>)
        self.island_base = int(island_base)
        self.n_islands = int(getattr(getattr(evolver, "config", None), "n_islands", 1))
        self.migrate_to, self.migrate_every = migrate_to, int(migrate_every)
        self._next_emigration = self.migrate_every

        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self.rejections = P.RejectionCounter(log, f"coordinator {cid}: ")
        self.sched = Scheduler(runtime, name=cid, emit=self._record, reject=self._reject,
                               finish=self._finish, wall=wall)
        self.stats = self.sched.stats
        self.stop_event = threading.Event()
        self.best = -math.inf
        self._session = None
        self._t0 = time.monotonic()
        self._integrated_at_start = 0
        # a run whose first evaluations (its whole initial population) all fail stops: the
        # experiment cannot work, and the person should hear why at once
        cfg = getattr(evolver, "config", None)
        self.fail_fast = int(getattr(cfg, "pop_size", 0)) * int(getattr(cfg, "n_islands", 1))
        self._n_res = self._n_failed = 0
        self._first_failure = ""
        self.all_failed: str | None = None
        plan = RobotPlan.of(experiment)
        self._genomes = GenomeTable()   # the genomes this log holds (snapshots refer)
        self.robots = RobotDesk(plan, self.run, self.cid, runlog.write if runlog else None) \
            if plan else None

    # ============================================================ zenoh callbacks
    def _on_result(self, sample: Any) -> None:
        try:
            self.inbox.put(("res", bytes(sample.payload.to_bytes())))
        except Exception as e:
            self.rejections.add(P.Rejection("malformed", f"unreadable sample: {e}"))

    def _on_alive(self, sample: Any) -> None:
        try:
            self.inbox.put(("alive", str(sample.key_expr), str(sample.kind)))
        except Exception as e:
            self.rejections.add(P.Rejection("malformed", f"liveliness sample: {e}"))

    def _on_migrants(self, sample: Any) -> None:
        try:
            self.inbox.put(("mig", bytes(sample.payload.to_bytes())))
        except Exception as e:
            self.rejections.add(P.Rejection("malformed", f"unreadable sample: {e}"))

    def _on_config_query(self, query: Any) -> None:
        try:
            key = str(query.key_expr)
            if key == P.key_config(self.run, self.config_hash):
                query.reply(key, self._config_payload)
            elif self.robots and key == P.key_config(self.run, self.robots.plan.hash):
                query.reply(key, self._robot_config_payload)
        except Exception as e:
            log.warning("config query failed: %s", e)

    # ============================================================ dispatch
    def _dispatch(self, now: float) -> None:
        """Ask the Evolver for as many new evaluations as there are free credits beyond
        the queued ones, let the scheduler assign them, send one message per worker."""
        sched = self.sched
        if self._session is None or self.stop_event.is_set():  # not serving, or stopping
            return
        if not self._started:
            if sum(1 for w in sched.workers.values() if w.alive) < self.runtime.min_workers:
                return
            self._started = True
            self._t0 = time.monotonic()
        free = sched.free_credits(now)
        while len(sched.ready) < free:
            t = self.evolver.ask()
            if t is None:
                break
            sched.add(t)
            if self.log:
                self.log.write("/request", self._genomes.request(
                    {"eval_id": t.eval_id, "attempt": 0, "island": int(t.island),
                     "seed": int(t.seed), "worker": "", "new": True},
                    sched.open[t.eval_id].wire.data))
        for wid, items in sched.assign(now).items():
            msg = P.make_eval_request(self.run, self.cid, wid, self.config_hash, items)
            # BLOCK, not Zenoh's default DROP for puts: a request is never silently lost
            # to a full queue (a hung peer's transport closes at lease expiry anyway)
            self._session.put(P.key_worker_eval(self.run, wid), P.pack(msg),
                              congestion_control=self._block)
            if self.log:
                # one record per request message: which attempts went to which worker
                self.log.write("/dispatch", {"worker": wid, "deadline": items[0]["deadline"],
                                             "items": [[it["eval_id"], it["attempt"]]
                                                       for it in items]})

    # ============================================================ main loop
    def _robot_pump(self) -> None:
        """Send queued robot trials to idle robots; expire the ones past deadline (their
        requests carry the wall clock, like the workers')."""
        self.robots.expire()
        for key, payload in self.robots.pump():
            try:
                self._session.put(key, payload, congestion_control=self._block)
            except Exception as e:  # noqa: BLE001
                log.warning("coordinator %s: robot request failed: %s", self.cid, e)

    def _progress_dict(self) -> dict:
        el = max(1e-9, time.monotonic() - self._t0)
        done = self.stats.integrated
        rate = (done - self._integrated_at_start) / el
        total = int(getattr(self.evolver, "total", self.budget))
        left = max(0, total - done)
        return {"integrated": done, "evaluations_planned": total,
                "budget_events": int(self.budget), "rate": rate, "best": self.best,
                "eta_s": (left / rate) if rate > 0 else math.inf,
                "workers": sum(1 for w in self.sched.workers.values() if w.alive),
                "in_flight": self.sched.in_flight(),
                "failures": self.stats.failures, "rejected": self.rejections.total,
                "duplicates": self.stats.duplicates, "reissued": self.stats.reissued}

    def _write_header(self) -> None:
        if not self.log:
            return
        self.log.write("/run", {"run": self.run, "coordinator": self.cid,
                                "experiment": self.experiment, "config_hash": self.config_hash,
                                "seed": self.seed, "budget": self.budget, "mode": self.mode,
                                "window": self.window, "protocol": list(P.VERSION),
                                "deadline_s": self.runtime.deadline_s,
                                "max_attempts": self.runtime.max_attempts,
                                "island_base": self.island_base, **self.header_extra})
        self.log.flush()  # the header in its own chunk: a log cut anywhere keeps it

    def snapshot(self) -> None:
        if self.log and hasattr(self.evolver, "snapshot"):
            try:
                if type(self.evolver).snapshot is Evolver.snapshot:  # genomes stored once
                    state = self.evolver.snapshot(genome_form=self._genomes.form)
                else:
                    state = self.evolver.snapshot()
                    if state.get("format") == SNAPSHOT_FORMAT:
                        state = self._genomes.compact(state)
                self.log.write("/snapshot", {"integrated": self.stats.integrated,
                                             "state": state})
            except Exception as e:
                log.warning("snapshot failed: %s", e)

    def serve(self, ready_cb: Callable[[], None] | None = None,
              replay: Sequence[tuple] | None = None,
              snapshot: tuple[int, Mapping] | None = None) -> dict:
        """Run until the Evolver is done (or ``stop_event``); returns the summary."""
        import zenoh

        self._config_payload = P.pack(P.make_config(self.config_hash, self.experiment))
        if self.robots is not None:
            self._robot_config_payload = P.pack(P.make_config(self.robots.plan.hash,
                                                              self.robots.plan.experiment))
        self._write_header()
        if replay is not None:
            self.replay(replay, snapshot)
        if self.log is not None and hasattr(self.log, "publish"):
            self.log.publish()  # a resumed log is complete from here on
        # listening nowhere, connected to a router: a client of it, so that the router
        # routes between it and everyone else (it does not between peers)
        mode = "client" if self.connect and not self.listen else "peer"
        cfg = P.zenoh_config(listen=self.listen, connect=self.connect,
                             lease_ms=self.runtime.lease_ms, mode=mode,
                             config_file=self.zcfg_file, extra=self.zextra)
        interrupted = False
        self._block = zenoh.CongestionControl.BLOCK
        with zenoh.open(cfg) as session:
            self._session = session
            decls = [
                session.declare_queryable(P.key_config_all(self.run), self._on_config_query),
                session.declare_subscriber(P.key_results(self.run, self.cid), self._on_result),
                session.liveliness().declare_subscriber(P.key_alive_workers(self.run),
                                                        self._on_alive, history=True),
                session.liveliness().declare_token(P.key_alive_coordinator(self.run, self.cid)),
            ]
            for isl in range(self.n_islands):
                decls.append(session.declare_subscriber(
                    P.key_migrants(self.run, self.island_base + isl), self._on_migrants))
            log.info("coordinator %s: run %s, config %s, listening %s", self.cid, self.run,
                     self.config_hash[:12], self.listen)
            if ready_cb:
                ready_cb()
            self._t0 = time.monotonic()
            last_dl = last_snap = last_prog = time.monotonic()
            snap_at = self.stats.integrated
            try:
                while ((not self.evolver.done or (self.robots and self.robots.busy()))
                       and not self.stop_event.is_set()):
                    now = time.monotonic()
                    self._dispatch(now)
                    if self.robots is not None:
                        self._robot_pump()
                        if self.evolver.done and not self.robots.waiting_said:
                            self.robots.waiting_said = True
                            log.info("coordinator %s: evolution done; waiting for the robot "
                                     "trials in flight (at most %g s each)", self.cid,
                                     self.robots.plan.deadline_s)
                    now = self._drain_inbox(now)
                    if now - last_dl > 0.05:
                        self.sched.check_deadlines(now)
                        last_dl = now
                    if self.log:
                        self._flush_events()
                        self.log.maybe_flush()
                    if now - last_snap > self.runtime.snapshot_s or \
                            self.stats.integrated - snap_at >= self.runtime.snapshot_every:
                        self.snapshot()
                        last_snap, snap_at = now, self.stats.integrated
                    if self.progress and now - last_prog > self.runtime.progress_s:
                        self.progress(self._progress_dict())
                        last_prog = now
                if self.progress:
                    self.progress(self._progress_dict())
            except KeyboardInterrupt:
                interrupted = True
            finally:
                for d in reversed(decls):
                    with contextlib.suppress(Exception):
                        d.undeclare()
                self._session = None
        self._flush_events()
        summary = {**self._progress_dict(), "rejections": self.rejections.as_dict(),
                   "late_accepted": self.stats.late_accepted, "expired": self.stats.expired,
                   "nacks": self.stats.nacks, "requests": self.stats.requests,
                   "messages_out": self.stats.messages_out,
                   "done": bool(self.evolver.done), "interrupted": interrupted,
                   "all_failed": self.all_failed}
        with contextlib.suppress(Exception):
            summary["digest"] = self.evolver.state_digest()
        self.snapshot()
        if self.log:
            champ_f = None
            with contextlib.suppress(Exception):
                champ_f = float(self.evolver.champion()[1])
            self.log.write("/summary", {**summary, "dropped": self.stats.duplicates,
                                        "champion_fitness": champ_f,
                                        "eta_s": 0.0 if math.isinf(summary["eta_s"])
                                        else summary["eta_s"]})
            self.log.flush()
        if interrupted:
            raise KeyboardInterrupt
        return summary
