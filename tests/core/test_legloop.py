"""Tests of the leg model that closes the physics-free loop through the angle sensors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sgoce_dist.core.legloop import leg_loop
from sgoce_dist.core.network import NetworkSpec
from sgoce_dist.core.oscillation import LEGS, MOTOR_NAMES, run_open_loop
from sgoce_dist.core.runner import check_evaluator

ANGLES = tuple(f"angle.{leg}" for leg in LEGS)


def motors(ps: float, rs: float) -> np.ndarray:
    """A motor row in MOTOR_NAMES order with every PS at ``ps`` and every RS at ``rs``."""
    return np.array([ps if n.startswith("PS") else rs if n.startswith("RS") else 0.0
                     for n in MOTOR_NAMES])


def spec_with(inputs: tuple[str, ...], names: tuple[str, ...] = MOTOR_NAMES,
              bias: dict[str, float] | None = None,
              conns: tuple[tuple[int, int, float], ...] = ()) -> NetworkSpec:
    """One unconnected motoneuron per name (biases by name), plus ``conns``."""
    n = len(names)
    b = np.array([(bias or {}).get(m, 0.0) for m in names])
    pre, post, w = (np.array(c) for c in zip(*conns, strict=True)) if conns else (
        np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0))
    return NetworkSpec(tau=np.full(n, 0.05), bias=b, pre=pre, post=post, weight=w,
                       input_names=inputs, motor_names=names, motor_index=np.arange(n))


def run(loop, row: np.ndarray, steps: int) -> list[float]:
    x = loop.start()
    for _ in range(steps):
        x = loop.advance(x, row)
    return x


def test_one_muscle_pulling_relaxes_geometrically_to_its_target():
    loop = leg_loop(spec_with(ANGLES), dt=0.05, tau_leg=0.2)
    assert loop.h == pytest.approx(0.25)
    # RS = 0.9 pulls forward to 0.9 from 0.5; PS = 0 puts the backward target at 1 (idle).
    x = run(loop, motors(0.0, 0.9), 7)
    assert x == pytest.approx([0.9 - 0.4 * 0.75 ** 7] * 6, rel=1e-12)
    # PS = 0.8 pulls back to 0.2; RS = 0 puts the forward target at 0 (idle).
    x = run(loop, motors(0.8, 0.0), 3)
    assert x == pytest.approx([0.2 + 0.3 * 0.75 ** 3] * 6, rel=1e-12)


def test_a_leg_between_its_targets_is_not_moved():
    loop = leg_loop(spec_with(ANGLES), dt=0.05, tau_leg=0.2)
    assert run(loop, motors(0.2, 0.3), 50) == [0.5] * 6   # targets 0.8 and 0.3 bracket 0.5


def test_crossed_targets_meet_at_their_mean():
    loop = leg_loop(spec_with(ANGLES), dt=0.05, tau_leg=0.2)
    # PS = 0.7 -> back target 0.3, RS = 0.9 -> forward target 0.9: both pull, mean 0.6.
    assert run(loop, motors(0.7, 0.9), 200) == pytest.approx([0.6] * 6, abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=36, max_size=36),
       st.floats(0.1, 2.0))
def test_angles_stay_in_the_sensor_range(values, tau_leg):
    loop = leg_loop(spec_with(ANGLES), dt=0.05, tau_leg=tau_leg)
    x = loop.start()
    rows = np.array(values).reshape(2, 18)
    for t in range(40):
        x = loop.advance(x, rows[t % 2])
        assert all(0.0 <= v <= 1.0 for v in x)


def test_columns_follow_the_names_and_incomplete_legs_are_left_out():
    names = tuple(n for n in reversed(MOTOR_NAMES) if n != "RS.L2")
    inputs = ("command.0", *reversed(ANGLES))
    loop = leg_loop(spec_with(inputs, names), dt=0.05, tau_leg=0.2)
    legs = [leg for leg in LEGS if leg != "L2"]
    assert loop.inputs.tolist() == [inputs.index(f"angle.{g}") for g in legs]
    assert loop.pairs == tuple((names.index(f"PS.{g}"), names.index(f"RS.{g}")) for g in legs)


def test_too_short_a_leg_time_constant_is_refused():
    with pytest.raises(ValueError, match="leg_tau"):
        leg_loop(spec_with(ANGLES), dt=0.05, tau_leg=0.09)


def test_the_network_reads_the_modelled_angle():
    """RS.L1 saturated on (forward target ~1), PS.L1 off: the L1 angle climbs towards 1.
    UP.L1 is a fast follower of the angle input (weight 8, bias -4): sigma(8 x - 4)."""
    names = MOTOR_NAMES
    up = names.index("UP.L1")
    spec = spec_with(ANGLES, names, bias={"RS.L1": 20.0, "PS.L1": -20.0, "UP.L1": -4.0},
                     conns=((len(names) + ANGLES.index("angle.L1"), up, 8.0),))
    held, _ = run_open_loop(spec, steps=400, input_value=0.5)
    closed, _ = run_open_loop(spec, steps=400, input_value=0.5, leg_tau=0.2)
    assert held[-1, up] == pytest.approx(0.5, abs=1e-6)            # sigma(8 * 0.5 - 4)
    assert closed[-1, up] == pytest.approx(1 / (1 + np.exp(-4.0)), abs=1e-4)  # x -> 1
    again, _ = run_open_loop(spec, steps=400, input_value=0.5, leg_tau=0.2)
    assert np.array_equal(closed, again)


def test_oscillation_evaluator_tables_are_checked_before_a_run():
    check_evaluator({"kind": "oscillation", "steps": 400, "leg_tau": 0.2, "stance_weight": 1})
    with pytest.raises(ValueError, match="unknown .*'leg_tua'"):
        check_evaluator({"kind": "oscillation", "leg_tua": 0.2})
    with pytest.raises(ValueError, match="leg_tau must be at least"):
        check_evaluator({"kind": "oscillation", "leg_tau": 0.05})
    with pytest.raises(ValueError, match="forward_weight"):
        check_evaluator({"kind": "oscillation", "forward_weight": 2.0})
