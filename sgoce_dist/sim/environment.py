"""Environments: ground (flat or seeded rough terrain), odour sources and obstacles.

All obstacles are vertical extrusions of a 2-D footprint (circle or convex polygon; any
simple polygon becomes convex pieces with :func:`polygon`), so antenna contact and
collisions are decided geometrically in the ground plane, which is exact for these shapes
and independent of the contact solver.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import mujoco
import numpy as np


@dataclass(frozen=True)
class OdourSource:
    """An odorous goal at (x, y); ``strength`` scales its intensity."""

    x: float
    y: float
    strength: float = 1.0


@dataclass(frozen=True)
class Circle:
    """Cylindrical obstacle (a circular footprint)."""

    x: float
    y: float
    radius: float
    height: float = 0.2


@dataclass(frozen=True)
class Polygon:
    """Convex prism obstacle; ``vertices`` counter-clockwise (x, y) pairs (sharp corners)."""

    vertices: tuple[tuple[float, float], ...]
    height: float = 0.2

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, float)
        if v.ndim != 2 or v.shape[0] < 3 or v.shape[1] != 2:
            raise ValueError(f"Polygon needs >= 3 (x, y) vertices, got {self.vertices!r}")
        e, nxt = v, np.roll(v, -1, axis=0)
        cross = (nxt[:, 0] - e[:, 0]) * (np.roll(v, -2, 0)[:, 1] - nxt[:, 1]) - (
            nxt[:, 1] - e[:, 1]) * (np.roll(v, -2, 0)[:, 0] - nxt[:, 0])
        if np.any(cross <= 0):
            raise ValueError("Polygon vertices must be convex and counter-clockwise")


def box(x: float, y: float, length: float, width: float, angle: float = 0.0,
        height: float = 0.2) -> Polygon:
    """Rectangular obstacle or wall centred at (x, y), rotated by ``angle`` (rad)."""
    c, s = np.cos(angle), np.sin(angle)
    pts = [(-length / 2, -width / 2), (length / 2, -width / 2), (length / 2, width / 2),
           (-length / 2, width / 2)]
    return Polygon(tuple((x + c * a - s * b, y + s * a + c * b) for a, b in pts), height)


def triangle(x: float, y: float, size: float, angle: float = 0.0,
             height: float = 0.2) -> Polygon:
    """Equilateral triangular prism (circumradius ``size``) centred at (x, y)."""
    ang = angle + np.array([0.0, 2 * np.pi / 3, 4 * np.pi / 3])
    return Polygon(tuple((x + size * np.cos(a), y + size * np.sin(a)) for a in ang), height)


def _signed_area(v: np.ndarray) -> float:
    return 0.5 * float(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))


def _turn(v: np.ndarray) -> float:
    """Twice the signed area of the triangle ``v`` (3, 2): > 0 counter-clockwise."""
    return float((v[1, 0] - v[0, 0]) * (v[2, 1] - v[0, 1])
                 - (v[1, 1] - v[0, 1]) * (v[2, 0] - v[0, 0]))


def _ccw(v: np.ndarray) -> bool:
    """Whether the corners of ``v`` (3, 2) turn counter-clockwise (strictly)."""
    return _turn(v) > 1e-12


def _straight(v: np.ndarray, idx: list[int]) -> list[int]:
    """``idx`` less the vertices that lie on the segment between their neighbours (they
    add nothing to the footprint, and a convex piece must turn at every corner)."""
    idx = list(idx)
    k = 0
    while k < len(idx) and len(idx) > 3:
        if abs(_turn(v[[idx[k - 1], idx[k], idx[(k + 1) % len(idx)]]])) <= 1e-12:
            idx.pop(k)
            k = max(k - 1, 0)
        else:
            k += 1
    return idx


def _crossing(p: np.ndarray, q: np.ndarray, r: np.ndarray, t: np.ndarray) -> bool:
    """Whether segments pq and rt intersect (touching counts)."""
    def orient(a, b, c):
        return np.sign((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
    o1, o2, o3, o4 = orient(p, q, r), orient(p, q, t), orient(r, t, p), orient(r, t, q)
    return bool(o1 != o2 and o3 != o4)


def _simple(v: np.ndarray) -> bool:
    """No two non-adjacent edges of the closed polygon ``v`` intersect."""
    n = len(v)
    return not any(_crossing(v[i], v[(i + 1) % n], v[j], v[(j + 1) % n])
                   for i in range(n) for j in range(i + 2, n) if (j + 1) % n != i)


def polygon(vertices, height: float = 0.2) -> tuple[Polygon, ...]:
    """Any simple polygon (either orientation, convex or not, no self-intersection) as
    convex prisms: itself when convex, else the triangles of an ear-clipping
    triangulation, whose union is the footprint (collisions and antenna contact test
    each piece)."""
    v = np.asarray(vertices, float)
    if v.ndim != 2 or v.shape[0] < 3 or v.shape[1] != 2:
        raise ValueError(f"polygon needs >= 3 (x, y) vertices, got {vertices!r}")
    if _signed_area(v) < 0:
        v = v[::-1]
    keep = [i for i in range(len(v)) if not np.allclose(v[i], v[i - 1])]
    v = v[keep]
    if len(v) < 3 or abs(_signed_area(v)) < 1e-12 or not _simple(v):
        raise ValueError(f"polygon {vertices!r} is self-intersecting or degenerate")
    v = v[_straight(v, list(range(len(v))))]
    n = len(v)
    if all(_ccw(v[[i, (i + 1) % n, (i + 2) % n]]) for i in range(n)):  # convex: keep whole
        return (Polygon(tuple(map(tuple, v.tolist())), height),)
    idx, tris = list(range(n)), []  # else clip ears
    while len(idx) > 3:
        for k in range(len(idx)):
            a, b, c = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            tri = v[[a, b, c]]
            if abs(_turn(tri)) <= 1e-12:   # clipping made b a straight vertex: drop it
                idx.pop(k)
                break
            if not _ccw(tri):
                continue
            others = v[[i for i in idx if i not in (a, b, c)]]
            inside = [all(_turn(np.array([tri[j], tri[(j + 1) % 3], q])) >= -1e-12
                          for j in range(3)) for q in others]   # on its edge counts too
            if not any(inside):
                tris.append(tri)
                idx.pop(k)
                break
        else:
            raise ValueError("polygon is self-intersecting or degenerate")
    if _ccw(v[idx]):
        tris.append(v[idx])
    return tuple(Polygon(tuple(map(tuple, t.tolist())), height) for t in tris)


def walls(half_x: float, half_y: float, thickness: float = 0.05,
          height: float = 0.2) -> tuple[Polygon, ...]:
    """Four walls enclosing the rectangle [-half_x, half_x] x [-half_y, half_y]."""
    t = thickness
    return (box(0, half_y + t / 2, 2 * half_x + 2 * t, t, 0, height),
            box(0, -half_y - t / 2, 2 * half_x + 2 * t, t, 0, height),
            box(half_x + t / 2, 0, t, 2 * half_y, 0, height),
            box(-half_x - t / 2, 0, t, 2 * half_y, 0, height))


@dataclass(frozen=True)
class RoughTerrain:
    """Seeded height field: smoothed uniform noise of peak-to-peak ``amplitude`` (m).

    The field covers [-half_size, half_size]^2 with ``n`` x ``n`` samples; noise is
    box-filtered over ``smooth`` samples. Heights are shifted so the ground under the
    start position is at z = 0.
    """

    seed: int
    amplitude: float = 0.03
    half_size: float = 4.0
    n: int = 161
    smooth: int = 3

    def heights(self) -> np.ndarray:
        """(n, n) heights in [0, 1] (row = y, column = x), a pure function of the seed."""
        rng = np.random.Generator(np.random.PCG64(self.seed))
        z = rng.uniform(0.0, 1.0, size=(self.n + 2 * self.smooth,) * 2)
        k = 2 * self.smooth + 1
        c = np.cumsum(np.cumsum(np.pad(z, ((1, 0), (1, 0))), 0), 1)
        z = (c[k:, k:] - c[:-k, k:] - c[k:, :-k] + c[:-k, :-k]) / (k * k)
        z = z[: self.n, : self.n]
        return (z - z.min()) / max(z.max() - z.min(), 1e-12)


@dataclass(frozen=True)
class Environment:
    """A world: ground, odour sources and obstacles; the animat starts at ``start``.

    Attributes:
        terrain: None for flat ground, else a RoughTerrain.
        sources: odour sources (the first one is the goal for goal-seeking fitness).
        obstacles: Circle / Polygon obstacles (walls and sharp shapes are Polygons).
        start: (x, y, yaw) initial pose of the torso.
        name: label for logs.
    """

    terrain: RoughTerrain | None = None
    sources: tuple[OdourSource, ...] = ()
    obstacles: tuple[Circle | Polygon, ...] = ()
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = "flat"

    @functools.cached_property
    def _shapes(self) -> tuple[np.ndarray, ...]:
        """Obstacles as columns: circles' (C, 1) x, y, r^2 and polygons' (P, V, 1) edge
        normals nx, ny and offsets (padded with 0 . p <= 1, which always holds)."""
        circ = np.array([[o.x, o.y, o.radius] for o in self.obstacles if isinstance(o, Circle)],
                        float).reshape(-1, 3)
        polys = [np.asarray(o.vertices, float) for o in self.obstacles if isinstance(o, Polygon)]
        vmax = max((p.shape[0] for p in polys), default=3)
        normals = np.zeros((len(polys), vmax, 2))
        offsets = np.ones((len(polys), vmax))
        for i, p in enumerate(polys):
            d = np.roll(p, -1, axis=0) - p
            nrm = np.stack([d[:, 1], -d[:, 0]], axis=1)  # outward for CCW
            normals[i, : len(p)] = nrm
            offsets[i, : len(p)] = np.einsum("ij,ij->i", nrm, p)
        return (circ[:, 0:1], circ[:, 1:2], circ[:, 2:3] ** 2, normals[..., 0:1],
                normals[..., 1:2], offsets[..., None])

    def inside_obstacle(self, points: np.ndarray) -> np.ndarray:
        """Whether each (..., 2) ground-plane point lies in an obstacle footprint.

        The points are one flat row and each shape a column, so every reduction runs
        over the short leading axes (numpy is slow at reducing short trailing ones)."""
        pts = np.asarray(points, float)
        x, y = pts[..., 0].reshape(1, -1), pts[..., 1].reshape(1, -1)
        cx, cy, r2, nx, ny, off = self._shapes
        out = np.zeros(x.shape[1], bool)
        if cx.size:
            out |= ((x - cx) ** 2 + (y - cy) ** 2 <= r2).any(axis=0)
        if nx.size:
            out |= (x * nx + y * ny <= off).all(axis=1).any(axis=0)
        return out.reshape(pts.shape[:-1])

    def odour(self, points: np.ndarray, ref_distance: float) -> np.ndarray:
        """Odour intensity at (..., 2) points: min(1, sum_s strength_s (d0 / d_s)^2)."""
        pts = np.asarray(points, float)
        total = np.zeros(pts.shape[:-1])
        for s in self.sources:
            d2 = (pts[..., 0] - s.x) ** 2 + (pts[..., 1] - s.y) ** 2
            total += s.strength * ref_distance**2 / np.maximum(d2, 1e-12)
        return np.minimum(total, 1.0)


def add_environment(spec: mujoco.MjSpec, env: Environment, friction: float) -> None:
    """Add the ground, obstacles and source markers of ``env`` to ``spec``."""
    fr = [friction, 0.005, 0.0001]
    G = mujoco.mjtGeom
    wb = spec.worldbody
    if env.terrain is None:
        wb.add_geom(name="ground", type=G.mjGEOM_PLANE, size=[0, 0, 0.05], friction=fr)
    else:
        t = env.terrain
        hts = t.heights()
        col = int(np.clip(round((env.start[0] + t.half_size) / (2 * t.half_size) * (t.n - 1)),
                          0, t.n - 1))
        row = int(np.clip(round((env.start[1] + t.half_size) / (2 * t.half_size) * (t.n - 1)),
                          0, t.n - 1))
        base = -t.amplitude * float(hts[row, col])
        hf = spec.add_hfield(name="terrain", nrow=t.n, ncol=t.n,
                             size=[t.half_size, t.half_size, t.amplitude, 0.05])
        hf.userdata = hts.astype(np.float32).ravel().tolist()
        wb.add_geom(name="ground", type=G.mjGEOM_HFIELD, hfieldname="terrain",
                    pos=[0, 0, base], friction=fr)
        wb.add_geom(name="floor", type=G.mjGEOM_PLANE, size=[0, 0, 0.05],
                    pos=[0, 0, base], friction=fr)
    for i, o in enumerate(env.obstacles):
        if isinstance(o, Circle):
            wb.add_geom(name=f"obstacle.{i}", type=G.mjGEOM_CYLINDER,
                        size=[o.radius, o.height / 2, 0], pos=[o.x, o.y, o.height / 2],
                        rgba=[0.5, 0.5, 0.5, 1])
        else:
            v = np.asarray(o.vertices, float)
            zs = (np.zeros(len(v)), np.full(len(v), o.height))
            verts = np.concatenate([np.c_[v, z] for z in zs])
            spec.add_mesh(name=f"obstaclemesh.{i}", uservert=verts.ravel().tolist())
            wb.add_geom(name=f"obstacle.{i}", type=G.mjGEOM_MESH, meshname=f"obstaclemesh.{i}",
                        rgba=[0.5, 0.5, 0.5, 1])
    for i, s in enumerate(env.sources):
        wb.add_site(name=f"source.{i}", pos=[s.x, s.y, 0.02], size=[0.03, 0, 0],
                    rgba=[0.1, 0.8, 0.1, 1])
