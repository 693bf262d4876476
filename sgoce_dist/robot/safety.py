"""Safety enforced by the endpoint: clamps and rate limits, watchdog, latched e-stop.

Nothing here trusts the caller. :class:`Limiter` is the last step before a driver:
whatever the network outputs (NaN, infinities, huge values) or a peer sends, what
reaches the servos is inside the calibration's limits and moves no faster than each
servo's ``max_speed``. :class:`Watchdog` is a thread that puts the robot in its safe pose
when the control loop misses its tick by more than half a period (the loop stalled, or
its driver blocked), i.e. within one control period of the missed tick.
:class:`EStop` latches: once tripped, nothing moves until an operator clears it.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

import numpy as np

from .calibration import Calibration

log = logging.getLogger("sgoce.robot")


class Limiter:
    """Clamp to the calibrated limits, then limit each target's change to what the servo
    may travel at ``max_speed`` since the last command (at most ``max_gap_s`` of it).

    A target further away is approached over several commands; the servo's own speed
    (``S``) is clamped too, so a controller that ignores one still obeys the other.
    """

    def __init__(self, calibration: Calibration, period_s: float, max_gap_s: float | None = None):
        self.cal = calibration
        self.period_s = float(period_s)
        self.max_gap_s = float(max_gap_s if max_gap_s is not None else 2 * period_s)
        self.last: np.ndarray | None = None
        self.t_last = 0.0

    def reset(self, pulses: np.ndarray | None, now: float) -> None:
        """Where the servos are (read back, or None: only the static clamp applies to the
        first command)."""
        self.last = None if pulses is None else self.cal.clamp(pulses, np.zeros(len(pulses)))[0]
        self.t_last = now

    def limit(self, pulses: np.ndarray, speeds: np.ndarray, now: float
              ) -> tuple[np.ndarray, np.ndarray]:
        p, s = self.cal.clamp(pulses, speeds)
        if self.last is not None:
            gap = min(max(now - self.t_last, 0.0), self.max_gap_s)
            step = np.floor(self.cal.arrays()["max_speed"] * gap).astype(int)
            p = np.clip(p, self.last - step, self.last + step)
        self.last, self.t_last = p, now
        return p, s


class EStop:
    """A latched emergency stop: :meth:`trip` from anywhere (signal handler, bus, the
    loop), :meth:`clear` only by an operator."""

    def __init__(self) -> None:
        self._tripped = threading.Event()
        self.reason = ""
        self.listeners: list[Callable[[str], None]] = []

    @property
    def tripped(self) -> bool:
        return self._tripped.is_set()

    def trip(self, reason: str) -> None:
        first = not self._tripped.is_set()
        self.reason = reason if first else self.reason
        self._tripped.set()
        if first:
            log.error("EMERGENCY STOP: %s (latched until an operator clears it)", reason)
        for f in list(self.listeners):
            try:
                f(reason)
            except Exception as e:  # noqa: BLE001 (a listener must not stop the others)
                log.error("e-stop listener failed: %s", e)

    def clear(self, operator: str) -> bool:
        if not self._tripped.is_set():
            return False
        log.warning("e-stop cleared by %s (was: %s)", operator, self.reason)
        self.reason = ""
        self._tripped.clear()
        return True


class Watchdog:
    """Fires ``on_fire(reason)`` once per arming when no :meth:`kick` came for
    ``timeout_s`` (default 1.5 control periods); checks every ``period_s / 10``.

    ``latencies`` records, per firing, how long after the missed tick (last kick plus
    one period) the safe pose had been sent.
    """

    def __init__(self, period_s: float, on_fire: Callable[[str], None],
                 timeout_s: float | None = None):
        self.period_s = float(period_s)
        self.timeout_s = float(timeout_s if timeout_s is not None else 1.5 * period_s)
        self.on_fire = on_fire
        self.latencies: list[float] = []
        self.fired = threading.Event()
        self._last = time.monotonic()
        self._armed = False
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name="robot-watchdog", daemon=True)
        self._thread.start()

    def set_period(self, period_s: float) -> None:
        """Watch ticks of another period (a trial's ``period_s``): timeout 1.5 periods."""
        with self._lock:
            self.period_s = float(period_s)
            self.timeout_s = 1.5 * self.period_s

    def arm(self) -> None:
        with self._lock:
            self._last = time.monotonic()
            self._armed = True
            self.fired.clear()

    def disarm(self) -> None:
        with self._lock:
            self._armed = False

    def kick(self) -> None:
        self._last = time.monotonic()

    def _run(self) -> None:
        while not self._stop.wait(self.period_s / 10):
            with self._lock:
                last, armed = self._last, self._armed
            if armed and time.monotonic() - last > self.timeout_s:
                with self._lock:
                    self._armed = False
                stalled = time.monotonic() - last
                try:
                    self.on_fire(f"control loop stalled: no tick for {stalled * 1000:.0f} ms "
                                 f"(period {self.period_s * 1000:.0f} ms)")
                finally:
                    self.latencies.append(time.monotonic() - (last + self.period_s))
                    self.fired.set()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
