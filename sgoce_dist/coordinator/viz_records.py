"""One streaming pass over a run log: summary counters and the record of one evaluation.

Used by ``sgoce inspect``, ``replay`` and ``export``. Works on a log cut by a crash (the
streaming reader stops at the damaged tail) and keeps memory bounded: genomes are held
only while their evaluation is open, and for the one evaluation asked for.
"""

from __future__ import annotations

import math
import os
from collections import Counter, defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .log import LogProblem, read_log


@dataclass
class WorkerSummary:
    results: int = 0
    failed: int = 0
    deadlines: int = 0
    eval_s: float = 0.0          # sum of worker-side evaluation times
    latency_s: float = 0.0       # sum of round-trip latencies
    first_ns: int = 0
    last_ns: int = 0
    events: list[str] = field(default_factory=list)

    def rate(self) -> float:
        dt = (self.last_ns - self.first_ns) / 1e9
        return (self.results - 1) / dt if dt > 0 and self.results > 1 else float("nan")


@dataclass
class IslandSummary:
    results: int = 0
    failed: int = 0
    best: float = -math.inf
    ring: np.ndarray | None = None


@dataclass
class EvalRecord:
    eval_id: int
    request: dict | None = None
    result: dict | None = None
    failure: dict | None = None


@dataclass
class LogSummary:
    path: str
    size: int = 0
    header: dict | None = None
    summary: dict | None = None
    topics: Counter = field(default_factory=Counter)
    requested: int = 0
    results: int = 0
    failed_results: int = 0
    failures: int = 0
    retries: int = 0
    dropped: int = 0
    rejections: Counter = field(default_factory=Counter)
    first_ns: int = 0
    last_ns: int = 0
    first_result_ns: int = 0
    last_result_ns: int = 0
    workers: dict[str, WorkerSummary] = field(default_factory=lambda: defaultdict(WorkerSummary))
    islands: dict[int, IslandSummary] = field(default_factory=lambda: defaultdict(IslandSummary))
    champions: list[dict] = field(default_factory=list)  # each improvement of the best
    problem: LogProblem | None = None  # how the file ended, if not at its footer
    history: list[dict] = field(default_factory=list)  # every ``history_every`` integrations
    integrated: int = 0
    migrations: Counter = field(default_factory=Counter)
    wanted: EvalRecord | None = None    # the evaluation asked for (id or "champion")
    robot: list[dict] = field(default_factory=list)  # /robot_result records, without traces

    @property
    def truncated(self) -> bool:
        return self.summary is None

    @property
    def total(self) -> int:
        """Evaluations the run asked for in all (initial population + budget)."""
        h = self.header or {}
        evo = dict((h.get("experiment") or {}).get("evolution", {}))
        try:  # the EA's defaults where the experiment leaves them out
            from ..core.evolve import EAConfig

            cfg = EAConfig.from_dict({k: v for k, v in evo.items()
                                      if k in EAConfig.__dataclass_fields__})
            pop, isl = cfg.pop_size, cfg.n_islands
        except Exception:
            pop, isl = int(evo.get("pop_size", 0)), int(evo.get("n_islands", 1))
        return int(h.get("budget", 0)) + pop * isl

    def rate(self) -> float:
        dt = (self.last_result_ns - self.first_result_ns) / 1e9
        return (self.results - 1) / dt if dt > 0 and self.results > 1 else float("nan")


def scan(path: str | os.PathLike, want: int | str | None = None,
         progress: Callable[[LogSummary], None] | None = None,
         history_every: int = 0) -> LogSummary:
    """Read the log once. ``want``: an eval id or ``"champion"`` (best logged result,
    earliest on ties; failed results never count) whose request/result to keep.
    ``history_every`` > 0: every that many integrated evaluations (and at the end),
    append to ``history`` the evaluations integrated, the best and median fitness over the
    rings' finite slots, the number of failed or not yet filled slots, and the time."""
    s = LogSummary(os.fspath(path), size=os.path.getsize(path))
    pending: dict[int, dict] = {}      # open requests (genome kept until the result)
    want_id = int(want) if want is not None and want != "champion" else None
    if want_id is not None:
        s.wanted = EvalRecord(want_id)
    best_result = -math.inf
    ring_size = 0
    problems: list[LogProblem] = []
    for n, (topic, m, t) in enumerate(read_log(path, problems), 1):
        s.topics[topic] += 1
        if not s.first_ns or t < s.first_ns:  # a resumed log's copied prefix is older
            s.first_ns = t
        s.last_ns = max(s.last_ns, t)
        if topic == "/robot_result":
            s.robot.append({k: v for k, v in m.items() if k != "trace"})
        elif topic == "/request":
            if m.get("new", True):
                s.requested += 1
                eid = int(m["eval_id"])
                pending[eid] = m
                if want_id == eid:
                    s.wanted.request = m  # type: ignore[union-attr]
        elif topic == "/result":
            eid = int(m["eval_id"])
            s.results += 1
            if not s.first_result_ns:
                s.first_result_ns = t
            s.last_result_ns = t
            w = s.workers[str(m.get("worker", ""))]
            w.results += 1
            if not w.first_ns:
                w.first_ns = t
            w.last_ns = t
            if m.get("t_end") is not None and m.get("t_start") is not None:
                w.eval_s += float(m["t_end"]) - float(m["t_start"])
            w.latency_s += float(m.get("latency", 0.0) or 0.0)
            req = pending.pop(eid, None)
            isl = int(m.get("island", req.get("island", 0) if req else 0))
            st = s.islands[isl]
            st.results += 1
            f = float(m["fitness"])
            if m.get("failed") or not math.isfinite(f):
                s.failed_results += 1
                w.failed += 1
                st.failed += 1
            else:
                st.best = max(st.best, f)
                if f > best_result or (f == best_result and s.wanted is not None
                                       and eid < s.wanted.eval_id):
                    best_result = f
                    if want == "champion":
                        s.wanted = EvalRecord(eid, req, m)
            if want_id == eid and s.wanted.result is None:  # type: ignore[union-attr]
                s.wanted.result = m  # type: ignore[union-attr]
        elif topic == "/failure":
            s.failures += 1
            eid = int(m["eval_id"])
            pending.pop(eid, None)
            if want_id == eid:
                s.wanted.failure = m  # type: ignore[union-attr]
        elif topic == "/dispatch":
            s.retries += sum(1 for _e, a in m.get("items", ()) if a > 1)
        elif topic == "/dropped":
            s.dropped += 1
        elif topic == "/rejection":  # rate-limited records carry their reason's count
            r = str(m.get("reason", "?"))
            s.rejections[r] = max(s.rejections[r] + 1, int(m.get("count", 0)))
        elif topic == "/worker":
            w = s.workers[str(m.get("worker", ""))]
            if m.get("event") == "deadline":
                w.deadlines += 1
            else:
                w.events.append(str(m.get("event")))
        elif topic == "/event":
            for e in m.get("events", ()):
                typ = e.get("type")
                if typ in ("init", "replace", "discard"):
                    s.integrated += 1
                if typ in ("init", "replace"):
                    isl, slot, f = int(e["island"]), int(e["slot"]), float(e["fitness"])
                    st = s.islands[isl]
                    if st.ring is None:
                        st.ring = np.full(max(ring_size, slot + 1), -np.inf)
                    if slot >= st.ring.size:
                        st.ring = np.concatenate([st.ring, np.full(slot + 1 - st.ring.size,
                                                                   -np.inf)])
                    st.ring[slot] = f
                    best = s.champions[-1]["fitness"] if s.champions else -math.inf
                    if f > best:
                        s.champions.append({"eval_id": int(e["eval_id"]), "island": isl,
                                            "fitness": f, "integrated": s.integrated,
                                            "t_s": (t - s.first_ns) / 1e9})
                elif typ == "migrate":
                    s.migrations[str(e.get("source", "local"))] += 1
                if (history_every and typ in ("init", "replace", "discard")
                        and s.integrated % history_every == 0):
                    s.history.append(_history_row(s, t))
        elif topic == "/migration":
            s.migrations[f"record {m.get('direction')}"] += 1
        elif topic == "/run":
            if s.header is None:
                s.header = m
                evo = (m.get("experiment") or {}).get("evolution", {})
                ring_size = int(evo.get("pop_size", 0))
        elif topic == "/summary":
            s.summary = m
            for r, c in dict(m.get("rejections") or {}).items():  # the exact counts
                s.rejections[str(r)] = int(c)
        if progress is not None and n % 2000 == 0:
            progress(s)
    s.problem = problems[0] if problems else None
    if history_every and s.integrated and (not s.history
                                           or s.history[-1]["evaluations"] != s.integrated):
        s.history.append(_history_row(s, s.last_ns))
    if progress is not None:
        progress(s)
    return s


class ScanProgress:
    """A :class:`~sgoce_dist.progress.ProgressLine` over a scan (evaluations read).

    Quiet for short scans: nothing is shown before ``after_s`` seconds have passed.
    """

    def __init__(self, label: str, stream: Any = None, after_s: float = 2.0) -> None:
        import time

        self.label, self.stream, self.after_s = label, stream, after_s
        self.t0 = time.monotonic()
        self.line: Any = None
        self._clock = time.monotonic

    def __call__(self, s: LogSummary, final: bool = False) -> None:
        if self._clock() - self.t0 < self.after_s:
            return
        if self.line is None:
            from ..progress import ProgressLine

            self.line = ProgressLine(max(s.total, 1), self.label, stream=self.stream)
            self.line.t0 = self.t0
        best = s.champions[-1]["fitness"] if s.champions else -math.inf
        self.line.update(s.results + s.failures, best,
                         extra=f"{s.size / 1e6:.1f} MB log", final=final)

    def finish(self, s: LogSummary) -> None:
        if self.line is not None:
            self(s, final=True)


def _history_row(s: LogSummary, t: int) -> dict:
    rings = [st.ring for st in s.islands.values() if st.ring is not None]
    ring = np.concatenate(rings) if rings else np.zeros(0)
    fin = ring[np.isfinite(ring)]
    return {"evaluations": s.integrated, "t_s": (t - s.first_ns) / 1e9,
            "best": float(fin.max()) if fin.size else math.nan,
            "median": float(np.median(fin)) if fin.size else math.nan,
            "failed_or_empty": int(ring.size - fin.size)}
