"""Several environments side by side in one batch: row ``r`` of the batch lives in
environment ``which[r]``.

The closed loop's per-cycle Python (sensing, the CTRNN step, the stop checks) costs about
the same for 8 rows as for 40, so the environments of a multi-arena evaluation (five
odour sources, five obstacle arenas) are simulated in one loop rather than one after the
other. :class:`Arenas` answers the two geometric questions sensing asks
(:meth:`~sgoce_dist.sim.environment.Environment.odour` and
:meth:`~sgoce_dist.sim.environment.Environment.inside_obstacle`) row by row, each row
against its own environment's sources and obstacles only, with the same arithmetic as the
single environment: padding sources have strength 0 (adding +0.0 changes nothing) and
padding shapes contain no point, so every row's values are bit-identical to its
environment simulated alone.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sgoce_dist.sim.environment import Environment


class Arenas:
    """Rows of a batch in different environments (``which``: (R,) environment index)."""

    def __init__(self, envs: Sequence[Environment], which: np.ndarray) -> None:
        self.envs = tuple(envs)
        self.which = np.asarray(which, np.int64)
        self.sources = any(e.sources for e in self.envs)
        self.obstacles = any(e.obstacles for e in self.envs)
        ns = max(len(e.sources) for e in self.envs)
        src = np.zeros((len(self.envs), ns, 3))        # x, y, strength (0: padding)
        for i, e in enumerate(self.envs):
            for k, s in enumerate(e.sources):
                src[i, k] = (s.x, s.y, s.strength)
        self._src = src[self.which]                      # (R, S, 3)
        self._circles, self._polygons = _padded([e._shapes for e in self.envs], self.which)

    def odour(self, points: np.ndarray, ref_distance: float) -> np.ndarray:
        """Odour intensity at (R, ..., 2) points, row r from environment which[r]'s sources."""
        pts = np.asarray(points, float)
        lead = (len(self.which),) + (1,) * (pts.ndim - 2)
        total = np.zeros(pts.shape[:-1])
        for k in range(self._src.shape[1]):
            sx, sy, st = (self._src[:, k, j].reshape(lead) for j in range(3))
            d2 = (pts[..., 0] - sx) ** 2 + (pts[..., 1] - sy) ** 2
            total += st * ref_distance**2 / np.maximum(d2, 1e-12)
        return np.minimum(total, 1.0)

    def inside_obstacle(self, points: np.ndarray) -> np.ndarray:
        """Whether each (R, ..., 2) point lies in an obstacle of its row's environment."""
        pts = np.asarray(points, float)
        n = len(self.which)
        x, y = pts[..., 0].reshape(n, 1, -1), pts[..., 1].reshape(n, 1, -1)
        out = np.zeros((n, x.shape[2]), bool)
        if self._circles is not None:
            cx, cy, r2 = self._circles
            out |= ((x - cx) ** 2 + (y - cy) ** 2 <= r2).any(axis=1)
        if self._polygons is not None:
            nx, ny, off = self._polygons
            out |= (x[:, None] * nx + y[:, None] * ny <= off).all(axis=2).any(axis=1)
        return out.reshape(pts.shape[:-1])


def _padded(shapes: list[tuple[np.ndarray, ...]], which: np.ndarray):
    """Per-row circle columns (R, C, 1) and polygon columns (R, P, V, 1) of every
    environment's ``_shapes``, padded to the largest: a padding circle has r^2 = -1, a
    padding polygon 0 . p <= -1 on every edge, a padding vertex 0 . p <= 1 (always)."""
    nc = max(s[0].shape[0] for s in shapes)
    npoly = max(s[3].shape[0] for s in shapes)
    nv = max((s[3].shape[1] for s in shapes if s[3].shape[0]), default=0)
    circles = polygons = None
    if nc:
        c = np.zeros((len(shapes), 3, nc, 1))
        c[:, 2] = -1.0
        for i, s in enumerate(shapes):
            k = s[0].shape[0]
            c[i, 0, :k], c[i, 1, :k], c[i, 2, :k] = s[0], s[1], s[2]
        circles = tuple(c[which, j] for j in range(3))
    if npoly:
        p = np.zeros((len(shapes), 3, npoly, nv, 1))
        p[:, 2] = -1.0
        for i, s in enumerate(shapes):
            k, v = s[3].shape[:2]
            p[i, 2, :k] = 1.0                     # this environment's polygons: padding
            p[i, 0, :k, :v], p[i, 1, :k, :v], p[i, 2, :k, :v] = s[3], s[4], s[5]   # vertices
        polygons = tuple(p[which, j] for j in range(3))
    return circles, polygons
