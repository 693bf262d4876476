"""The serial driver against the SSC-32 emulator on a pseudo-terminal: servo motion,
sensors, a full evaluation, and every injected fault ending in a failed result and the
safe pose, never a hang or an unclamped command."""

from __future__ import annotations

import time

import numpy as np
import pytest

from sgoce_dist.robot.calibration import SERVOS, Calibration
from sgoce_dist.robot.driver import DriverError, SerialDriver
from sgoce_dist.robot.emulator import Emulator
from sgoce_dist.robot.position import OperatorEntry
from sgoce_dist.robot.safety import EStop, Limiter
from sgoce_dist.robot.trial import Guard, InlineNet, TrialConfig, run_trial
from tests.coordinator.helpers import wait_for

from .helpers import champion_wire, robot_experiment

INPUTS = {"VA": 51, "VB": 255, "A": 0, "B": 1}


@pytest.fixture
def rig():
    with Emulator(inputs=lambda: INPUTS) as emu:
        # the emulator shares this process's GIL with the control loop: give it more time
        # to answer than a controller needs (5 ms), so a busy machine does not fail tests
        # 230400 baud: a 10 ms tick (up to 204 bytes) fits (a pty ignores the speed anyway)
        drv = SerialDriver(emu.port, Calibration(), baud=230400, reply_timeout_s=0.02,
                           write_timeout_s=0.1)
        drv.open()
        yield emu, drv
        drv.close()


def test_reads_positions_and_sensors(rig):
    emu, drv = rig
    o = drv.read()
    assert np.allclose(o.positions, 0.0)  # every servo at 1500 = centre
    # VA 51/255 = 0.2; touch pins are active-low (inverted): A=0 -> 1.0, B=1 -> 0.0
    assert o.sensors == pytest.approx({"ir.left": 0.2, "ir.right": 1.0, "touch.left": 1.0,
                                       "touch.right": 0.0})


def test_servos_move_at_the_commanded_speed(rig):
    emu, drv = rig
    cal = drv.calibration
    target = np.full(12, 1800)
    drv.command(target, np.full(12, 1000))  # 300 us at 1000 us/s: 0.3 s
    time.sleep(0.1)
    mid = emu.pulses()[cal.channels]
    assert (mid > 1540).all() and (mid < 1700).all()  # ~1600 after 0.1 s
    time.sleep(0.35)
    assert np.allclose(drv.read().positions, cal.to_position(target), atol=0.04)


@pytest.mark.parametrize("fault, words", [
    ({"mute": True}, "no reply"),
    ({"drop": 0.5}, "no reply"),
    ({"garbage": 5}, "garbage"),
    ({"delay_s": 0.05}, "no reply"),
])
def test_each_fault_is_a_clear_driver_error(rig, fault, words):
    emu, drv = rig
    for k, v in fault.items():
        setattr(emu.faults, k, v)
    t = time.monotonic()
    with pytest.raises(DriverError, match=words):
        for _ in range(5):  # random drops may spare a reply or two
            drv.read()
    assert time.monotonic() - t < 1.0  # bounded: never a hang


def test_the_link_must_carry_a_tick():
    drv = SerialDriver("/dev/null", Calibration(), baud=115200)
    with pytest.raises(DriverError, match=r"carries 115 bytes at 115200 baud, one tick needs "
                       r"up to 204 .* period_s >= 0.018 s"):
        drv.check_period(0.01)
    drv.check_period(0.02)
    SerialDriver("/dev/null", Calibration(), baud=230400).check_period(0.01)


def test_a_full_evaluation_through_the_serial_driver(rig):
    emu, drv = rig
    cfg = TrialConfig(duration_cycles=150, noise=0.1)
    guard = Guard(Limiter(drv.calibration, cfg.period_s), EStop())
    r = run_trial(drv, InlineNet(), robot_experiment(duration_cycles=150), champion_wire(),
                  1001, cfg, OperatorEntry(ask=lambda prompt: "0.25"), guard)
    assert not r["failed"], r["reason"]
    assert r["fitness"] == 0.25 and r["terms"]["ticks"] == 150
    assert r["terms"]["missed_deadlines"] <= 15  # of 150 ticks, on a shared machine
    # 150 ticks and the final safe pose, once the emulator has read them all
    wait_for(lambda: len(emu.received) >= 151 * 12, 5, "the emulator to read every command")
    assert not emu.errors
    cal = drv.calibration.arrays()
    got = np.array([[m.pulse for m in emu.received[i:i + 12]]
                    for i in range(0, len(emu.received), 12)])
    assert (got >= cal["lo"]).all() and (got <= cal["hi"]).all()
    # the legs moved: the controller's CPG reached the servos
    assert np.ptp(got[:, SERVOS.index("H.L1")]) > 50


@pytest.mark.parametrize("fault", [{"mute": True}, {"garbage": 3}, {"drop": 0.3},
                                   {"delay_s": 0.05}])
def test_a_fault_mid_trial_fails_it_in_the_safe_pose(rig, fault):
    emu, drv = rig
    cfg = TrialConfig(duration_cycles=400, noise=0.1)
    guard = Guard(Limiter(drv.calibration, cfg.period_s), EStop())
    asked = []

    def source(prompt):
        asked.append(prompt)
        return "1"

    import threading
    threading.Timer(0.5, lambda: [setattr(emu.faults, k, v) for k, v in fault.items()]).start()
    t = time.monotonic()
    r = run_trial(drv, InlineNet(), robot_experiment(), champion_wire(), 1001, cfg,
                  OperatorEntry(ask=source), guard)
    assert time.monotonic() - t < 4.0
    assert r["failed"] and ("no reply" in r["reason"] or "garbage" in r["reason"]
                            or "bad reply" in r["reason"]), r["reason"]
    assert not asked  # a failed trial asks nobody for a distance
    safe = list(drv.calibration.safe_pulses())  # the last command is the safe pose
    wait_for(lambda: [m.pulse for m in emu.received[-12:]] == safe, 2, "the safe pose")
    assert not emu.errors
