"""A one-line terminal progress display: progress, evaluations/s, best fitness, ETA."""

from __future__ import annotations

import math
import sys
import time
from collections import deque
from typing import TextIO

RATE_WINDOW_S = 30.0  # the rate shown is over about this many seconds


class ProgressLine:
    """Rewrites one status line (``\\r`` on a terminal, one line per update otherwise).

    Args:
        total: units expected in all (for the percentage and the ETA).
        label: prefix of the line.
        unit: what is counted: ``"evaluations"`` (the coordinator: initial population
            included) or ``"events"`` (offspring events, the budget).
        stream: where to write (default: standard error).
        min_interval: seconds between two displayed updates (the last is always shown).
    """

    def __init__(self, total: int, label: str = "sgoce", stream: TextIO | None = None,
                 min_interval: float = 0.5, unit: str = "evaluations") -> None:
        self.total, self.label, self.unit = max(int(total), 0), label, unit
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.min_interval = min_interval if self.tty else max(min_interval, 5.0)
        self.t0 = time.monotonic()
        self._last = -math.inf
        self._samples: deque[tuple[float, int]] = deque()  # (time, done) for the rate

    def format(self, done: int, best: float, extra: str = "") -> str:
        """The status text for ``done`` units and the best fitness so far."""
        rate = self.rate(done)
        pct = 100.0 * done / self.total if self.total else 100.0
        left = (self.total - done) / rate if rate > 0 else math.inf
        eta = "?" if math.isinf(left) else f"{left:.0f}s"
        best_s = "-" if not math.isfinite(best) else f"{best:.4g}"
        per = "evals/s" if self.unit == "evaluations" else f"{self.unit}/s"
        rate_s = "-" if math.isnan(rate) else f"{rate:.1f}"
        text = (f"[{self.label}] {done}/{self.total} {self.unit} ({pct:.1f}%) {rate_s} {per} "
                f"best {best_s} ETA {eta}")
        return f"{text} | {extra}" if extra else text

    def rate(self, done: int, now: float | None = None) -> float:
        """Units per second over the last :data:`RATE_WINDOW_S` seconds of samples (NaN
        until a second has passed: never the first sample over a few microseconds, nor,
        after a resume, the replayed count over the time since start)."""
        now = time.monotonic() if now is None else now
        q = self._samples
        if not q or q[-1] != (now, done):
            q.append((now, done))
        while len(q) > 2 and now - q[1][0] >= RATE_WINDOW_S:
            q.popleft()
        t_old, d_old = q[0]
        return (done - d_old) / (now - t_old) if now - t_old >= 1.0 else math.nan

    def update(self, done: int, best: float, extra: str = "", final: bool = False) -> None:
        """Show the line if ``min_interval`` has passed (always when ``final``)."""
        now = time.monotonic()
        if not final and now - self._last < self.min_interval:
            return
        self._last = now
        line = self.format(done, best, extra)
        if self.tty:
            self.stream.write("\r" + line + "\x1b[K" + ("\n" if final else ""))
        else:
            self.stream.write(line + "\n")
        self.stream.flush()
