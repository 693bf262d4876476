"""A run's state rebuilt from its log records: one reducer for every reader.

:meth:`RunState.apply` takes one record (topic, message, log time in ns) of the stream
the coordinator writes (:mod:`.log`) and updates the counters, the rings, the workers and
the champion. The live monitor (:mod:`.monitor`, fed as the records are written) and the
log scan behind ``sgoce inspect``, ``replay``, ``export`` and the reports
(:mod:`.viz_records`, fed from a file) both fold the stream through it, so they cannot
disagree on what a record means. (Resume feeds the same records to the Evolver itself:
its state is the population, rebuilt by ``Coordinator.replay``.)

Memory stays bounded: a requested evaluation's record is kept only until it is
integrated, discarded or given up.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.evolver import champion_key

INTEGRATING = ("init", "replace", "discard", "reeval")   # event types that integrate one evaluation
GONE = ("left", "refused", "timeout")          # /worker events after which it is not alive


@dataclass
class WorkerStats:
    """One worker, as its records tell it."""

    results: int = 0
    failed: int = 0               # results that said failed
    deadlines: int = 0            # attempts that expired on it
    eval_s: float = 0.0           # sum of worker-side evaluation times
    latency_s: float = 0.0        # sum of round-trip latencies
    first_ns: int = 0
    last_ns: int = 0
    events: list[str] = field(default_factory=list)   # joined, left, quarantined, ...
    alive: bool = True

    def rate(self) -> float:
        dt = (self.last_ns - self.first_ns) / 1e9
        return (self.results - 1) / dt if dt > 0 and self.results > 1 else float("nan")


@dataclass
class IslandStats:
    """One local island: results, and its ring (NaN: not evaluated yet, -inf: failed)."""

    results: int = 0
    failed: int = 0
    best: float = -math.inf
    ring: np.ndarray | None = None


@dataclass
class Happening:
    """Something a reader may want to say or show: ``kind`` is ``champion`` (a new best
    integrated evaluation, ``data`` = :attr:`RunState.champion`) or ``immigrant_best`` (an
    immigrant from another coordinator beats the best, ``data`` = its event)."""

    kind: str
    data: dict


class RunState:
    """The state of one run's record stream (module docstring)."""

    def __init__(self) -> None:
        self.header: dict | None = None
        self.summary: dict | None = None
        self.experiment: dict = {}
        self.n_islands, self.pop_size, self.island_base = 1, 0, 0
        self.topics: Counter = Counter()
        self.first_ns = self.last_ns = 0
        self.first_result_ns = self.last_result_ns = 0
        self.requested = 0          # new evaluations asked
        self.results = 0            # /result records (valid answers)
        self.failed_results = 0     # of which failed or non-finite
        self.failures = 0           # evaluations given up (/failure)
        self.retries = 0            # attempts after the first, dispatched
        self.dropped = 0            # late duplicates
        self.rejections: Counter = Counter()   # by reason (running counts)
        self.rejections_total = 0
        self.integrated = 0
        self.best = -math.inf
        self.best_evaluations = 1              # how many evaluations ``best`` is the mean of
        self.champion_evaluations = 1          # EAConfig.champion_evaluations of the run
        self.champion: dict | None = None      # the best integrated evaluation so far
        self.champion_records: dict = {}       # its {"request": m, "result": m} records
        self.champions: list[dict] = []        # each improvement of the best
        self.workers: dict[str, WorkerStats] = {}
        self.islands: dict[int, IslandStats] = {}
        self.migrations: Counter = Counter()
        self.robot: list[dict] = []            # /robot_result records, without traces
        self.pending: dict[int, dict] = {}     # eval id -> {"request": m, "result": m}
        # called after each integrating event with the record's time (scan's history)
        self.on_integrated: Any = None

    # ------------------------------------------------------------------ parts
    def worker(self, wid: str) -> WorkerStats:
        w = self.workers.get(wid)
        if w is None:
            w = self.workers[wid] = WorkerStats()
        return w

    def island(self, isl: int) -> IslandStats:
        st = self.islands.get(isl)
        if st is None:
            st = self.islands[isl] = IslandStats()
        return st

    def ring(self, isl: int, slot: int = -1) -> np.ndarray:
        """Island ``isl``'s ring, grown to hold ``slot``."""
        st = self.island(isl)
        size = max(self.pop_size, slot + 1)
        if st.ring is None:
            st.ring = np.full(size, np.nan)
        elif st.ring.size < size:
            st.ring = np.concatenate([st.ring, np.full(size - st.ring.size, np.nan)])
        return st.ring

    def rings(self) -> list[np.ndarray]:
        """The rings of the local islands 0 .. n_islands - 1."""
        return [self.ring(i) for i in range(self.n_islands)]

    # ------------------------------------------------------------------ reducer
    def apply(self, topic: str, m: Mapping, t: int) -> list[Happening]:
        """Fold one record in; returns what happened that a reader may show."""
        self.topics[topic] += 1
        if not self.first_ns or t < self.first_ns:  # a resumed log's copied prefix is older
            self.first_ns = t
        self.last_ns = max(self.last_ns, t)
        fold = _FOLDS.get(topic)
        return (fold(self, m, t) or []) if fold is not None else []

    def _run(self, m: Mapping, t: int) -> None:
        if self.header is not None:
            return
        self.header = dict(m)
        self.experiment = dict(m.get("experiment") or {})
        evo = dict(self.experiment.get("evolution", {}))
        try:  # the EA's defaults where the experiment leaves them out
            from ..core.evolve import EAConfig

            cfg = EAConfig.from_dict({k: v for k, v in evo.items()
                                      if k in EAConfig.__dataclass_fields__})
            self.n_islands, self.pop_size = cfg.n_islands, cfg.pop_size
            self.champion_evaluations = cfg.champion_evaluations
        except Exception:
            self.n_islands = int(evo.get("n_islands", 1))
            self.pop_size = int(evo.get("pop_size", 0))
        self.island_base = int(m.get("island_base", 0) or 0)

    def _request(self, m: Mapping, t: int) -> None:
        if m.get("new", True):
            self.requested += 1
            self.pending[int(m["eval_id"])] = {"request": m}

    def _result(self, m: Mapping, t: int) -> None:
        eid = int(m["eval_id"])
        self.results += 1
        if not self.first_result_ns:
            self.first_result_ns = t
        self.last_result_ns = t
        w = self.worker(str(m.get("worker", "")))
        w.results += 1
        if not w.first_ns:
            w.first_ns = t
        w.last_ns = t
        if m.get("t_end") is not None and m.get("t_start") is not None:
            w.eval_s += float(m["t_end"]) - float(m["t_start"])
        w.latency_s += float(m.get("latency", 0.0) or 0.0)
        p = self.pending.get(eid)
        req = (p or {}).get("request") or {}
        if p is not None:
            p["result"] = m
        st = self.island(int(m.get("island", req.get("island", 0))))
        st.results += 1
        f = float(m["fitness"])
        if m.get("failed") or not math.isfinite(f):
            self.failed_results += 1
            w.failed += 1
            st.failed += 1
        else:
            st.best = max(st.best, f)

    def _failure(self, m: Mapping, t: int) -> None:
        self.failures += 1
        self.pending.pop(int(m["eval_id"]), None)

    def _dispatch(self, m: Mapping, t: int) -> None:
        self.retries += sum(1 for _e, a in m.get("items", ()) if a > 1)

    def _dropped(self, m: Mapping, t: int) -> None:
        self.dropped += 1

    def _rejection(self, m: Mapping, t: int) -> None:
        # rate-limited records carry their reason's running count and the total
        r = str(m.get("reason", "?"))
        self.rejections[r] = max(self.rejections[r] + 1, int(m.get("count", 0)))
        self.rejections_total = max(self.rejections_total + 1, int(m.get("total", 0)))

    def _worker(self, m: Mapping, t: int) -> None:
        w = self.worker(str(m.get("worker", "")))
        ev = str(m.get("event"))
        if ev == "deadline":
            w.deadlines += 1
            return
        w.events.append(ev)
        w.alive = ev not in GONE

    def _event(self, m: Mapping, t: int) -> list[Happening]:
        out = []
        for e in m.get("events", ()):
            typ = e.get("type")
            if typ in INTEGRATING:
                self.integrated += 1
                p = self.pending.pop(int(e["eval_id"]), None)
                if typ != "discard" and not e.get("stale", False):
                    h = self._placed(e, p, t)
                    if h is not None:
                        out.append(h)
                if self.on_integrated is not None:
                    self.on_integrated(self, t)
            elif typ == "migrate":
                self.migrations[str(e.get("source", "local"))] += 1
                f = float(e["fitness"])
                isl, slot = e.get("island_to"), int(e.get("slot_to", -1))
                if isinstance(isl, int) and 0 <= isl < self.n_islands and slot >= 0:
                    self.ring(isl, slot)[slot] = f
                if f > self.best and e.get("source") == "external":
                    self.best, self.best_evaluations = f, 1
                    out.append(Happening("immigrant_best", dict(e)))
        return out

    def _placed(self, e: Mapping, p: dict | None, t: int) -> Happening | None:
        isl, slot, f = int(e["island"]), int(e["slot"]), float(e["fitness"])
        self.ring(isl, slot)[slot] = f
        n, need = int(e.get("evaluations", 1)), self.champion_evaluations
        if not champion_key(f, n, need) > champion_key(self.best, self.best_evaluations, need):
            return None          # earliest on ties: the Evolver's rule
        self.best, self.best_evaluations = f, n
        req, res = (p or {}).get("request") or {}, (p or {}).get("result") or {}
        ch: dict[str, Any] = {}
        if "genome" in req:
            ch.update(genome=req["genome"], seed=int(req.get("seed", 0)),
                      island=int(req.get("island", 0)))
        if res:
            ch.update(terms=res.get("terms", {}), logged_fitness=res.get("fitness"),
                      worker=res.get("worker"))
        ch.update(eval_id=int(e["eval_id"]), fitness=f, evaluations=n,
                  island=self.island_base + isl,
                  event=self.integrated, t=t)
        self.champion, self.champion_records = ch, dict(p or {})
        self.champions.append({"eval_id": ch["eval_id"], "island": isl, "fitness": f,
                               "evaluations": n, "integrated": self.integrated,
                               "t_s": (t - self.first_ns) / 1e9})
        return Happening("champion", ch)

    def _migration(self, m: Mapping, t: int) -> None:
        self.migrations[f"record {m.get('direction')}"] += 1

    def _summary(self, m: Mapping, t: int) -> None:
        self.summary = dict(m)
        exact = dict(m.get("rejections") or {})
        for r, c in exact.items():  # the exact counts
            self.rejections[str(r)] = int(c)
        if exact:
            self.rejections_total = max(self.rejections_total, sum(int(c)
                                                                   for c in exact.values()))

    def _robot_result(self, m: Mapping, t: int) -> None:
        self.robot.append({k: v for k, v in m.items() if k != "trace"})


_FOLDS = {"/run": RunState._run, "/request": RunState._request, "/result": RunState._result,
          "/failure": RunState._failure, "/dispatch": RunState._dispatch,
          "/dropped": RunState._dropped, "/rejection": RunState._rejection,
          "/worker": RunState._worker, "/event": RunState._event,
          "/migration": RunState._migration, "/summary": RunState._summary,
          "/robot_result": RunState._robot_result}
