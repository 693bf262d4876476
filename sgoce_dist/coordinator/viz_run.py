"""Rerun views of the run itself: fitness curves, rings, rates, counts, progress, log.

Fed by the monitor from the run's log records (coordinator side, numpy only).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

ISLAND_COLOURS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40),
                  (148, 103, 189), (140, 86, 75), (227, 119, 194), (127, 127, 127)]
RATE_WINDOW_S = 30.0
"""Rates are evaluations counted over the last this many seconds of record time."""
FAILED = (230, 30, 30)
EMPTY = (215, 215, 215)
"""A slot not evaluated yet (NaN in the ring mirror), unlike a failed one (-inf)."""
VIRIDIS = np.array([(68, 1, 84), (71, 44, 122), (59, 81, 139), (44, 113, 142),
                    (33, 144, 141), (39, 173, 129), (92, 200, 99), (170, 220, 50),
                    (253, 231, 37)], float)
"""Anchors of the viridis map (perceptually uniform, never grey), evenly spaced on [0, 1]."""


def style_series(rec: Any, n_islands: int, island_base: int = 0) -> None:
    """Static series styles (colours, names) of the fitness curves."""
    import rerun as rr

    for i in range(island_base, island_base + n_islands):
        c = ISLAND_COLOURS[i % len(ISLAND_COLOURS)]
        rec.log(f"fitness/island{i}/best", rr.SeriesLines(colors=[c], names=[f"best {i}"],
                                                          widths=[2.0]), static=True)
        faded = tuple(int(v * 0.55 + 255 * 0.45) for v in c)
        rec.log(f"fitness/island{i}/median",
                rr.SeriesLines(colors=[faded], names=[f"median {i}"], widths=[1.0]),
                static=True)


def _finite(a: np.ndarray) -> np.ndarray:
    return a[np.isfinite(a)]


def colormap(u: np.ndarray) -> np.ndarray:
    """(n, 3) uint8 viridis colours of ``u`` in [0, 1]; ``u = -1`` (failed) is red,
    NaN (not evaluated yet) light grey."""
    u = np.asarray(u, float)
    x = np.clip(np.nan_to_num(u, nan=0.0), 0, 1) * (len(VIRIDIS) - 1)
    i = np.minimum(x.astype(int), len(VIRIDIS) - 2)
    f = (x - i)[:, None]
    c = VIRIDIS[i] * (1 - f) + VIRIDIS[i + 1] * f
    c[u < 0] = FAILED
    c[np.isnan(u)] = EMPTY
    return np.rint(c).astype(np.uint8)


def log_rings(rec: Any, rings: Sequence[np.ndarray], island_base: int = 0) -> None:
    """Best/median per island (scalars), each ring as a bar chart and on a circle, with a
    colour key (lowest, highest, failed); island ``i`` of ``rings`` is run-wide island
    ``island_base + i``."""
    import rerun as rr

    allf = _finite(np.concatenate([np.asarray(r, float) for r in rings])) if rings else []
    lo = float(np.min(allf)) if len(allf) else 0.0
    hi = float(np.max(allf)) if len(allf) else 1.0
    span = hi - lo if hi > lo else 1.0
    for i, f in enumerate(rings, start=island_base):
        f = np.asarray(f, float)
        fin = _finite(f)
        if fin.size:
            rec.log(f"fitness/island{i}/best", rr.Scalars([float(fin.max())]))
            rec.log(f"fitness/island{i}/median", rr.Scalars([float(np.median(f[~np.isnan(f)]))]))
        bars = np.where(np.isfinite(f), f, lo if fin.size else 0.0)
        rec.log(f"ring/island{i}", rr.BarChart(bars, color=ISLAND_COLOURS[i % 8]))
        # one circle per island, by run-wide index: the coordinators of one run that
        # stream into one recording draw concentric circles, not over each other
        n = f.size
        a = 2 * math.pi * np.arange(n) / max(n, 1)
        r0 = 1.0 + 0.35 * i
        u = np.where(np.isfinite(f), (f - lo) / span, np.where(np.isnan(f), np.nan, -1.0))
        rec.log(f"ring/circle/island{i}", rr.Points2D(
            np.stack([r0 * np.cos(a), r0 * np.sin(a)], axis=1), colors=colormap(u),
            radii=np.where(u >= 0, 0.02 + 0.05 * u, np.where(np.isnan(u), 0.015, 0.03))))
    if rings:
        # the key (this coordinator's range): a colour bar right of its outermost ring
        # (best at the top: y points down in 2-D views), failed below it
        kx = 1.0 + 0.35 * (island_base + len(rings) - 1) + 0.8
        u = np.linspace(1.0, 0.0, 11)
        rec.log(f"ring/circle/key{island_base}", rr.Points2D(
            np.column_stack([np.full(u.size + 1, kx), np.append(0.8 - 1.6 * u, 1.4)]),
            colors=colormap(np.append(u, -1.0)), radii=[0.08],
            labels=[f"best {hi:.4g}"] + [""] * 9 + [f"worst {lo:.4g}", "failed"],
            show_labels=True))


class RateWindow:
    """Evaluations per second over the last ``window_s`` of record time.

    ``rate`` is ``None`` until the samples span ``min_span_s``, so a sample taken
    milliseconds after the previous one (a final update at close) never makes a spike."""

    def __init__(self, window_s: float = RATE_WINDOW_S, min_span_s: float = 1.0) -> None:
        self.window_ns, self.min_ns = int(window_s * 1e9), int(min_span_s * 1e9)
        self.samples: list[tuple[int, int]] = []

    def add(self, t_ns: int, count: int) -> None:
        if self.samples and t_ns < self.samples[-1][0]:
            self.samples.clear()  # time went backwards (another log's records): restart
        self.samples.append((int(t_ns), int(count)))
        while len(self.samples) > 2 and self.samples[1][0] <= t_ns - self.window_ns:
            self.samples.pop(0)

    @property
    def rate(self) -> float | None:
        if len(self.samples) < 2:
            return None
        (t0, n0), (t1, n1) = self.samples[0], self.samples[-1]
        return (n1 - n0) / ((t1 - t0) / 1e9) if t1 - t0 >= self.min_ns else None


def log_rates(rec: Any, run_rate: float | None, worker_rates: Mapping[str, float | None]
              ) -> None:
    """The run's and each worker's evaluations/s (only once a window has a rate)."""
    import rerun as rr

    if run_rate is not None:
        rec.log("rate/run", rr.Scalars([float(run_rate)]))
    for wid, r in worker_rates.items():
        if r is not None:
            rec.log(f"rate/worker/{rr.escape_entity_path_part(wid)}", rr.Scalars([float(r)]))


COUNTS = ("integrated", "results", "in_flight", "workers")
PROBLEMS = ("failures", "rejections", "dropped", "reissued")


def log_totals(rec: Any, totals: Mapping[str, float],
               worker_failures: Mapping[str, float] | None = None) -> None:
    """Counts (``count/*``) and problems (``problems/*``, per worker too) as series."""
    import rerun as rr

    for group, keys in (("count", COUNTS), ("problems", PROBLEMS)):
        for k in keys:
            v = totals.get(k)
            if v is not None and math.isfinite(float(v)):
                rec.log(f"{group}/{k}", rr.Scalars([float(v)]))
    for wid, v in (worker_failures or {}).items():
        path = f"problems/worker/{rr.escape_entity_path_part(wid)}"
        rec.log(path, rr.SeriesLines(names=[f"{wid} failed"]), static=True)
        rec.log(path, rr.Scalars([float(v)]))


def progress_text(done: int, planned: int | None, budget: int | None, initial: int,
                  rate: float | None, best: float, workers: int | None,
                  in_flight: int | None, finished: bool = False) -> str:
    """The progress panel's markdown."""
    lines = ["# progress", ""]
    if planned:
        lines.append(f"* **{done} / {planned} evaluations** ({100.0 * done / planned:.1f} %)")
    else:
        lines.append(f"* **{done} evaluations**")
    if budget is not None:
        lines.append(f"* offspring events: {max(0, done - initial)} / {budget}")
    lines.append(f"* evaluations/s (last {RATE_WINDOW_S:.0f} s): "
                 + ("-" if rate is None else f"{rate:.3g}"))
    if finished:
        lines.append("* ETA: done")
    elif planned and rate:
        lines.append(f"* ETA: {max(0.0, (planned - done) / rate):.0f} s")
    else:
        lines.append("* ETA: -")
    if math.isfinite(best):
        lines.append(f"* best fitness: {best:.6g}")
    if workers is not None:
        lines.append(f"* workers: {workers}, in flight: {in_flight}")
    return "\n".join(lines)


def log_progress(rec: Any, text: str) -> None:
    import rerun as rr

    rec.log("progress", rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN))


def log_text(rec: Any, text: str, level: str = "INFO") -> None:
    import rerun as rr

    rec.log("log", rr.TextLog(text, level=level))
