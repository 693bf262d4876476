"""Evaluation records: the full per-cycle ``Recording`` (fitness input) and the compact
``Trace`` + ``SimResult`` returned to callers."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sgoce_dist.sim.model import LEGS
from sgoce_dist.wireforms import decode_trace, encode_trace


@dataclass
class Recording:
    """Per-cycle quantities of one evaluation (index t = state after cycle t).

    Attributes:
        dt: control step, s.
        com0, goal_point0: CoM (3,) and antenna midpoint X (2,) at t = 0.
        heading0: (2,) unit forward direction at t = 0.
        theta0, h0: (6,) leg angles and foot heights at t = 0.
        com, theta, h, stable, speed, goal_point, collision, commands: per cycle.
        cycles: cycles actually simulated (<= the requested duration).
        duration: requested cycles.
    """

    dt: float
    com0: np.ndarray
    goal_point0: np.ndarray
    heading0: np.ndarray
    theta0: np.ndarray
    h0: np.ndarray
    com: np.ndarray
    theta: np.ndarray
    h: np.ndarray
    stable: np.ndarray
    speed: np.ndarray
    goal_point: np.ndarray
    collision: np.ndarray
    commands: np.ndarray
    cycles: int
    duration: int

    def trim(self) -> Recording:
        """The recording cut to the cycles simulated."""
        n = self.cycles
        kw = {k: getattr(self, k)[:n] for k in ("com", "theta", "h", "stable", "speed",
                                                "goal_point", "collision", "commands")}
        return Recording(self.dt, self.com0, self.goal_point0, self.heading0, self.theta0,
                         self.h0, cycles=n, duration=self.duration, **kw)


@dataclass(frozen=True, eq=False)
class Trace:
    """Compact trace of an evaluation.

    Attributes:
        dt: control step ("cycle") in s.
        leg_up: (6, T) bool, leg raised (foot slide above the leg-up height), rows LEGS.
        com: (T, 3) centre-of-mass path, m.
        stable: (T,) bool, s(t).
        speed: mean horizontal CoM speed over the evaluation, m/s.
        distance: horizontal distance from start to end CoM, m.
    """

    dt: float
    leg_up: np.ndarray
    com: np.ndarray
    stable: np.ndarray
    speed: float
    distance: float
    legs: tuple[str, ...] = field(default=LEGS)

    @property
    def cycles(self) -> int:
        """Number of cycles T."""
        return int(self.stable.size)

    def to_wire(self) -> dict:
        """msgpack-ready dict (:func:`sgoce_dist.wireforms.encode_trace`); exact round trip."""
        return encode_trace(self.dt, self.legs, self.leg_up, self.com, self.stable,
                            self.speed, self.distance)

    @classmethod
    def from_wire(cls, d: dict) -> Trace:
        """Inverse of :meth:`to_wire`; raises ValueError on malformed input."""
        t = decode_trace(d)
        return cls(dt=t.dt, leg_up=t.leg_up, com=t.com, stable=t.stable, speed=t.speed,
                   distance=t.distance, legs=t.legs)


@dataclass(frozen=True, eq=False)
class SimResult:
    """Outcome of one evaluation.

    Attributes:
        terms: named fitness terms.
        total: the fitness (larger is better; -inf when failed).
        failed: the simulation diverged or was invalid.
        reason: why it failed (empty otherwise), or why it stopped early ("goal",
            "collision") when not failed.
        trace: compact trace (up to the failure or stop).
    """

    terms: dict[str, float]
    total: float
    failed: bool
    reason: str
    trace: Trace

    def to_wire(self) -> dict:
        """msgpack-ready dict."""
        return {"terms": dict(self.terms), "total": self.total, "failed": self.failed,
                "reason": self.reason, "trace": self.trace.to_wire()}


def make_trace(rec: Recording, leg_up_height: float) -> Trace:
    """Compact trace of a (trimmed) recording."""
    n = rec.cycles
    if n:
        d = np.hypot(rec.com[-1, 0] - rec.com0[0], rec.com[-1, 1] - rec.com0[1])
        speed = float(np.mean(rec.speed))
    else:
        d, speed = 0.0, 0.0
    return Trace(dt=rec.dt, leg_up=(rec.h > leg_up_height).T.copy(), com=rec.com.copy(),
                 stable=rec.stable.copy(), speed=speed, distance=float(d))
