"""The robot's calibration: which servo is which, its centre, direction and limits.

A SECT-like robot has two position servos per leg: ``H.<leg>`` swings the leg forward and
back (horizontal), ``V.<leg>`` lifts and lowers it (vertical). The controller speaks in
normalised units: a position ``p`` in ``[-1, 1]`` (``+1`` = fully forward / fully up) and
a speed ``s`` in ``[0, 1]`` (a fraction of the servo's ``max_speed``). The calibration
turns them into the servo controller's units (pulse widths in microseconds, speeds in
microseconds per second) and is the one place that knows the limits:

    pulse = centre + direction * span * p, clamped to [lo, hi]
    speed = clamp(s * max_speed, min_speed, max_speed)

``lo``/``hi`` are hard limits measured on the robot (a leg at ``lo`` or ``hi`` touches
nothing); every command the endpoint sends passes :meth:`Calibration.clamp`, whatever the
network or a peer asks for. Inputs (infra-red range and tactile sensors) map the
controller's analog bytes or digital pins onto ``[0, 1]``.

The file is TOML (``docs/robot.md`` walks through measuring each number)::

    [servo."H.L1"]
    channel = 0
    centre = 1500
    direction = 1
    span = 300
    lo = 1150
    hi = 1850
    max_speed = 1500
    [input."ir.left"]
    pin = "VA"
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

LEGS = ("L1", "L2", "L3", "R1", "R2", "R3")
AXES = ("H", "V")
SERVOS = tuple(f"{a}.{leg}" for leg in LEGS for a in AXES)
"""The 12 servos in actuator order: H.L1, V.L1, H.L2, ..."""
ANALOG_PINS = ("VA", "VB", "VC", "VD")
DIGITAL_PINS = ("A", "B", "C", "D")
PULSE_RANGE = (500, 2500)  # what an SSC-32 style controller accepts at all


class CalibrationError(ValueError):
    """A calibration file that cannot be used (names the servo and the field)."""


@dataclass(frozen=True)
class ServoCal:
    """One servo: channel, centre pulse (us), direction (+-1), span (us per unit of
    normalised position), hard limits ``lo <= hi`` (us), speed limits (us/s), safe pose."""

    name: str
    channel: int
    centre: int = 1500
    direction: int = 1
    span: int = 300
    lo: int = 1150
    hi: int = 1850
    max_speed: int = 1500
    min_speed: int = 50
    safe: float = 0.0   # normalised position of the safe pose (legs down, mid-swing)

    def __post_init__(self) -> None:
        bad = None
        ints = ("channel", "centre", "direction", "span", "lo", "hi", "max_speed", "min_speed")
        wrong = [f for f in ints if type(getattr(self, f)) is not int]
        if wrong or type(self.safe) not in (int, float):
            bad = f"{(wrong or ['safe'])[0]} must be a number (an integer for all but safe)"
        elif not (0 <= self.channel <= 31):
            bad = f"channel {self.channel} not in 0..31"
        elif self.direction not in (-1, 1):
            bad = f"direction {self.direction} is not 1 or -1"
        elif not (PULSE_RANGE[0] <= self.lo < self.hi <= PULSE_RANGE[1]):
            bad = f"limits lo={self.lo}, hi={self.hi} not within {PULSE_RANGE} with lo < hi"
        elif not (self.lo <= self.centre <= self.hi):
            bad = f"centre {self.centre} outside [lo, hi] = [{self.lo}, {self.hi}]"
        elif self.span <= 0:
            bad = f"span {self.span} must be > 0"
        elif not (0 < self.min_speed <= self.max_speed <= 20000):
            bad = f"speeds min={self.min_speed}, max={self.max_speed} need 0 < min <= max"
        elif not (math.isfinite(self.safe) and -1.0 <= self.safe <= 1.0):
            bad = f"safe {self.safe} not in [-1, 1]"
        if bad:
            raise CalibrationError(f"servo {self.name}: {bad}")


@dataclass(frozen=True)
class InputCal:
    """One sensor input: ``pin`` (VA..VD analog byte, A..D digital), ``invert``."""

    name: str
    pin: str
    invert: bool = False

    def __post_init__(self) -> None:
        if self.pin not in ANALOG_PINS + DIGITAL_PINS:
            raise CalibrationError(f"input {self.name}: pin {self.pin!r} is not one of "
                                   f"{', '.join(ANALOG_PINS + DIGITAL_PINS)}")

    @property
    def analog(self) -> bool:
        return self.pin in ANALOG_PINS


def _default_servos() -> tuple[ServoCal, ...]:
    # right-side servos mirrored: +1 = forward / up on both sides
    return tuple(ServoCal(n, i, direction=-1 if ".R" in n and n.startswith("H") else 1,
                          safe=-1.0 if n.startswith("V") else 0.0)
                 for i, n in enumerate(SERVOS))


def _default_inputs() -> tuple[InputCal, ...]:
    return (InputCal("ir.left", "VA"), InputCal("ir.right", "VB"),
            InputCal("touch.left", "A", invert=True), InputCal("touch.right", "B", invert=True))


@dataclass(frozen=True)
class Calibration:
    """All servos (in :data:`SERVOS` order) and inputs; vectorised clamps."""

    servos: tuple[ServoCal, ...] = field(default_factory=_default_servos)
    inputs: tuple[InputCal, ...] = field(default_factory=_default_inputs)

    def __post_init__(self) -> None:
        names = [s.name for s in self.servos]
        if tuple(names) != SERVOS:
            missing = sorted(set(SERVOS) - set(names))
            extra = sorted(set(names) - set(SERVOS))
            raise CalibrationError(f"calibration: servos must be exactly {', '.join(SERVOS)}"
                                   f" (missing {missing or 'none'}, unknown {extra or 'none'})")
        chans = [s.channel for s in self.servos]
        if len(set(chans)) != len(chans):
            raise CalibrationError(f"calibration: two servos share a channel ({chans})")
        pins = [i.pin for i in self.inputs]
        if len(set(pins)) != len(pins):
            raise CalibrationError(f"calibration: two inputs share a pin ({pins})")
        arr = {k: np.array([getattr(s, k) for s in self.servos], float)
               for k in ("channel", "centre", "direction", "span", "lo", "hi", "max_speed",
                         "min_speed", "safe")}
        object.__setattr__(self, "_a", arr)

    def arrays(self) -> dict[str, np.ndarray]:
        return self._a  # type: ignore[attr-defined]

    @property
    def channels(self) -> np.ndarray:
        return self._a["channel"].astype(int)  # type: ignore[attr-defined]

    def to_pulse(self, position: np.ndarray) -> np.ndarray:
        """Normalised positions (any real, NaN = the safe pose) -> clamped integer pulses."""
        a = self._a  # type: ignore[attr-defined]
        p = np.asarray(position, float)
        p = np.where(np.isfinite(p), np.clip(p, -1.0, 1.0), a["safe"])
        pulse = np.rint(a["centre"] + a["direction"] * a["span"] * p)
        return np.clip(pulse, a["lo"], a["hi"]).astype(int)

    def to_position(self, pulse: np.ndarray) -> np.ndarray:
        """Pulses -> normalised positions (the inverse of :meth:`to_pulse` inside limits)."""
        a = self._a  # type: ignore[attr-defined]
        return (np.asarray(pulse, float) - a["centre"]) / (a["direction"] * a["span"])

    def to_speed(self, speed: np.ndarray) -> np.ndarray:
        """Normalised speeds (any real, NaN = slowest) -> integer us/s in [min, max]."""
        a = self._a  # type: ignore[attr-defined]
        s = np.asarray(speed, float)
        s = np.where(np.isfinite(s), np.clip(s, 0.0, 1.0), 0.0)
        return np.clip(np.rint(s * a["max_speed"]), a["min_speed"], a["max_speed"]).astype(int)

    def clamp(self, pulse: np.ndarray, speed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Raw controller units -> within every servo's limits (NaN -> safe pose, slowest)."""
        a = self._a  # type: ignore[attr-defined]
        p = np.asarray(pulse, float)
        s = np.asarray(speed, float)
        safe = self.to_pulse(np.full(len(self.servos), np.nan))
        p = np.where(np.isfinite(p), p, safe)
        s = np.where(np.isfinite(s), s, a["min_speed"])
        return (np.clip(np.rint(p), a["lo"], a["hi"]).astype(int),
                np.clip(np.rint(s), a["min_speed"], a["max_speed"]).astype(int))

    def safe_pulses(self) -> np.ndarray:
        return self.to_pulse(self._a["safe"])  # type: ignore[attr-defined]

    @classmethod
    def load(cls, path: str | Path) -> Calibration:
        try:
            data = tomllib.loads(Path(path).read_text())
        except (OSError, tomllib.TOMLDecodeError) as e:
            raise CalibrationError(f"calibration {path}: {e}") from None
        return cls.from_dict(data, str(path))

    @classmethod
    def from_dict(cls, data: dict, where: str = "calibration") -> Calibration:
        """``{"servo": {name: {...}}, "input": {name: {...}}}``; servos not named keep the
        defaults (so a file may override only what it measured)."""
        known_top = {"servo", "input"}
        if set(data) - known_top:
            raise CalibrationError(f"{where}: unknown section(s) {sorted(set(data) - known_top)}"
                                   f" (expected {sorted(known_top)})")
        defaults = {s.name: s for s in _default_servos()}
        given = data.get("servo", {})
        unknown = sorted(set(given) - set(SERVOS))
        if unknown:
            raise CalibrationError(f"{where}: unknown servo(s) {unknown} (servos: "
                                   f"{', '.join(SERVOS)})")
        servos = []
        fields = set(ServoCal.__dataclass_fields__) - {"name"}
        for name in SERVOS:
            d = given.get(name, {})
            bad = sorted(set(d) - fields)
            if bad:
                raise CalibrationError(f"{where}: servo {name}: unknown field(s) {bad}")
            base = defaults[name]
            kw = {f: d.get(f, getattr(base, f)) for f in fields}
            try:
                servos.append(ServoCal(name, **kw))
            except CalibrationError:
                raise
            except (TypeError, ValueError) as e:  # e.g. a string where a number belongs
                raise CalibrationError(f"{where}: servo {name}: {e}") from None
        inputs = _default_inputs()
        if "input" in data:
            inputs = tuple(InputCal(n, str(d.get("pin", "")), bool(d.get("invert", False)))
                           for n, d in data["input"].items())
        return cls(tuple(servos), inputs)
