"""A watchdog in its own process: the safe pose even when the whole endpoint is stopped.

The in-process :class:`~sgoce_dist.robot.safety.Watchdog` covers a stalled loop or a
blocked driver, but a stopped endpoint process (``SIGSTOP``, a frozen interpreter) stops
that thread too, while the servo controller keeps pulsing the last positions. For
drivers that can be reached from another process (the serial controller: a second
handle on the same port), :class:`ProcessWatchdog` adds a spawned supervisor that reads
the loop's heartbeat from shared memory and, when a tick is overdue by half a period,
writes the safe pose to the port itself, prefixed by ``ESC`` (which makes the controller
drop any half-written line the stopped process left behind). It also sends the safe pose
and exits when the endpoint process dies.
"""

from __future__ import annotations

import multiprocessing
import os
import time
from collections.abc import Callable

from .safety import Watchdog


def _supervise(port: str, baud: int, payload: bytes, period_s: float, timeout,
               heartbeat, armed, fired_at, parent: int) -> None:  # the child's main loop
    import serial

    try:
        ser = serial.Serial(port, baud, timeout=0, write_timeout=period_s)
    except (serial.SerialException, OSError, ValueError):
        return  # the endpoint's own driver says why it cannot open the port
    try:
        while True:
            time.sleep(period_s / 10)
            parent_gone = os.getppid() != parent
            overdue = armed.value and time.monotonic() - heartbeat.value > timeout.value
            if overdue or parent_gone:
                ser.write(payload)
                ser.flush()
                armed.value = 0
                fired_at.value = time.monotonic()
            if parent_gone:
                return
    finally:
        ser.close()


class ProcessWatchdog(Watchdog):
    """The in-process watchdog plus the supervisor process (see the module docstring).
    ``payload`` is the bytes that put the robot in its safe pose on ``port``."""

    def __init__(self, period_s: float, on_fire: Callable[[str], None], port: str,
                 baud: int, payload: bytes, timeout_s: float | None = None):
        super().__init__(period_s, on_fire, timeout_s)
        ctx = multiprocessing.get_context("spawn")
        self.heartbeat = ctx.Value("d", time.monotonic(), lock=False)
        self.timeout_v = ctx.Value("d", self.timeout_s, lock=False)
        self.armed_flag = ctx.Value("b", 0, lock=False)  # no semaphore to leak on a kill
        self.fired_at = ctx.Value("d", 0.0, lock=False)
        self.proc = ctx.Process(target=_supervise, name="sgoce-robot-supervisor", daemon=True,
                                args=(port, baud, b"\x1b" + payload, period_s, self.timeout_v,
                                      self.heartbeat, self.armed_flag, self.fired_at,
                                      os.getpid()))
        self.proc.start()

    def set_period(self, period_s: float) -> None:
        super().set_period(period_s)
        self.timeout_v.value = self.timeout_s

    def arm(self) -> None:
        self.heartbeat.value = time.monotonic()
        self.armed_flag.value = 1
        super().arm()

    def disarm(self) -> None:
        self.armed_flag.value = 0
        super().disarm()

    def kick(self) -> None:
        self.heartbeat.value = time.monotonic()
        super().kick()

    def close(self) -> None:
        super().close()
        self.armed_flag.value = 0
        if self.proc.is_alive():
            self.proc.kill()
        self.proc.join(timeout=2.0)
