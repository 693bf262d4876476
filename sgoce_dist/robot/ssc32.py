"""The SSC-32 style serial servo-controller protocol: command encoding, reply parsing.

A widely used family of hobby servo controllers (Lynxmotion SSC-32/SSC-32U and the many
boards that speak its protocol) takes ASCII command lines ending in a carriage return:

* ``#<ch>P<pulse>S<speed>`` (repeated, one group): move each servo to ``pulse`` us at
  ``speed`` us/s; a group starts together when the ``\\r`` arrives. ``<esc>`` (27)
  cancels the line.
* ``QP <ch>`` (repeatable): one binary byte per servo, its current pulse / 10.
* ``VA`` .. ``VD``: one binary byte (0-255) per analog input; ``A`` .. ``D``: one ASCII
  ``0``/``1`` per digital input. Several reads may share a line; replies are
  concatenated in order.
* ``VER``: a version line; ``STOP <ch>``: stop a servo where it is.

This module is pure (bytes in, values out): the driver (``robot/serial_driver.py``) and
the emulator (``robot/emulator.py``) both use it, so they cannot disagree.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

CR = b"\r"
ESC = 27
MAX_LINE = 512
_TOKEN = re.compile(rb"\s*(#\s*\d+|QP|VER|STOP|V[A-D]|[A-D]|[PST]-?\d+|-?\d+)", re.I)


class ProtocolError(ValueError):
    """A reply or command line that does not parse (says what was expected)."""


def move_line(channels: Sequence[int], pulses: Sequence[int], speeds: Sequence[int]) -> bytes:
    """One command group moving every servo (integers only; the caller has clamped)."""
    parts = [f"#{int(c)}P{int(p)}S{int(s)}" for c, p, s in zip(channels, pulses, speeds,
                                                              strict=True)]
    return "".join(parts).encode("ascii") + CR


def query_line(channels: Sequence[int], pins: Sequence[str]) -> bytes:
    """Positions of ``channels`` then the inputs ``pins`` in one line."""
    parts = [f"QP{int(c)}" for c in channels] + [str(p) for p in pins]
    return "".join(parts).encode("ascii") + CR  # no spaces: the link is the bottleneck


def tick_bytes(channels: Sequence[int], pins: Sequence[str]) -> int:
    """Bytes sent per control tick at most: one move group (4-digit pulses, speeds up to
    5 digits) and one query line."""
    move = sum(len(f"#{int(c)}P2500S20000") for c in channels) + 1
    return move + len(query_line(channels, pins))


def reply_length(channels: Sequence[int], pins: Sequence[str]) -> int:
    """Bytes the controller answers to :func:`query_line` (one per servo and per input)."""
    return len(channels) + len(pins)


@dataclass(frozen=True)
class Reading:
    """A parsed query reply: pulses (us, 10 us resolution) and raw input values
    (analog 0-255, digital 0/1)."""

    pulses: tuple[int, ...]
    inputs: tuple[int, ...]


def parse_reply(data: bytes, channels: Sequence[int], pins: Sequence[str]) -> Reading:
    """Parse the answer to :func:`query_line`; anything else is a :class:`ProtocolError`."""
    n = reply_length(channels, pins)
    if len(data) != n:
        raise ProtocolError(f"reply of {len(data)} bytes, expected {n}")
    pulses = tuple(10 * b for b in data[:len(channels)])
    if any(not 50 <= p <= 2500 for p in pulses):
        raise ProtocolError(f"servo position out of range in reply: {list(pulses)}")
    vals = []
    for pin, b in zip(pins, data[len(channels):], strict=True):
        if pin.startswith("V"):
            vals.append(b)
        elif b in (0x30, 0x31):
            vals.append(b - 0x30)
        else:
            raise ProtocolError(f"digital input {pin} answered byte {b}, expected '0' or '1'")
    return Reading(pulses, tuple(vals))


# -- the controller side (the emulator) ----------------------------------------------------
@dataclass(frozen=True)
class Move:
    channel: int
    pulse: int
    speed: int | None  # None: as fast as the servo goes


@dataclass(frozen=True)
class Command:
    """A parsed line: servo moves, queries in order (("QP", ch) / ("VA", None) / ...),
    servos to stop, and whether it asked for the version."""

    moves: tuple[Move, ...] = ()
    queries: tuple[tuple[str, int | None], ...] = ()
    stops: tuple[int, ...] = ()
    version: bool = False


def parse_command(line: bytes) -> Command:
    """Parse one line (without its ``\\r``) as an SSC-32 style controller does."""
    if len(line) > MAX_LINE:
        raise ProtocolError(f"line of {len(line)} bytes (at most {MAX_LINE})")
    pos, toks = 0, []
    while pos < len(line):
        m = _TOKEN.match(line, pos)
        if not m:
            if line[pos:].strip() == b"":
                break
            raise ProtocolError(f"unexpected {line[pos:pos + 8]!r} at byte {pos}")
        toks.append(m.group(1).replace(b" ", b"").upper().decode("ascii"))
        pos = m.end()
    moves, queries, stops, version = [], [], [], False
    i = 0
    while i < len(toks):
        t = toks[i]
        if t.startswith("#"):
            ch = int(t[1:])
            pulse = speed = None
            while i + 1 < len(toks) and toks[i + 1][0] in "PST" and toks[i + 1] not in (
                    "STOP",):
                i += 1
                if toks[i][0] == "P":
                    pulse = int(toks[i][1:])
                elif toks[i][0] == "S":
                    speed = int(toks[i][1:])
            if pulse is None or not 0 <= ch <= 31:
                raise ProtocolError(f"servo command {t} without a pulse or bad channel")
            moves.append(Move(ch, pulse, speed))
        elif t in ("QP", "STOP"):
            if i + 1 >= len(toks) or not toks[i + 1].lstrip("-").isdigit():
                raise ProtocolError(f"{t} without a channel")
            i += 1
            (queries.append(("QP", int(toks[i]))) if t == "QP" else stops.append(int(toks[i])))
        elif t == "VER":
            version = True
        elif t in ("VA", "VB", "VC", "VD", "A", "B", "C", "D"):
            queries.append((t, None))
        else:
            raise ProtocolError(f"unexpected token {t}")
        i += 1
    return Command(tuple(moves), tuple(queries), tuple(stops), version)
