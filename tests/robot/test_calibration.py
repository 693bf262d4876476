"""Calibration: hand-computed conversions, limits, file errors; the limiter's guarantees."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sgoce_dist.robot.calibration import SERVOS, Calibration, CalibrationError, ServoCal
from sgoce_dist.robot.safety import Limiter


def test_defaults_and_hand_computed_pulses():
    cal = Calibration()
    assert [s.name for s in cal.servos] == list(SERVOS) and len(SERVOS) == 12
    # H.L1: centre 1500, direction +1, span 300 -> p = 0.5 is 1650; H.R1 is mirrored: 1350
    p = np.zeros(12)
    p[SERVOS.index("H.L1")] = 0.5
    p[SERVOS.index("H.R1")] = 0.5
    pulses = cal.to_pulse(p)
    assert pulses[SERVOS.index("H.L1")] == 1650 and pulses[SERVOS.index("H.R1")] == 1350
    # +-1 reach 1800 / 1200, inside the default limits [1150, 1850]
    assert cal.to_pulse(np.ones(12)).max() == 1800
    # NaN is the safe pose: V servos fully down (-1 -> 1200), H at centre
    safe = cal.to_pulse(np.full(12, np.nan))
    assert safe[SERVOS.index("V.L1")] == 1200 and safe[SERVOS.index("H.L2")] == 1500
    # speeds: fraction of max_speed 1500, at least min_speed 50
    assert list(cal.to_speed(np.array([0.5, 0.0, 2.0, np.nan] + [1.0] * 8))[:4]) == \
        [750, 50, 1500, 50]


def test_to_position_inverts_to_pulse():
    cal = Calibration()
    p = np.linspace(-1, 1, 12)
    assert np.allclose(cal.to_position(cal.to_pulse(p)), p, atol=1 / 300)


def test_clamp_of_raw_units_keeps_every_limit():
    cal = Calibration()
    p, s = cal.clamp(np.array([0, 99999, np.inf, -np.inf, np.nan] + [1500] * 7, float),
                     np.array([1e9, -5, np.nan] + [100] * 9, float))
    assert p[0] == 1150 and p[1] == 1850
    # anything non-finite is the safe pose: H.L2 at centre, V.L2 fully down, H.L3 centre
    assert list(p[2:5]) == [1500, 1200, 1500]
    assert s[0] == 1500 and s[1] == 50 and s[2] == 50


def test_file_overrides_and_errors(tmp_path):
    f = tmp_path / "cal.toml"
    f.write_text('[servo."H.L1"]\ncentre = 1520\nlo = 1300\nhi = 1700\n')
    cal = Calibration.load(f)
    assert cal.servos[0].centre == 1520 and cal.servos[1] == Calibration().servos[1]
    assert cal.to_pulse(np.ones(12))[0] == 1700  # 1520 + 300 clamped to hi
    for text, words in [('[servo."H.L9"]\nlo = 1\n', "unknown servo"),
                        ('[servo."H.L1"]\nlow = 1\n', "unknown field"),
                        ('[servo."H.L1"]\nlo = 1900\n', "lo=1900"),
                        ('[servo."H.L1"]\nchannel = "a"\n', "channel must be a number"),
                        ('[servo."V.L1"]\nchannel = 0\n', "share a channel"),
                        ('[input."ir.left"]\npin = "VZ"\n', "pin 'VZ'"),
                        ("[servos]\n", "unknown section"),
                        ("[servo\n", "calibration")]:
        f.write_text(text)
        with pytest.raises(CalibrationError, match=words):
            Calibration.load(f)
    with pytest.raises(CalibrationError, match="calibration"):
        Calibration.load(tmp_path / "missing.toml")


def test_servo_checks():
    with pytest.raises(CalibrationError, match="centre 1000 outside"):
        ServoCal("H.L1", 0, centre=1000)
    with pytest.raises(CalibrationError, match="direction"):
        ServoCal("H.L1", 0, direction=2)


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_random_outputs_never_leave_the_limits(seed):
    """2 000 commands per example of random network outputs (with NaN, infinities and
    huge values): every pulse within [lo, hi], every speed within [min, max], and no
    target moves further than max_speed allows since the previous command."""
    rng, N = np.random.default_rng(seed), 2_000
    cal = Calibration()
    a = cal.arrays()
    lim = Limiter(cal, 0.01)
    lim.reset(cal.safe_pulses(), 0.0)
    prev, t = cal.safe_pulses(), 0.0
    raw = rng.normal(0, 3, (N, 12)) * rng.choice([1, 1e6], (N, 12), p=[0.95, 0.05])
    raw[rng.random(raw.shape) < 0.02] = np.nan
    raw[rng.random(raw.shape) < 0.01] = np.inf
    raw[rng.random(raw.shape) < 0.01] = -np.inf
    speeds = rng.normal(0.5, 2, (N, 12))
    gaps = rng.exponential(0.01, N)
    for k in range(N):
        t += gaps[k]
        p, s = lim.limit(cal.to_pulse(raw[k]), cal.to_speed(speeds[k]), t)
        assert (p >= a["lo"]).all() and (p <= a["hi"]).all()
        assert (s >= a["min_speed"]).all() and (s <= a["max_speed"]).all()
        assert (np.abs(p - prev) <= a["max_speed"] * min(gaps[k], 0.02) + 1e-9).all()
        prev = p
