"""Static figures of an evaluation trace, as PNG (the paper's Figure 9 and friends).

* :func:`gait_raster`: a dot per cycle while a leg is raised (legs numbered as in the
  paper's Figure 1: L1 L2 L3 R1 R2 R3), with unstable cycles shaded.
* :func:`distance_plot`: distance from the start over time.
* :func:`trajectory_plot`: the centre-of-mass path seen from above, with the
  environment's obstacles and odour sources.
* :func:`trajectories_page`: one such panel per arena on one page (the paper's Figures
  21 and 24), each titled with what happened.

matplotlib (Agg backend, no display) draws them: a well-kept plotting library beats
hand-written rasterisation for figures with axes and labels.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from sgoce_dist.sim.environment import Circle, Environment  # noqa: E402
from sgoce_dist.sim.trace import Trace  # noqa: E402


def _save(fig, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def gait_raster(trace: Trace, path: str | Path, title: str = "") -> Path:
    """Write the leg-up raster of ``trace`` (paper Figure 9) to ``path``."""
    T = trace.cycles
    fig, ax = plt.subplots(figsize=(8, 2.2))
    for row in range(len(trace.legs)):
        t = np.flatnonzero(trace.leg_up[row])
        ax.plot(t, np.full(t.size, row), "|", color="k", markersize=6, markeredgewidth=0.8)
    unstable = ~trace.stable.astype(bool)
    key = [Line2D([], [], color="k", marker="|", linestyle="", markersize=6,
                  label="foot raised in that cycle")]
    if unstable.any():
        ax.fill_between(np.arange(T), -0.5, len(trace.legs) - 0.5, where=unstable,
                        color="tab:red", alpha=0.15, step="mid")
        key.append(Patch(color="tab:red", alpha=0.15, label="unstable (torso unsupported)"))
    ax.legend(handles=key, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7,
              frameon=False)
    ax.set_yticks(range(len(trace.legs)), trace.legs)
    ax.set_ylabel("leg")
    ax.set_ylim(len(trace.legs) - 0.5, -0.5)
    ax.set_xlim(0, max(T, 1))
    ax.set_xlabel(f"cycle ({trace.dt * 1000:.0f} ms)")
    ax.set_title(title or "leg raised (dot) per cycle", fontsize=9)
    return _save(fig, path)


def distance_plot(trace: Trace, path: str | Path, title: str = "") -> Path:
    """Write distance from the start (m) against time (s) to ``path``."""
    d = np.hypot(*(trace.com[:, :2] - trace.com[0, :2]).T) if trace.cycles else np.zeros(0)
    fig, ax = plt.subplots(figsize=(5, 3))
    ax.plot(np.arange(trace.cycles) * trace.dt, d, color="tab:blue")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("distance from start (m)")
    ax.set_title(title or "distance covered", fontsize=9)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def _arena(ax, trace: Trace | None, env: Environment | None) -> list:
    """Draw the arena and the path; returns the legend's handles for what was drawn."""
    key = []
    if env is not None:
        for ob in env.obstacles:
            if isinstance(ob, Circle):
                ax.add_patch(plt.Circle((ob.x, ob.y), ob.radius, color="0.6"))
            else:
                ax.add_patch(plt.Polygon(np.asarray(ob.vertices), color="0.6"))
        if env.obstacles:
            key.append(Patch(color="0.6", label="obstacle"))
        for s in env.sources:
            ax.plot(s.x, s.y, "*", color="tab:orange", markersize=12)
        if env.sources:
            key.append(Line2D([], [], marker="*", color="tab:orange", linestyle="",
                              markersize=10, label="odour source (goal)"))
    if trace is not None and trace.cycles:
        ax.plot(trace.com[:, 0], trace.com[:, 1], color="tab:blue")
        ax.plot(*trace.com[0, :2], "o", color="tab:green")
        ax.plot(*trace.com[-1, :2], "s", color="tab:red")
        key += [Line2D([], [], color="tab:blue", label="centre of mass"),
                Line2D([], [], marker="o", color="tab:green", linestyle="", label="start"),
                Line2D([], [], marker="s", color="tab:red", linestyle="", label="end")]
    ax.set_aspect("equal", adjustable="datalim")
    ax.xaxis.set_major_locator(MaxNLocator(5))  # metres: a few ticks that never overlap
    ax.yaxis.set_major_locator(MaxNLocator(5))
    ax.grid(alpha=0.3)
    return key


def trajectory_plot(trace: Trace, path: str | Path, env: Environment | None = None,
                    title: str = "") -> Path:
    """Write the centre-of-mass path seen from above (with ``env``'s objects)."""
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    key = _arena(ax, trace, env)
    ax.legend(handles=key, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7,
              frameon=False)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or "trajectory (from above)", fontsize=9)
    return _save(fig, path)


def trajectories_page(panels: list, path: str | Path, title: str = "") -> Path:
    """One top view per ``(name, trace, env, row)`` panel (``row``: ``reached``,
    ``collided``, ``t_end``), start green, end red, obstacles grey, goal orange."""
    n = len(panels)
    cols = min(3, n)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.6 * rows), squeeze=False)
    key: list = []
    for ax, (name, trace, env, row) in zip(axes.ravel(), panels, strict=False):
        drawn = _arena(ax, trace, env)
        key = drawn if len(drawn) > len(key) else key
        what = "COLLIDED" if row.get("collided") else (
            "reached" if row.get("reached") else "missed") if row.get("goal", True) else (
            f"{row.get('distance', 0):.2f} m, stable {row.get('stable_fraction', 0):.0%}")
        ax.set_title(f"{name}: {what}, {row.get('t_end') or 0:.1f} s", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    fig.legend(handles=key, loc="lower center", ncol=len(key), fontsize=7, frameon=False,
               bbox_to_anchor=(0.5, -0.02))
    fig.suptitle(title, fontsize=9)
    return _save(fig, path)
