"""One streaming pass over a run log: its :class:`~.runstate.RunState` (the reducer the
live monitor uses too) and the record of one evaluation.

Used by ``sgoce inspect``, ``replay`` and ``export``. Works on a log cut by a crash (the
streaming reader stops at the damaged tail) and keeps memory bounded: genomes are held
only while their evaluation is open, and for the one evaluation asked for.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .log import LogProblem, read_log
from .runstate import RunState


@dataclass
class EvalRecord:
    eval_id: int
    request: dict | None = None
    result: dict | None = None
    failure: dict | None = None


class LogSummary(RunState):
    """What one pass over a log found: the :class:`~.runstate.RunState` of its records,
    plus the file, how it ended, the evaluation asked for and the history."""

    def __init__(self, path: str, size: int = 0) -> None:
        super().__init__()
        self.path, self.size = path, size
        self.problem: LogProblem | None = None  # how the file ended, if not at its footer
        self.history: list[dict] = []   # every ``history_every`` integrations
        self.wanted: EvalRecord | None = None   # the evaluation asked for (id or "champion")

    def rate(self) -> float:
        dt = (self.last_result_ns - self.first_result_ns) / 1e9
        return (self.results - 1) / dt if dt > 0 and self.results > 1 else float("nan")

    @property
    def truncated(self) -> bool:
        return self.summary is None

    @property
    def total(self) -> int:
        """Evaluations the run asked for in all (initial population + budget)."""
        return int((self.header or {}).get("budget", 0)) + self.pop_size * self.n_islands


def scan(path: str | os.PathLike, want: int | str | None = None,
         progress: Callable[[LogSummary], None] | None = None,
         history_every: int = 0) -> LogSummary:
    """Read the log once. ``want``: an eval id or ``"champion"`` (best logged result,
    earliest on ties; failed results never count; with re-evaluation, the evaluation that
    made the run's champion) whose request/result to keep.
    ``history_every`` > 0: every that many integrated evaluations (and at the end),
    append to ``history`` the evaluations integrated, the best and median fitness over the
    rings' finite slots, the number of failed or not yet filled slots, and the time."""
    s = LogSummary(os.fspath(path), size=os.path.getsize(path))
    want_id = int(want) if want is not None and want != "champion" else None
    if want_id is not None:
        s.wanted = EvalRecord(want_id)
    best_result = -math.inf
    if history_every:
        def history(st: RunState, t: int) -> None:
            if st.integrated % history_every == 0:
                s.history.append(_history_row(s, t))

        s.on_integrated = history
    problems: list[LogProblem] = []
    for n, (topic, m, t) in enumerate(read_log(path, problems), 1):
        if topic == "/result":   # what the reducer does not keep: the wanted evaluation
            eid = int(m["eval_id"])
            req = (s.pending.get(eid) or {}).get("request")
            f = float(m["fitness"])
            if not m.get("failed") and math.isfinite(f) and (
                    f > best_result or (f == best_result and s.wanted is not None
                                        and eid < s.wanted.eval_id)):
                best_result = f
                if want == "champion":
                    s.wanted = EvalRecord(eid, req, m)
            if want_id == eid and s.wanted.result is None:  # type: ignore[union-attr]
                s.wanted.result = m  # type: ignore[union-attr]
        elif want_id is not None and topic == "/request" and m.get("new", True) \
                and int(m["eval_id"]) == want_id:
            s.wanted.request = m  # type: ignore[union-attr]
        elif want_id is not None and topic == "/failure" and int(m["eval_id"]) == want_id:
            s.wanted.failure = m  # type: ignore[union-attr]
        s.apply(topic, m, t)
        if progress is not None and n % 2000 == 0:
            progress(s)
    s.problem = problems[0] if problems else None
    if want == "champion" and s.champion_evaluations > 1 and s.champion is not None:
        # re-evaluation: the champion is a mean, not the best single result; keep the
        # evaluation that made it champion
        r = s.champion_records
        s.wanted = EvalRecord(int(s.champion["eval_id"]), r.get("request"), r.get("result"))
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
