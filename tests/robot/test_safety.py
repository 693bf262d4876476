"""The watchdog, the e-stop and the network process: stalls end in the safe pose within
one control period, stops latch."""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest

from sgoce_dist.robot.brain import Brain
from sgoce_dist.robot.position import PositionSource
from sgoce_dist.robot.safety import EStop, Limiter, Watchdog
from sgoce_dist.robot.trial import Guard, InlineNet, TrialConfig, run_trial

from .helpers import RecordingDriver, champion_wire, robot_experiment

PERIOD = 0.01


def test_watchdog_fires_within_one_period_of_the_missed_tick():
    """Five stalls: never a firing while the loop ticks; the safe pose within one period
    of the missed tick (the median; a loaded shared machine may delay one wake-up)."""
    fired = []
    wd = Watchdog(PERIOD, lambda why: fired.append((time.monotonic(), why)))
    lat = []
    try:
        for _ in range(5):
            wd.arm()
            for _ in range(20):  # a loop that ticks on time: no firing
                time.sleep(PERIOD / 2)
                wd.kick()
            assert not wd.fired.is_set()
            last = time.monotonic()
            wd.kick()
            assert wd.fired.wait(1.0)
            t, why = fired[-1]
            assert "stalled" in why
            lat.append(t - (last + PERIOD))
        assert sorted(lat)[2] < PERIOD and max(lat) < 3 * PERIOD, lat
        assert sorted(wd.latencies)[2] < PERIOD
    finally:
        wd.close()


def test_estop_latches_until_an_operator_clears_it():
    e, seen = EStop(), []
    e.listeners.append(seen.append)
    assert not e.clear("op")  # nothing to clear
    e.trip("first")
    e.trip("second")
    assert e.tripped and e.reason == "first" and seen == ["first", "second"]
    assert e.clear("op") and not e.tripped


def _guard(drv, watchdog=True):
    g = Guard(Limiter(drv.calibration, PERIOD), EStop(), None, threading.Event())

    def fire(why):
        drv.safe_pose()
        g.abort_reason = f"watchdog: {why}"
        g.abort.set()
    if watchdog:
        g.watchdog = Watchdog(PERIOD, fire)
    return g


class _NoPosition(PositionSource):
    def distance(self) -> float:
        return 0.0


def test_a_blocked_driver_trips_the_watchdog_and_the_safe_pose():
    """Three stalls at different phases: the safe pose within one period of the missed
    tick (the median; a loaded shared machine may delay one thread wake-up). Each stall
    comes a while after the trial's first command, not after a fixed time from its
    start: a loaded machine may take longer than that to build the controller."""
    lat = []
    for k in range(3):
        drv = RecordingDriver()
        g = _guard(drv)

        def stall(drv=drv, k=k):
            drv.commanded.wait(10)
            time.sleep(0.1 + 0.0033 * k)
            drv.block.set()

        threading.Thread(target=stall, daemon=True).start()
        # the port unblocks once the watchdog has aborted the trial (not after 5 s)
        threading.Thread(target=lambda g=g, drv=drv: g.abort.wait(10) and drv.release.set(),
                         daemon=True).start()
        try:
            t0 = time.monotonic()
            r = run_trial(drv, InlineNet(), robot_experiment(), champion_wire(), 1,
                          TrialConfig(), _NoPosition(), g)
            assert r["failed"] and "watchdog" in r["reason"], r["reason"]
            assert time.monotonic() - t0 < 7.0
            last_cmd = max(t for t, _, _ in drv.commands)
            lat.append(min(t for t in drv.safe_times if t > last_cmd) - (last_cmd + PERIOD))
        finally:
            drv.release.set()
            g.watchdog.close()
    assert sorted(lat)[1] < PERIOD and max(lat) < 3 * PERIOD, lat


def signal_once_ticking(drv: RecordingDriver, pid: int, sig: int) -> None:
    """Send ``sig`` to ``pid`` once the trial has ticked 20 times (after the network's
    spawn and development), from a thread."""
    def send():
        t_end = time.monotonic() + 30
        while len(drv.commands) < 20 and time.monotonic() < t_end:
            time.sleep(0.005)
        os.kill(pid, sig)
    threading.Thread(target=send, daemon=True).start()


def test_a_stopped_network_process_fails_the_trial_in_the_safe_pose():
    drv = RecordingDriver()
    g = _guard(drv, watchdog=False)
    brain = Brain()
    try:
        signal_once_ticking(drv, brain.pid, signal.SIGSTOP)
        r = run_trial(drv, brain, robot_experiment(), champion_wire(), 1, TrialConfig(),
                      _NoPosition(), g)
        assert r["failed"] and "controller stalled" in r["reason"], r["reason"]
        assert "twice running" in r["reason"]
        # one late answer holds the targets for a tick; the second missed answer (half a
        # tick into the next one) is the stall: the safe pose 2.5 periods after the last
        # command, one period after the first missed answer
        last_cmd = max(t for t, _, _ in drv.commands)
        assert min(t for t in drv.safe_times if t > last_cmd) - last_cmd < 3 * PERIOD
    finally:
        brain.kill()


def test_estop_mid_trial_ends_it_and_refuses_the_next():
    drv = RecordingDriver()
    g = _guard(drv, watchdog=False)
    g.estop.listeners.append(lambda why: drv.safe_pose())
    threading.Timer(0.3, g.estop.trip, ("operator pressed the button",)).start()
    r = run_trial(drv, InlineNet(), robot_experiment(), champion_wire(), 1, TrialConfig(),
                  _NoPosition(), g)
    assert r["failed"] and "emergency stop: operator pressed" in r["reason"]
    n = len(drv.commands)
    r2 = run_trial(drv, InlineNet(), robot_experiment(), champion_wire(), 1, TrialConfig(),
                   _NoPosition(), g)
    assert r2["failed"] and "emergency stop" in r2["reason"] and len(drv.commands) == n
    assert drv.safe_times


@pytest.mark.parametrize("genome, words", [({"not": "a genome"}, "development failed")])
def test_a_genome_that_cannot_develop_is_a_failed_result(genome, words):
    drv, brain = RecordingDriver(), Brain()
    try:
        r = run_trial(drv, brain, robot_experiment(), genome, 1, TrialConfig(), _NoPosition(),
                      _guard(drv, watchdog=False))
    finally:
        brain.close()
    assert r["failed"] and words in r["reason"] and not drv.commands


class _LateOnce(InlineNet):
    """A network whose answer to one tick comes too late."""

    def __init__(self, late_tick: int):
        self.calls, self.late_tick = 0, late_tick

    def receive(self, timeout_s):
        self.calls += 1
        return None if self.calls == self.late_tick else super().receive(timeout_s)


def test_one_late_answer_holds_the_targets_for_that_tick_only():
    drv = RecordingDriver()
    cfg = TrialConfig(duration_cycles=50)
    r = run_trial(drv, _LateOnce(10), robot_experiment(), champion_wire(), 1, cfg,
                  _NoPosition(), _guard(drv, watchdog=False))
    assert not r["failed"], r["reason"]
    assert r["terms"]["late_network"] == 1 and len(drv.commands) == 49


def test_the_watchdog_follows_the_trial_period():
    fired = []
    wd = Watchdog(PERIOD, fired.append)
    try:
        wd.set_period(0.02)  # a 20 ms trial: ticks 15 ms apart are on time
        wd.arm()
        for _ in range(20):
            time.sleep(0.015)
            wd.kick()
        assert not fired and wd.timeout_s == pytest.approx(0.03)
    finally:
        wd.close()


def test_a_network_process_that_dies_mid_trial_fails_it_in_the_safe_pose():
    drv = RecordingDriver()
    brain = Brain()
    try:
        signal_once_ticking(drv, brain.pid, signal.SIGKILL)
        r = run_trial(drv, brain, robot_experiment(), champion_wire(), 1, TrialConfig(),
                      _NoPosition(), _guard(drv, watchdog=False))
        assert r["failed"] and ("network process died" in r["reason"]
                                or "controller stalled" in r["reason"]), r["reason"]
        assert drv.safe_times and max(drv.safe_times) > max(t for t, _, _ in drv.commands)
    finally:
        brain.kill()
