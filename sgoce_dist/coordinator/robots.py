"""Chosen evaluations sent again to robot endpoints: the reality gap, logged.

An experiment with a ``[robot]`` table has the coordinator send some of its evaluations,
once simulated, to robot endpoints (workers of kind ``robot``) as well::

    [robot]
    send = "champions"        # each new best genome; or "every" (with every = k: each
    every = 50                #   k-th evaluation id); or "none"
    deadline_s = 600          # a trial, its operator gate and the reply, at most
    [robot.evaluator]         # what the robot runs (kind "robot" implied)
    duration_cycles = 1000
    noise = 0.1

Robot results never reach the population: evolution stays a pure function of (config,
seed, window) and resume stays exact, whatever a robot or its operator does. Each one is
logged on ``/robot_result`` beside the simulated result of the same evaluation (``sim``)
with ``gap`` = robot fitness - simulated fitness. Robot requests name their own config
(the experiment with ``[evaluator]`` replaced by ``[robot.evaluator]``), which the
coordinator serves beside the run's. One trial per robot at a time; the run waits for
the trials in flight (up to their deadline) before it ends.
"""

from __future__ import annotations

import logging
import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from .. import protocol as P
from ..core.experiment import ROBOT_EVALUATOR_KEYS

log = logging.getLogger("sgoce.coordinator")
SEND = ("champions", "every", "none")
KEYS = {"send", "every", "deadline_s", "evaluator"}


class RobotPlanError(ValueError):
    """A ``[robot]`` table that cannot be used (names the key)."""


@dataclass(frozen=True)
class RobotPlan:
    send: str
    every: int
    deadline_s: float
    experiment: dict   # what a robot endpoint is sent (evaluator kind "robot")
    hash: str

    @classmethod
    def of(cls, experiment: dict) -> RobotPlan | None:
        """The plan of an experiment dict, None without a ``[robot]`` table."""
        t = experiment.get("robot")
        if t is None:
            return None
        if not isinstance(t, dict):
            raise RobotPlanError("[robot] must be a table")
        unknown = sorted(set(t) - KEYS)
        if unknown:
            raise RobotPlanError(f"[robot]: unknown key(s) {unknown}; known: {sorted(KEYS)}")
        send = t.get("send", "champions")
        every = t.get("every", 0)
        deadline = t.get("deadline_s", 600)
        if send not in SEND:
            raise RobotPlanError(f"[robot].send = {send!r}; one of {', '.join(SEND)}")
        if send == "every" and not (isinstance(every, int) and every >= 1):
            raise RobotPlanError(f"[robot].every must be an integer >= 1, got {every!r}")
        if not (isinstance(deadline, int | float) and 1 <= deadline <= 86400):
            raise RobotPlanError(f"[robot].deadline_s must be in [1, 86400], got {deadline!r}")
        ev = dict(t.get("evaluator", {}))
        if ev.get("kind", "robot") != "robot":
            raise RobotPlanError("[robot.evaluator].kind must be 'robot'")
        bad = sorted(set(ev) - {"kind", *ROBOT_EVALUATOR_KEYS})
        if bad:
            raise RobotPlanError(f"[robot.evaluator]: unknown key(s) {bad}; known: "
                                 f"{sorted(ROBOT_EVALUATOR_KEYS)}")
        robot_exp = {k: v for k, v in experiment.items() if k != "robot"}
        robot_exp["evaluator"] = {**ev, "kind": "robot"}
        return cls(send, int(every), float(deadline), robot_exp, P.config_hash(robot_exp))


@dataclass
class _Robot:
    wid: str
    token: str
    trial: dict | None = None   # the item in flight
    sent: float = 0.0


@dataclass
class RobotDesk:
    """The coordinator's side of its robots (no Zenoh: :meth:`pump` returns what to send)."""

    plan: RobotPlan
    run: str
    cid: str
    write: Any = None                      # RunLog.write, or None
    robots: dict[str, _Robot] = field(default_factory=dict)
    queue: deque = field(default_factory=deque)
    best: float = -math.inf
    sent: int = 0
    answered: int = 0
    waiting_said: bool = False  # the coordinator said it waits for the last trials

    def joined(self, tok: P.WorkerToken, key: str) -> None:
        if tok.wid not in self.robots:
            self.robots[tok.wid] = _Robot(tok.wid, key)
            log.info("coordinator %s: robot %s joined", self.cid, tok.wid)
            self._log("/worker", {"worker": tok.wid, "event": "joined", "kind": "robot",
                                  "slots": 1})

    def left(self, key: str) -> bool:
        """True if ``key`` was a robot's token (the robot is forgotten, its trial lost)."""
        r = next((r for r in self.robots.values() if r.token == key), None)
        if r is None:
            return False
        del self.robots[r.wid]
        if r.trial is not None:
            self._result(r, r.trial, {"fitness": -math.inf, "terms": {}, "failed": True,
                                      "reason": f"robot {r.wid} vanished"})
        self._log("/worker", {"worker": r.wid, "event": "left"})
        return True

    def offer(self, eval_id: int, genome_wire: Any, seed: int, sim: dict) -> None:
        """A simulated result was accepted: queue it for a robot if the plan says so."""
        if sim.get("failed"):
            return
        f = float(sim["fitness"])
        if self.plan.send == "champions":
            if not f > self.best:
                return
            self.best = f
            # only the latest champion is worth a trial: drop the older ones still queued
            self.queue.clear()
        elif self.plan.send != "every" or eval_id % self.plan.every:
            return
        self.queue.append({"eval_id": eval_id, "genome": genome_wire, "seed": int(seed),
                           "sim": {"fitness": f, "terms": dict(sim.get("terms", {}))}})

    def pump(self, now: float | None = None) -> list[tuple[str, bytes]]:
        """(key, payload) requests for idle robots."""
        now = time.time() if now is None else now
        out = []
        for r in self.robots.values():
            if r.trial is None and self.queue:
                it = self.queue.popleft()
                r.trial, r.sent = it, now
                item = {"eval_id": it["eval_id"], "attempt": 1, "seed": it["seed"],
                        "genome": it["genome"], "deadline": now + self.plan.deadline_s}
                msg = P.make_eval_request(self.run, self.cid, r.wid, self.plan.hash, [item])
                out.append((P.key_worker_eval(self.run, r.wid), P.pack(msg)))
                self.sent += 1
                self._log("/robot_dispatch", {"eval_id": it["eval_id"], "robot": r.wid})
        return out

    def handle(self, msg: dict) -> bool:
        """True if ``msg`` (a decoded eval_res / eval_nack) came from one of our robots."""
        r = self.robots.get(msg["worker"])
        if r is None:
            return False
        for it in msg["items"]:
            trial = r.trial
            if trial is None or it.get("eval_id") != trial["eval_id"]:
                continue
            if msg["t"] == "eval_nack":
                self._result(r, trial, {"fitness": -math.inf, "terms": {}, "failed": True,
                                        "reason": f"refused: {it['reason']}"})
                continue
            bad = P.check_result_item(it)
            res = it if bad is None else {"fitness": -math.inf, "terms": {}, "failed": True,
                                          "reason": f"invalid result: {bad.detail}"}
            self._result(r, trial, res)
        return True

    def expire(self, now: float | None = None) -> None:
        now = time.time() if now is None else now
        for r in self.robots.values():
            if r.trial is not None and now > r.sent + self.plan.deadline_s:
                self._result(r, r.trial, {"fitness": -math.inf, "terms": {}, "failed": True,
                                          "reason": f"no answer within {self.plan.deadline_s:g} s"})

    def busy(self) -> bool:
        """Trials in flight, or queued with a robot free to take them (the run waits)."""
        return any(r.trial is not None or self.queue for r in self.robots.values())

    def _result(self, r: _Robot, trial: dict, res: dict) -> None:
        r.trial = None
        self.answered += 1
        sim = trial["sim"]
        rec = {"eval_id": trial["eval_id"], "robot": r.wid, "fitness": float(res["fitness"]),
               "terms": dict(res.get("terms", {})), "failed": bool(res["failed"]),
               "reason": str(res.get("reason", "")), "sim": sim,
               "gap": (float(res["fitness"]) - sim["fitness"]) if not res["failed"] else None}
        for k in ("info", "trace"):
            if k in res:
                rec[k] = res[k]
        log.info("coordinator %s: robot %s, eval %d: %s (simulated %.3f)", self.cid, r.wid,
                 trial["eval_id"], rec["reason"] or f"fitness {rec['fitness']:.3f}, "
                 f"gait {rec.get('info', {}).get('gait', '?')}", sim["fitness"])
        self._log("/robot_result", rec)

    def _log(self, topic: str, rec: dict) -> None:
        if self.write is not None:
            self.write(topic, rec)
