"""The progress line's rate: over a sliding window, never from a first or replayed count."""

from __future__ import annotations

import io
import math

from sgoce_dist.progress import RATE_WINDOW_S, ProgressLine


def test_rate_is_nan_until_a_second_passed_then_a_delta():
    p = ProgressLine(1000, stream=io.StringIO())
    assert math.isnan(p.rate(100, now=0.0)) and math.isnan(p.rate(150, now=0.5))
    assert p.rate(300, now=2.0) == 100.0                 # (300 - 100) / 2 s


def test_a_resumed_run_starts_at_its_own_pace():
    p = ProgressLine(100_000, stream=io.StringIO())
    assert math.isnan(p.rate(90_000, now=10.0))           # 90 000 replayed: no rate yet
    assert p.rate(90_040, now=12.0) == 20.0               # not 90 040 / 12 s


def test_old_samples_leave_the_window():
    p = ProgressLine(10_000, stream=io.StringIO())
    for t in range(0, 100, 5):                            # 10 evaluations/s, then 50/s
        p.rate(10 * t if t < 50 else 500 + 50 * (t - 50), now=float(t))
    assert p.rate(500 + 50 * 50, now=100.0) == 50.0       # only the last ~30 s count
    assert RATE_WINDOW_S == 30.0


def test_the_line_shows_a_dash_before_there_is_a_rate():
    p = ProgressLine(10, stream=io.StringIO())
    assert "- evals/s" in p.format(0, float("nan"))
