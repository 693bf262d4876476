"""The static figures say what their marks mean (legends), whatever is drawn."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sgoce_dist.sim import figures
from sgoce_dist.sim.environment import Circle, Environment, OdourSource
from sgoce_dist.sim.trace import Trace


def _trace(T=100, unstable=True):
    up = np.zeros((6, T), bool)
    up[0, 10:20] = up[3, 30:40] = True
    stable = np.ones(T, bool)
    stable[50:60] = not unstable
    com = np.c_[np.linspace(0, 0.5, T), np.zeros(T), np.full(T, 0.1)]
    return Trace(dt=0.01, leg_up=up, com=com, stable=stable, speed=0.05, distance=0.5)


def _capture(monkeypatch):
    figs = []
    monkeypatch.setattr(figures, "_save", lambda fig, path: figs.append(fig) or Path(path))
    return figs


def _labels(fig):
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend()] + list(fig.legends)
    return [t.get_text() for lg in legends for t in lg.get_texts()]


def test_the_raster_explains_its_marks(monkeypatch, tmp_path):
    figs = _capture(monkeypatch)
    figures.gait_raster(_trace(), tmp_path / "r.png", title="run-x eval 3")
    figures.gait_raster(_trace(unstable=False), tmp_path / "s.png")
    assert _labels(figs[0]) == ["foot raised in that cycle", "unstable (torso unsupported)"]
    assert _labels(figs[1]) == ["foot raised in that cycle"]
    assert figs[0].axes[0].get_title() == "run-x eval 3"


def test_trajectories_name_every_colour(monkeypatch, tmp_path):
    figs = _capture(monkeypatch)
    env = Environment(sources=(OdourSource(1.0, 0.0),), obstacles=(Circle(0.5, 0.3, 0.1),))
    figures.trajectory_plot(_trace(), tmp_path / "t.png", env=env)
    assert _labels(figs[0]) == ["obstacle", "odour source (goal)", "centre of mass", "start",
                                "end"]
    figures.trajectories_page([("a", _trace(), env, {"reached": True, "t_end": 3.0}),
                               ("b", _trace(), Environment(), {"goal": False})],
                              tmp_path / "p.png")
    assert "odour source (goal)" in _labels(figs[1])
    # a handful of ticks on a metre axis, never a crowd
    assert len(figs[0].axes[0].get_xticks()) <= 7
