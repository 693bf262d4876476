"""The trace and pose wire forms: one encoder and decoder for every process."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sgoce_dist.wireforms import (
    POSE_ROW,
    decode_poses,
    decode_trace,
    encode_poses,
    encode_trace,
)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 67), st.integers(1, 6), st.integers(0, 2**32 - 1))
def test_trace_round_trip_through_msgpack(T, n_legs, seed):
    rng = np.random.Generator(np.random.PCG64(seed))
    legs = tuple(f"L{i}" for i in range(n_legs))
    up, com, stable = rng.random((n_legs, T)) < 0.5, rng.normal(size=(T, 3)), rng.random(T) < 0.5
    wire = msgpack.unpackb(msgpack.packb(encode_trace(0.01, legs, up, com, stable, 0.3, 1.5)))
    t = decode_trace(wire)
    assert t.cycles == T and t.legs == legs and t.dt == 0.01
    assert np.array_equal(t.leg_up, up) and np.array_equal(t.stable, stable)
    assert np.array_equal(t.com, com) and (t.speed, t.distance) == (0.3, 1.5)


def test_poses_round_trip_and_field_layout():
    frames = np.arange(3 * POSE_ROW, dtype=float).reshape(3, POSE_ROW)
    p = decode_poses(msgpack.unpackb(msgpack.packb(encode_poses(frames))))
    assert p.n == 3 and POSE_ROW == 3 + 4 + 18 + 18 + 6
    assert np.array_equal(p.torso_pos[1], frames[1, 0:3])
    assert np.array_equal(p.torso_quat[2], frames[2, 3:7])
    assert np.array_equal(p.hips[0].ravel(), frames[0, 7:25])
    assert np.array_equal(p.feet[0].ravel(), frames[0, 25:43])
    assert np.array_equal(p.tips[2].ravel(), frames[2, 43:49])
    assert decode_poses(encode_poses(np.zeros((0, POSE_ROW)))).n == 0


@pytest.mark.parametrize("bad", [{}, {"T": 2, "legs": ["L1"], "dt": 0.01},
                                 {"T": 5, "legs": ["L1"], "dt": 0.01, "leg_up": b"",
                                  "com": b"\x00" * 8, "stable": b"", "speed": 0,
                                  "distance": 0}])
def test_malformed_forms_are_value_errors(bad):
    with pytest.raises(ValueError, match="malformed trace"):
        decode_trace(bad)
    with pytest.raises(ValueError, match="malformed poses"):
        decode_poses({"n": 2, "torso_pos": b"\x00" * 8})
