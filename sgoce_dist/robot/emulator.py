"""A software SSC-32 style servo controller on a pseudo-terminal, with injectable faults.

``Emulator()`` opens a pty pair; the driver opens :attr:`Emulator.port` (the slave side)
exactly as it would open ``/dev/ttyUSB0``. A thread reads command lines from the master
side and answers them as the controller does (``robot/ssc32.py``); servo motion is
modelled: each servo's pulse moves towards its target at the commanded speed (or at
once without ``S``), so ``QP`` reads back intermediate positions. Input pins read what
``inputs`` (a callable returning ``{pin: value}``) says.

Faults (:class:`Faults`, changeable while running; random ones drawn from a seeded
generator): each reply byte dropped with probability ``drop``, ``garbage`` random bytes
appended to each reply, ``mute`` (no reply at all), ``delay_s`` before each reply.
Every move the emulator receives is kept in :attr:`received` (tests check that none
leaves the calibrated limits). ``realtime_priority`` N > 0 puts the answering thread
under SCHED_FIFO at N where the host allows it, so a busy host does not make the
"controller" late, as it would not make a real one late.
"""

from __future__ import annotations

import contextlib
import os
import select
import termios
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .ssc32 import CR, ESC, MAX_LINE, Move, ProtocolError, parse_command

VERSION = b"SSC32-EMU-1.0\r"


@dataclass
class Faults:
    drop: float = 0.0      # probability of dropping each reply byte
    garbage: int = 0       # random bytes appended to each reply
    mute: bool = False     # answer nothing
    delay_s: float = 0.0   # wait before answering


class Emulator:
    """See the module docstring. Use as a context manager (or call :meth:`close`)."""

    def __init__(self, inputs: Callable[[], dict[str, int]] | None = None, seed: int = 0,
                 channels: int = 32, start_pulse: int = 1500, realtime_priority: int = 0):
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        attrs = termios.tcgetattr(self.slave)
        attrs[3] &= ~termios.ECHO
        termios.tcsetattr(self.slave, termios.TCSANOW, attrs)
        self.port = os.ttyname(self.slave)
        self.inputs = inputs or (lambda: {})
        self.faults = Faults()
        self.rng = np.random.default_rng(seed)
        self.pulse = np.full(channels, float(start_pulse))
        self.target = self.pulse.copy()
        self.speed = np.full(channels, np.inf)
        self.received: list[Move] = []
        self.received_at: list[float] = []  # monotonic time each move's line was read
        self.cancels = 0                    # lines cancelled by ESC
        self.errors: list[str] = []
        self.lines = 0
        self._lock = threading.Lock()
        self._t = time.monotonic()
        self._stop = threading.Event()
        self._priority = int(realtime_priority)
        self._thread = threading.Thread(target=self._run, name="ssc32-emulator", daemon=True)
        self._thread.start()

    # -- servo model -------------------------------------------------------------------
    def _advance(self) -> None:
        now = time.monotonic()
        dt, self._t = now - self._t, now
        step = self.speed * dt  # inf: no S given, the servo jumps
        self.pulse = self.pulse + np.clip(self.target - self.pulse, -step, step)

    def pulses(self) -> np.ndarray:
        """The servos' current pulses (us)."""
        with self._lock:
            self._advance()
            return self.pulse.copy()

    # -- serving -----------------------------------------------------------------------
    def _answer(self, line: bytes) -> bytes:
        cmd = parse_command(line)
        out = bytearray()
        with self._lock:
            self._advance()
            now = time.monotonic()
            for mv in cmd.moves:
                self.received.append(mv)
                self.received_at.append(now)
                if not 500 <= mv.pulse <= 2500:
                    self.errors.append(f"pulse {mv.pulse} out of range on #{mv.channel}")
                    continue
                self.target[mv.channel] = mv.pulse
                self.speed[mv.channel] = np.inf if mv.speed is None else max(1, mv.speed)
            for ch in cmd.stops:
                self.target[ch] = self.pulse[ch]
            values = self.inputs()
            for what, ch in cmd.queries:
                if what == "QP":
                    out.append(int(round(self.pulse[ch] / 10)) & 0xFF)
                elif what.startswith("V"):
                    out.append(int(values.get(what, 0)) & 0xFF)
                else:
                    out.append(0x31 if values.get(what, 1) else 0x30)
        if cmd.version:
            out += VERSION
        return bytes(out)

    def _send(self, reply: bytes) -> None:
        f = self.faults
        if not reply or f.mute:
            return
        if f.delay_s:
            time.sleep(f.delay_s)
        if f.drop:
            keep = self.rng.random(len(reply)) >= f.drop
            reply = bytes(b for b, k in zip(reply, keep, strict=True) if k)
        if f.garbage:
            reply += bytes(self.rng.integers(0, 256, f.garbage, dtype=np.uint8))
        with contextlib.suppress(OSError):
            os.write(self.master, reply)

    def _run(self) -> None:
        if self._priority and hasattr(os, "sched_setscheduler"):
            # A controller answers within its reply time whatever the host does: this
            # thread alone under SCHED_FIFO (Linux: pid 0 = the calling thread), if allowed.
            with contextlib.suppress(OSError):
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self._priority))
        buf = bytearray()
        while not self._stop.is_set():
            try:
                r, _, _ = select.select([self.master], [], [], 0.05)
                if not r:
                    continue
                data = os.read(self.master, 4096)
            except OSError:
                return
            for b in data:
                if b == ESC:
                    buf.clear()
                    self.cancels += 1
                elif bytes([b]) == CR:
                    line, buf = bytes(buf), bytearray()
                    self.lines += 1
                    try:
                        self._send(self._answer(line))
                    except ProtocolError as e:
                        self.errors.append(str(e))
                elif len(buf) < MAX_LINE:
                    buf.append(b)
                else:
                    self.errors.append("line too long")
                    buf.clear()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        for fd in (self.master, self.slave):
            with contextlib.suppress(OSError):
                os.close(fd)

    def __enter__(self) -> Emulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
