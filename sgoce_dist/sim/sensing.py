"""Sensory channels, stability and contact geometry, vectorised over a batch of animats.

Everything here reads a ``(B, nsensordata)`` stack of ``MjData.sensordata`` rows and
works row by row (element-wise operations and fixed-size reductions only), so a row's
result does not depend on the other rows: an animat gives bit-identical values alone or
in a batch.
"""

from __future__ import annotations

import itertools

import numpy as np

from sgoce_dist.sim.environment import Environment
from sgoce_dist.sim.model import LEGS, BodyConfig, SensorLayout

CHANNELS: tuple[str, ...] = (
    *(f"angle.{leg}" for leg in LEGS), *(f"contact.{leg}" for leg in LEGS),
    "odour.left", "odour.right", "antenna.left", "antenna.right", "command.0", "command.1",
)
"""Every sensory input a network may name, in the column order of :func:`channels`."""
CHANNEL_INDEX = {name: i for i, name in enumerate(CHANNELS)}
_TRIANGLES = np.array(list(itertools.combinations(range(len(LEGS)), 3)), dtype=np.int64)
# Triangle edges a->b, b->c, c->a; each distinct directed edge is computed once.
_EDGES = sorted({(int(t[k]), int(t[(k + 1) % 3])) for t in _TRIANGLES for k in range(3)})
_EDGE_FROM = np.array([e[0] for e in _EDGES], np.int64)
_EDGE_TO = np.array([e[1] for e in _EDGES], np.int64)
_TRIANGLE_EDGES = np.array([[_EDGES.index((int(t[k]), int(t[(k + 1) % 3]))) for k in range(3)]
                            for t in _TRIANGLES], np.int64)
ANTENNA_SAMPLES = np.array([0.25, 0.5, 0.75, 1.0])
"""Fractions along each antenna (base to tip) tested for obstacle overlap."""
_LEFT = np.array([-1.0, 1.0])
_TORSO_OUTLINE = np.array([(a, b) for a in (-1.0, -0.5, 0.0, 0.5, 1.0) for b in (-1.0, 1.0)]
                          + [(1.0, 0.0), (-1.0, 0.0)])


class Frame:
    """Named views of one control step's sensordata stack ``sd`` (B, nsensordata)."""

    def __init__(self, sd: np.ndarray, lay: SensorLayout, body: BodyConfig,
                 contact_threshold: float, leg_up_height: float, margin: float = 0.0) -> None:
        """``margin`` (m) is added to every side of the torso outline that
        :meth:`torso_points` samples (the collision test): 0 is the torso itself."""
        # Views into ``sd``: the frame always reflects the stack's current contents.
        self.theta = sd[:, lay.theta]
        self.h = sd[:, lay.h]
        self.touch = sd[:, lay.touch]
        self.torso_force = sd[:, lay.torso_touch]
        self.feet = sd[:, lay.footpos].reshape(-1, 6, 3)
        self.tips = sd[:, lay.tippos].reshape(-1, 2, 3)
        self.com = sd[:, lay.com]
        self.comvel = sd[:, lay.comvel]
        self.torso = sd[:, lay.torsopos]
        self.xaxis = sd[:, lay.torsoxaxis]
        self.body = body
        hx, hy = body.torso_size[0] / 2 + margin, body.torso_size[1] / 2 + margin
        self._outline = (_TORSO_OUTLINE[None, :, 0:1] * hx, _TORSO_OUTLINE[None, :, 1:2] * hy)
        self.threshold = contact_threshold
        self.leg_up_height = leg_up_height

    @property
    def contact(self) -> np.ndarray:
        """(B, 6) foot in contact (touch force above the threshold)."""
        return self.touch > self.threshold

    @property
    def torso_touch(self) -> np.ndarray:
        """(B,) torso touching anything."""
        return self.torso_force > self.threshold

    @property
    def heading(self) -> np.ndarray:
        """(B, 2) unit forward direction of the torso in the ground plane."""
        x = self.xaxis[:, :2]
        norm = np.sqrt(x[:, 0] ** 2 + x[:, 1] ** 2)[:, None]
        return x / np.maximum(norm, 1e-9)

    def speed(self) -> np.ndarray:
        """(B,) horizontal speed of the centre of mass, m/s."""
        return np.sqrt(self.comvel[:, 0] ** 2 + self.comvel[:, 1] ** 2)

    def goal_point(self) -> np.ndarray:
        """(B, 2) the point X midway between the antenna tips."""
        return 0.5 * (self.tips[:, 0, :2] + self.tips[:, 1, :2])

    def antenna_points(self, fwd: np.ndarray | None = None) -> np.ndarray:
        """(B, 2, S, 2) ground-plane sample points along the left and right antennae
        (``fwd``: :attr:`heading`, if the caller has it already)."""
        fwd = self.heading if fwd is None else fwd
        base = self.torso[:, :2] + fwd * (self.body.torso_size[0] / 2)
        tip = self.tips[:, :, :2]
        f = ANTENNA_SAMPLES[None, None, :, None]
        return base[:, None, None, :] + f * (tip[:, :, None, :] - base[:, None, None, :])

    def torso_points(self, fwd: np.ndarray | None = None) -> np.ndarray:
        """(B, 12, 2) points on the torso outline in the ground plane (``fwd`` as for
        :meth:`antenna_points`)."""
        fwd = self.heading if fwd is None else fwd
        side = fwd[:, ::-1] * _LEFT   # (-fy, fx): exact, a sign flip
        a, b = self._outline
        return self.torso[:, None, :2] + a * fwd[:, None, :] + b * side[:, None, :]

    def stable(self) -> np.ndarray:
        """(B,) s(t): torso not touching anything and CoM over the support polygon.

        A foot supports when it touches the ground *and* is not raised (foot slide below
        ``leg_up_height``): as in Beer's SWAN, a raised foot never supports, even when the
        torso has sunk onto it. The support polygon is the convex hull of the supporting
        feet; a point lies in the hull of a planar set iff it lies in a triangle of three
        of its points (Caratheodory), so the test is "in some closed triangle of three
        supporting feet" (fewer than three -> unstable).
        """
        p = self.feet[:, :, :2]
        u, v = p[:, _EDGE_FROM], p[:, _EDGE_TO]          # (B, 30, 2) directed edges
        q = self.com[:, None, :2]
        c = (v[..., 0] - u[..., 0]) * (q[..., 1] - u[..., 1]) - (
            v[..., 1] - u[..., 1]) * (q[..., 0] - u[..., 0])
        c = c[:, _TRIANGLE_EDGES]                         # (B, 20, 3) per triangle
        inside = (c >= 0).all(axis=2) | (c <= 0).all(axis=2)
        support = self.contact & (self.h < self.leg_up_height)
        on = support[:, _TRIANGLES].all(axis=2)
        return (inside & on).any(axis=1) & ~self.torso_touch


def channels(frame: Frame, env: Environment, commands: np.ndarray, odour_ref: float,
             out: np.ndarray, antennae: np.ndarray | None = None) -> np.ndarray:
    """Fill ``out`` (B, len(CHANNELS)) with the normalised sensory channels.

    Args:
        frame: the current sensor frame.
        env: the environment (odour sources, obstacles).
        commands: (2,) command values of this cycle, or (B, 2): one row per animat.
        odour_ref: reference distance d0 of the odour law min(1, s (d0/d)^2), m.
        out: output array, returned.
        antennae: (B, 2) antenna contacts of this frame if the caller has them
            (:func:`obstacle_contacts`), else they are computed here.
    """
    rng = frame.body.swing_range
    angle = out[:, 0:6]
    np.divide(frame.theta + rng, 2 * rng, out=angle)
    np.minimum(np.maximum(angle, 0.0, out=angle), 1.0, out=angle)  # = clip, as ufuncs
    out[:, 6:12] = frame.contact
    if env.sources:
        out[:, 12:14] = env.odour(frame.tips[:, :, :2], odour_ref)
    else:
        out[:, 12:14] = 0.0
    if antennae is not None:
        out[:, 14:16] = antennae
    elif env.obstacles:
        out[:, 14:16] = env.inside_obstacle(frame.antenna_points()).any(axis=2)
    else:
        out[:, 14:16] = 0.0
    out[:, 16:18] = commands
    return out


def collided(frame: Frame, env: Environment) -> np.ndarray:
    """(B,) whether the torso outline overlaps an obstacle footprint."""
    if not env.obstacles:
        return np.zeros(frame.com.shape[0], bool)
    return env.inside_obstacle(frame.torso_points()).any(axis=1)


def obstacle_contacts(frame: Frame, env: Environment) -> tuple[np.ndarray, np.ndarray]:
    """((B, 2) antennae touching, (B,) torso colliding): :func:`channels`' antenna
    columns and :func:`collided`, from one heading and one obstacle test of all points
    (each point is tested on its own, so the flags are the same as computed apart)."""
    fwd = frame.heading
    ant = frame.antenna_points(fwd)
    n, k = ant.shape[0], ant.shape[1] * ant.shape[2]
    pts = np.concatenate([ant.reshape(n, k, 2), frame.torso_points(fwd)], axis=1)
    inside = env.inside_obstacle(pts)
    return inside[:, :k].reshape(ant.shape[:3]).any(axis=2), inside[:, k:].any(axis=1)
