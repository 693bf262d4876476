"""What a finished run leaves for a person: a short summary, ``history.csv``, ``history.png``.

Vocabulary (the same in the CLI, the progress line, ``summary.json``, ``inspect`` and the
docs): the **budget** counts *offspring events* (one offspring created, evaluated and
integrated); **evaluations** count every evaluation integrated: the initial population,
then one per offspring event (re-issued attempts of the same evaluation count once).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

from .viz_records import LogSummary, scan

HISTORY_ROWS = 200  # about this many rows in history.csv, whatever the run's length
RATE_ROWS = 10      # evaluations/s over this many rows (records come in batches)
MAX_TERMS = 8       # fitness terms shown in the summary line


def _g(v: Any) -> str:
    """A number for people: 6 significant digits, ``-`` when missing."""
    if v is None:
        return "-"
    v = float(v)
    return f"{v:.6g}" if math.isfinite(v) else ("-inf" if v < 0 else str(v))


def initial_population(s: LogSummary) -> int:
    """Evaluations of the initial population(s) (evaluations - budget)."""
    return max(0, s.total - int((s.header or {}).get("budget", 0)))


def write_history(s: LogSummary, out: Path) -> tuple[Path, Path | None]:
    """``history.csv`` (events, evaluations, seconds, best, median, failed or empty ring
    slots, evaluations/s over the last :data:`RATE_ROWS` rows) and its plot
    ``history.png``."""
    n0 = initial_population(s)
    rows = []
    for i, h in enumerate(s.history):
        back = s.history[max(0, i - RATE_ROWS)]  # a sliding window, never one record
        dt = h["t_s"] - back["t_s"]
        rate = (h["evaluations"] - back["evaluations"]) / dt if dt > 0 else math.nan
        rows.append({"events": max(0, h["evaluations"] - n0), **h, "evals_per_s": rate})
    path = out / "history.csv"
    cols = ("events", "evaluations", "t_s", "best", "median", "failed_or_empty",
            "evals_per_s")
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in rows:
            w.writerow([r[c] if isinstance(r[c], int) else f"{r[c]:.6g}" for c in cols])
    return path, _plot(rows, out / "history.png", s)


def _plot(rows: list[dict], path: Path, s: LogSummary) -> Path | None:
    if not rows:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h = s.header or {}
    name = ((h.get("experiment") or {}).get("experiment") or {}).get("name", "?")
    fig, ax = plt.subplots(figsize=(7, 3.6), dpi=110)
    ev = [r["events"] for r in rows]
    ax.plot(ev, [r["best"] for r in rows], label="best in the population", color="#1f77b4")
    ax.plot(ev, [r["median"] for r in rows], label="median (failed excluded)",
            color="#ff7f0e")
    ax.set_xlabel("offspring events (the budget)")
    ax.set_ylabel("fitness")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"run {h.get('run', '?')} · {name} · seed {h.get('seed', '?')}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def human_summary(s: LogSummary, log_path: Path, wall_s: float,
                  champion_eval: dict | None = None) -> list[str]:
    """The lines printed after a run (``champion_eval``: ``champion/eval.json`` of a
    simulated locomotion run, for distance, stability and gait)."""
    n0 = initial_population(s)
    budget = int((s.header or {}).get("budget", 0))
    lines = [f"done: {s.integrated} evaluations ({n0} initial + {max(0, s.integrated - n0)} "
             f"of {budget} offspring events), {s.failures + s.failed_results} failed, "
             f"{wall_s:.0f} s wall"]
    best = s.wanted if s.wanted is not None and s.wanted.result is not None else None
    if best is not None:
        r = best.result
        items = [(k, v) for k, v in sorted((r.get("terms") or {}).items())
                 if not k.startswith("env")]
        terms = ", ".join(f"{k} {_g(v)}" for k, v in items[:MAX_TERMS]) + (
            f", ... ({len(items)} terms: sgoce inspect)" if len(items) > MAX_TERMS else "")
        ch = s.champion if s.champion_evaluations > 1 else None
        if ch is not None and ch.get("eval_id") == best.eval_id:   # re-evaluation: a mean
            lines.append(f"champion fitness {_g(ch['fitness'])} (mean of "
                         f"{ch.get('evaluations')} evaluations; eval {best.eval_id} scored "
                         f"{_g(r['fitness'])}" + (f": {terms}" if terms else "") + ")")
        else:
            lines.append(f"best fitness {_g(r['fitness'])} (eval {best.eval_id}"
                         + (f"; {terms}" if terms else "") + ")")
    gait = (champion_eval or {}).get("gait") or {}
    if "distance" in gait:
        same = "bit-identical" if champion_eval.get("identical") else "NOT identical"
        lines.append(f"champion re-simulated ({same}): {_g(gait['distance'])} m, stable "
                     f"{100 * float(gait.get('stable_fraction', 0)):.0f} % of the time, "
                     f"{gait.get('falls', '-')} falls, gait {gait.get('class', '-')}")
    lines.append(f"inspect: sgoce inspect {log_path}")
    kind = (((s.header or {}).get("experiment") or {}).get("evaluator") or {}).get("kind")
    if kind == "sim":  # what replay can re-simulate
        lines += [f"replay:  sgoce replay {log_path} --eval champion [--png DIR]",
                  f"watch:   sgoce replay {log_path} --eval champion --rerun serve"]
    return lines


def report(log_path: Path, out: Path, wall_s: float,
           evaluations: int) -> tuple[LogSummary, list[str]]:
    """Scan the finished log of a run of ``evaluations``; write the history files into
    ``out``; return the scan and the summary lines."""
    every = max(1, int(evaluations) // HISTORY_ROWS)
    s = scan(log_path, want="champion", history_every=every)
    write_history(s, out)
    champ = None
    ev = out / "champion" / "eval.json"
    if ev.exists():
        import json

        try:
            champ = json.loads(ev.read_text())
        except ValueError:
            champ = None
    return s, human_summary(s, log_path, wall_s, champ)
