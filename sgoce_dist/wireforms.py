"""The array forms that cross process boundaries, defined once: an evaluation's trace and
a re-simulation's body poses (numpy only, so the coordinator, the simulator and the viewer
all use these same functions; the coordinator never imports the simulator).

A trace: ``{"dt", "T", "legs", "leg_up": packed bits (legs x T, row-major), "com":
float64 LE bytes (T x 3), "stable": packed bits (T), "speed", "distance"}``. Poses: ``{"n",
"torso_pos" (n x 3), "torso_quat" (n x 4, w x y z), "hips" (n x 6 x 3), "feet" (n x 6 x 3),
"tips" (n x 2 x 3)}``, float64 LE bytes. Decoding malformed input raises ValueError.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np


def f8(b: bytes, shape: tuple[int, ...]) -> np.ndarray:
    """Little-endian float64 bytes as an array of ``shape``."""
    return np.frombuffer(b, "<f8").reshape(shape).copy()


def f8_bytes(a: np.ndarray) -> bytes:
    """An array as little-endian float64 bytes."""
    return np.ascontiguousarray(a, "<f8").tobytes()


@dataclass(frozen=True, eq=False)
class TraceData:
    """A decoded trace (see the module docstring)."""

    dt: float
    legs: tuple[str, ...]
    leg_up: np.ndarray   # (legs, T) bool
    com: np.ndarray      # (T, 3)
    stable: np.ndarray   # (T,) bool
    speed: float
    distance: float

    @property
    def cycles(self) -> int:
        return int(self.stable.size)


def encode_trace(dt: float, legs: Sequence[str], leg_up: np.ndarray, com: np.ndarray,
                 stable: np.ndarray, speed: float, distance: float) -> dict:
    """The msgpack-ready wire form of a trace (exact round trip with :func:`decode_trace`)."""
    return {"dt": dt, "T": int(np.asarray(stable).size), "legs": list(legs),
            "leg_up": np.packbits(np.asarray(leg_up, bool), axis=None).tobytes(),
            "com": f8_bytes(com), "stable": np.packbits(np.asarray(stable, bool)).tobytes(),
            "speed": speed, "distance": distance}


def decode_trace(d: Mapping) -> TraceData:
    """Inverse of :func:`encode_trace`; ValueError on malformed input."""
    try:
        n, legs = int(d["T"]), tuple(str(x) for x in d["legs"])
        up = np.unpackbits(np.frombuffer(d["leg_up"], np.uint8))[: len(legs) * n]
        return TraceData(float(d["dt"]), legs, up.reshape(len(legs), n).astype(bool),
                         f8(d["com"], (n, 3)),
                         np.unpackbits(np.frombuffer(d["stable"], np.uint8))[:n].astype(bool),
                         float(d["speed"]), float(d["distance"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"malformed trace wire form: {exc!r}") from exc


@dataclass(frozen=True, eq=False)
class Poses:
    """Per-frame world poses (frame 0 = start, frame t = after cycle t)."""

    torso_pos: np.ndarray   # (n, 3)
    torso_quat: np.ndarray  # (n, 4) w x y z (MuJoCo order)
    hips: np.ndarray        # (n, 6, 3)
    feet: np.ndarray        # (n, 6, 3)
    tips: np.ndarray        # (n, 2, 3) antenna tips (left, right)

    @property
    def n(self) -> int:
        return int(self.torso_pos.shape[0])


POSE_FIELDS: dict[str, tuple[int, ...]] = {
    "torso_pos": (3,), "torso_quat": (4,), "hips": (6, 3), "feet": (6, 3), "tips": (2, 3)}
"""Each pose field's shape per frame, in the order a frame row holds them."""
POSE_ROW = sum(int(np.prod(s)) for s in POSE_FIELDS.values())


def encode_poses(frames: np.ndarray) -> dict:
    """The wire form of (n, POSE_ROW) frame rows (torso position, quaternion, hips, feet,
    tips, flattened in that order)."""
    a = np.asarray(frames, float).reshape(-1, POSE_ROW)
    out: dict = {"n": int(a.shape[0])}
    col = 0
    for name, shape in POSE_FIELDS.items():
        w = int(np.prod(shape))
        out[name] = f8_bytes(a[:, col:col + w])
        col += w
    return out


def decode_poses(d: Mapping) -> Poses:
    """Inverse of :func:`encode_poses`; ValueError on malformed input."""
    try:
        n = int(d["n"])
        return Poses(*(f8(d[k], (n, *s)) for k, s in POSE_FIELDS.items()))
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"malformed poses wire form: {exc!r}") from exc
