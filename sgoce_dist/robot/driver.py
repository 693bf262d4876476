"""The one interface every robot driver implements, and the serial servo-controller driver.

A driver speaks the controller's units (pulses in us, speeds in us/s) for the 12 servos of
:data:`~sgoce_dist.robot.calibration.SERVOS`; everything it is told to send has already
been clamped by the endpoint (``robot/safety.py``). It reads servo positions back and the
sensor inputs, normalised to ``[0, 1]``.

Threads: :meth:`Driver.read` and :meth:`Driver.command` are called by the control loop;
:meth:`Driver.safe_pose` may be called from the watchdog thread at any time, also while
the control loop is blocked inside :meth:`read`, so drivers guard writes with their own
lock and bound every wait.
"""

from __future__ import annotations

import contextlib
import threading
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from . import ssc32
from .calibration import Calibration


class DriverError(RuntimeError):
    """The robot did not answer as it should (the trial fails with this reason)."""


@dataclass(frozen=True)
class Observation:
    """One reading: wall time, the servos' normalised positions (``SERVOS`` order) and
    the sensors by name, each in ``[0, 1]``."""

    t: float
    positions: np.ndarray
    sensors: dict[str, float]


class Driver(ABC):
    """See the module docstring."""

    calibration: Calibration
    can_reset: bool = False  # True: :meth:`reset` puts the robot in its start pose itself

    def open(self) -> None:  # noqa: B027 (optional hook)
        """Connect (called once before the first trial)."""

    @abstractmethod
    def read(self) -> Observation: ...

    @abstractmethod
    def command(self, pulses: np.ndarray, speeds: np.ndarray) -> None: ...

    @abstractmethod
    def safe_pose(self) -> None:
        """Send the calibrated safe pose now; thread-safe, returns within a period."""

    def reset(self) -> None:  # noqa: B027
        """Put the robot in its start pose (only drivers with ``can_reset``)."""

    def check_period(self, period_s: float) -> None:  # noqa: B027
        """Raise :class:`DriverError` if the robot cannot be driven at this period."""

    def ground_truth(self) -> tuple[float, float, float] | None:
        """(x, y, heading) from the simulator, None for real robots."""
        return None

    def stable(self) -> bool | None:
        """Whether the body stands clear of the ground (simulators), None if unknown."""
        return None

    def close(self) -> None:  # noqa: B027
        """Disconnect (after a last safe pose)."""


class SerialDriver(Driver):
    """An SSC-32 style controller on a serial port (``pyserial``).

    Each :meth:`read` sends one query line (``QP`` for the 12 servos, then the inputs) and
    waits at most ``reply_timeout_s`` for the exact reply length; a short reply, extra
    bytes or an impossible value is a :class:`DriverError` (the input buffer is then
    flushed, so the next read starts clean).
    """

    def __init__(self, port: str, calibration: Calibration, baud: int = 115200,
                 reply_timeout_s: float = 0.005, write_timeout_s: float = 0.005):
        self.port, self.baud = port, int(baud)
        self.calibration = calibration
        self.reply_timeout_s, self.write_timeout_s = reply_timeout_s, write_timeout_s
        self.pins = [i.pin for i in calibration.inputs]
        self.channels = list(calibration.channels)
        self._query = ssc32.query_line(self.channels, self.pins)
        self._n = ssc32.reply_length(self.channels, self.pins)
        self._wlock = threading.Lock()
        self._ser = None

    def check_period(self, period_s: float) -> None:
        """A tick's bytes must fit the serial link (8N1: baud / 10 bytes per second)."""
        need = ssc32.tick_bytes(self.channels, self.pins)
        have = int(self.baud / 10 * period_s)
        if need > have:
            raise DriverError(
                f"a {period_s * 1000:g} ms control period carries {have} bytes at "
                f"{self.baud} baud, one tick needs up to {need} (servo commands and a query):"
                f" use a faster link (--baud) or period_s >= "
                f"{need * 10 / self.baud:.3f} s")

    def open(self) -> None:
        import serial  # pyserial: the standard, well-kept serial-port library

        try:
            self._ser = serial.Serial(self.port, self.baud, timeout=self.reply_timeout_s,
                                      write_timeout=self.write_timeout_s)
        except (serial.SerialException, OSError, ValueError) as e:
            raise DriverError(f"cannot open serial port {self.port}: {e}") from None

    def _write(self, data: bytes) -> None:
        import serial

        if self._ser is None:
            raise DriverError("serial port not open")
        if not self._wlock.acquire(timeout=self.write_timeout_s * 4):
            raise DriverError("serial port busy (a write did not finish)")
        try:
            self._ser.write(data)
        except (serial.SerialException, OSError) as e:
            raise DriverError(f"serial write failed: {e}") from None
        finally:
            self._wlock.release()

    def read(self) -> Observation:
        import serial

        if self._ser is None:
            raise DriverError("serial port not open")
        try:
            self._ser.reset_input_buffer()  # a late reply to an earlier query is stale
        except (serial.SerialException, OSError) as e:
            raise DriverError(f"serial port failed: {e}") from None
        self._write(self._query)
        try:
            data = self._ser.read(self._n)
            extra = self._ser.in_waiting
        except (serial.SerialException, OSError) as e:
            raise DriverError(f"serial read failed: {e}") from None
        t = time.time()
        if extra:
            self._ser.reset_input_buffer()
            raise DriverError(f"garbage from the controller: {extra} bytes more than the "
                              f"{self._n} expected")
        if len(data) < self._n:
            raise DriverError(f"no reply from the controller within "
                              f"{self.reply_timeout_s * 1000:.0f} ms (got {len(data)} of "
                              f"{self._n} bytes)")
        try:
            r = ssc32.parse_reply(data, self.channels, self.pins)
        except ssc32.ProtocolError as e:
            self._ser.reset_input_buffer()
            raise DriverError(f"bad reply from the controller: {e}") from None
        pos = self.calibration.to_position(np.array(r.pulses, float))
        sensors = {}
        for cal, v in zip(self.calibration.inputs, r.inputs, strict=True):
            x = v / 255.0 if cal.analog else float(v)
            sensors[cal.name] = 1.0 - x if cal.invert else x
        return Observation(t, pos, sensors)

    def command(self, pulses: np.ndarray, speeds: np.ndarray) -> None:
        self._write(ssc32.move_line(self.channels, pulses, speeds))

    def safe_line(self) -> bytes:
        """The command line of the safe pose (also what the supervisor process sends)."""
        cal = self.calibration
        return ssc32.move_line(self.channels, cal.safe_pulses(),
                               cal.arrays()["max_speed"].astype(int))

    def safe_pose(self) -> None:
        self._write(self.safe_line())

    def close(self) -> None:
        if self._ser is not None:
            with contextlib.suppress(DriverError):
                self.safe_pose()
            self._ser.close()
            self._ser = None
