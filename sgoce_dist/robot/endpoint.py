"""The robot endpoint on the bus: a worker of kind ``robot`` with one slot and a body.

It speaks the worker protocol (``worker/node.py``: requests, config fetch, results,
liveliness ``alive/worker/<id>/robot/1/<version>``) and adds what a body needs:

* **one coordinator at a time**: the first coordinator to send a request owns the robot
  until its liveliness token vanishes; the others' requests are refused (nacked) meanwhile.
  When the owner vanishes, the running trial is aborted and the robot goes to its safe
  pose at once.
* **e-stop**: ``sgoce/<run>/robot/<id>/estop`` (or ``SIGUSR1``) trips a latched stop: the
  safe pose now, the trial fails, every request is refused until an operator clears it on
  ``.../estop/clear`` (the robot-side ACL, ``deploy/zenoh/robot-acl.json5``, lets only the
  operator's credentials put there), or at the console (``--gate console``).
* **the operator gate**: before each trial the robot must be in its start pose: ``auto``
  (the driver resets itself: ``sim-sect``), ``console`` (the operator presses Enter), or
  ``bus`` (an operator's ``.../gate`` message).
* **the watchdog** and the limiter of ``robot/safety.py``, and the network in its own
  process (``robot/brain.py``).

Only experiments whose ``[evaluator]`` has ``kind = "robot"`` are run (others are nacked);
a result carries the fitness terms, the timing terms, the trace and ``info`` (gait class,
driver, network size).
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import select
import socket
import sys
import threading
from collections.abc import Callable
from typing import Any

from .. import protocol as P
from ..core.eatypes import normalise_result
from ..worker.node import Worker
from .brain import Brain
from .driver import Driver
from .position import GroundTruth, PositionSource
from .safety import EStop, Limiter, Watchdog
from .trial import Guard, TrialConfig, run_trial

log = logging.getLogger("sgoce.robot")
GATES = ("auto", "console", "bus")
SWITCH_INTERVAL_S = 0.0005


class RobotEndpoint(Worker):
    """See the module docstring; ``serve()`` runs it (blocking), ``stop()`` ends it."""

    def __init__(self, driver: Driver, *, gate: str = "auto",
                 source: PositionSource | None = None, realtime: bool = True,
                 period_s: float = 0.01, **worker_kw: Any):
        if gate not in GATES:
            raise ValueError(f"unknown gate {gate!r}; one of {', '.join(GATES)}")
        if gate == "auto" and not driver.can_reset:
            raise ValueError("this driver cannot put the robot in its start pose itself: use "
                             "--gate console or --gate bus (an operator confirms each trial)")
        if worker_kw.get("wid") is None:
            host = "".join(c if c.isalnum() or c in "-_." else "-"
                           for c in socket.gethostname())[:40]
            worker_kw["wid"] = f"robot-{host}"
        super().__init__(kind="robot", slots=1, pool="thread", **worker_kw)
        # the control loop shares the interpreter with the driver's and Zenoh's threads:
        # hand the GIL over every 0.5 ms (default 5 ms, half a tick)
        sys.setswitchinterval(min(sys.getswitchinterval(), SWITCH_INTERVAL_S))
        self.driver, self.gate, self.realtime = driver, gate, realtime
        self.source = source or GroundTruth(driver)
        self.make_evaluator = self._make_robot_evaluator
        self.estop = EStop()
        self.estop.listeners.append(self._on_estop)
        if hasattr(driver, "safe_line"):  # reachable from another process: supervise too
            from .supervisor import ProcessWatchdog

            self.watchdog: Watchdog = ProcessWatchdog(period_s, self._on_watchdog,
                                                      driver.port, driver.baud,
                                                      driver.safe_line())
        else:
            self.watchdog = Watchdog(period_s, self._on_watchdog)
        # lockstep (sim-sect without a wall clock) has no ticks to watch
        self.guard = Guard(Limiter(driver.calibration, period_s), self.estop,
                           self.watchdog if realtime else None, threading.Event())
        self.gate_event = threading.Event()
        self.owner: str | None = None
        self.net: Brain | None = None
        self.trials = 0

    # -- safety events ------------------------------------------------------------------
    def _safe_now(self, why: str) -> None:
        try:
            self.driver.safe_pose()
        except Exception as e:  # noqa: BLE001 (a failing driver must not hide the event)
            log.error("robot %s: safe pose failed (%s) after: %s", self.wid, e, why)

    def _abort(self, reason: str) -> None:
        self.guard.abort_reason = reason
        self.guard.abort.set()
        self._safe_now(reason)
        log.warning("robot %s: safe pose: %s", self.wid, reason)

    def _on_estop(self, reason: str) -> None:
        self._abort(f"emergency stop: {reason}")

    def _on_watchdog(self, reason: str) -> None:
        log.error("robot %s: watchdog: %s; safe pose", self.wid, reason)
        self._abort(f"watchdog: {reason}")

    def stop(self) -> None:
        if not self.stop_event.is_set():
            self._abort("endpoint stopping")
        super().stop()

    # -- bus --------------------------------------------------------------------------------
    def _refuse(self, msg: dict) -> str:
        if self.estop.tripped:
            return f"robot e-stop latched ({self.estop.reason}): an operator must clear it"
        coord = msg["coord"]
        if self.owner is not None and coord != self.owner:
            return f"robot busy: it serves coordinator {self.owner}"
        if self.owner is None:
            self.owner = coord
            log.info("robot %s: serving coordinator %s", self.wid, coord)
        return ""

    def _on_coordinator(self, sample: Any) -> None:
        super()._on_coordinator(sample)
        try:
            cid = str(sample.key_expr).rsplit("/", 1)[-1]
            gone = "DELETE" in str(sample.kind).upper()
        except Exception:  # noqa: BLE001
            return
        if gone and cid == self.owner:
            self.owner = None
            self._abort(f"coordinator {cid} gone")

    def _on_bus(self, what: str) -> Callable[[Any], None]:
        def cb(sample: Any) -> None:
            try:
                msg = P.decode(bytes(sample.payload.to_bytes()), what, run=self.run)
                if not msg:
                    self.rejections.add(msg, what)
                    return
                if msg["robot"] != self.wid:
                    self.rejections.add(P.Rejection("wrong_worker", f"{what} for {msg['robot']}"))
                    return
                key = str(sample.key_expr)
                if what == "gate":
                    log.info("robot %s: start pose confirmed by %s", self.wid, msg["by"])
                    self.gate_event.set()
                elif key.endswith("/clear"):
                    self.estop.clear(msg["by"])
                else:
                    self.estop.trip(f"{msg['reason'] or 'no reason given'} (by {msg['by']})")
            except Exception as e:  # noqa: BLE001 (never raise into Zenoh)
                self.rejections.add(P.Rejection("invalid", f"{what}: {e}"[:300]))
        return cb

    def _on_session(self, session: Any) -> list:
        return [session.declare_subscriber(P.key_robot_estop(self.run, self.wid),
                                           self._on_bus("estop")),
                session.declare_subscriber(P.key_robot_estop_clear(self.run, self.wid),
                                           self._on_bus("estop")),
                session.declare_subscriber(P.key_robot_gate(self.run, self.wid),
                                           self._on_bus("gate"))]

    # -- trials -----------------------------------------------------------------------------
    def _make_robot_evaluator(self, experiment: dict) -> Callable[[list, list], list]:
        ev = dict(experiment.get("evaluator") or {})
        if ev.get("kind") != "robot":
            raise ValueError(f"a robot endpoint runs only [evaluator] kind = 'robot', not "
                             f"{ev.get('kind')!r}")
        cfg = TrialConfig.from_evaluator(ev)
        return lambda genomes, seeds: [self._one(experiment, cfg, g, s)
                                       for g, s in zip(genomes, seeds, strict=True)]

    def _wait_gate(self) -> str:
        """"" once the robot is in its start pose, else why not."""
        if self.gate == "auto":
            self.driver.reset()
            return ""
        self.gate_event.clear()
        prompt = (f"robot {self.wid}: put the robot in its start pose, then "
                  + ("press Enter" if self.gate == "console" else
                     f"confirm with `sgoce robot ready {self.wid} --run {self.run} ...`"))
        log.info(prompt)  # the operator's console, or the endpoint's log for a bus gate
        while not self.guard.abort.is_set() and not self.stop_event.is_set():
            if self.estop.tripped:
                return f"emergency stop: {self.estop.reason}"
            if self.gate_event.wait(0.05):
                return ""
            if self.gate == "console" and self._console_line() is not None:
                return ""
        return self.guard.abort_reason or "endpoint stopping"

    @staticmethod
    def _console_line() -> str | None:
        try:
            r, _, _ = select.select([sys.stdin], [], [], 0)
        except (OSError, ValueError):
            return None
        return sys.stdin.readline() if r else None

    def _network(self) -> Brain:
        if self.net is None:
            self.net = Brain()
        return self.net

    def _drop_network(self) -> None:
        if self.net is not None:
            self.net.kill()
        self.net = None

    def _one(self, experiment: dict, cfg: TrialConfig, genome: Any, seed: int) -> dict:
        if self.estop.tripped:
            return _fail(f"emergency stop latched: {self.estop.reason}")
        proc = getattr(self.watchdog, "proc", None)
        if proc is not None and not proc.is_alive():
            return _fail("the supervisor process is not running (could it open the port?): "
                         "no trial without it")
        self.guard.abort.clear()
        self.guard.abort_reason = ""
        why = self._wait_gate()
        if why:
            return _fail(why)
        self.trials += 1
        # this trial's period: the watchdog's timeout and the limiter's steps follow it
        self.watchdog.set_period(cfg.period_s)
        self.guard.limiter = Limiter(self.driver.calibration, cfg.period_s)
        wire = genome.to_wire() if hasattr(genome, "to_wire") else genome
        r = run_trial(self.driver, self._network(), experiment, wire, seed, cfg, self.source,
                      self.guard, realtime=self.realtime)
        if r["failed"] and ("stalled" in r["reason"] or "network" in r["reason"]):
            self._drop_network()  # a stopped or dead network process: a fresh one next time
        out = normalise_result(r["fitness"], r["terms"], r["failed"], r["reason"])
        if "trace" in r:
            out["trace"] = r["trace"].to_wire()
        info = {"driver": type(self.driver).__name__, "trial": self.trials}
        for k in ("gait", "interneurons", "connections"):
            if k in r:
                info[k] = r[k]
        out["info"] = info
        log.info("robot %s: trial %d: %s", self.wid, self.trials,
                 r["reason"] or f"distance {r['fitness']:.3f} m, gait {r.get('gait')}, jitter "
                 f"{r['terms']['jitter_rms_ms']:.2f} ms rms, missed "
                 f"{int(r['terms']['missed_deadlines'])}")
        return out

    def close(self) -> None:
        self.watchdog.close()
        if self.net is not None:
            self.net.close()
        self.net = None
        with contextlib.suppress(Exception):
            self.driver.close()


def realtime_priority(priority: int) -> str:
    """Put this process (and the threads and processes it starts afterwards) under the
    real-time FIFO scheduler at ``priority`` (1-99), so that a busy host does not delay
    its ticks; the control loop sleeps between ticks, so it cannot starve the host. Needs
    CAP_SYS_NICE (root, or ``setcap cap_sys_nice+ep`` on the interpreter); returns what
    happened, for the log."""
    if not hasattr(os, "sched_setscheduler"):
        return "real-time priority: not available on this system"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
    except (OSError, ValueError) as e:
        return f"real-time priority {priority} refused ({e}): running at normal priority"
    return f"real-time priority: SCHED_FIFO {priority}"


def _fail(reason: str) -> dict:
    return {"fitness": -math.inf, "terms": {}, "failed": True, "reason": reason}
