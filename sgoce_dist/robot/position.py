"""Where the robot is: the position sources a trial's fitness comes from.

``start()`` before the trial, ``sample()`` each tick (``(x, y)`` or None where unknown),
``distance()`` after it (forward, metres): the simulator's ground truth (sim-sect), an
operator's measurement typed in after the trial, or an external tracker.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable

from .driver import Driver, DriverError


class PositionSource(ABC):
    """Measures the robot's progress: ``start()`` before the trial, ``sample()`` each
    tick (``(x, y)`` or None where unknown), ``distance()`` after it (forward, m)."""

    def start(self) -> None:  # noqa: B027
        pass

    def sample(self) -> tuple[float, float] | None:
        return None

    @abstractmethod
    def distance(self) -> float: ...


class GroundTruth(PositionSource):
    """The simulator's own pose (``sim-sect``): forward = the start heading."""

    def __init__(self, driver: Driver):
        self.driver = driver

    def start(self) -> None:
        self.x0, self.y0, self.h0 = self.driver.ground_truth()

    def sample(self) -> tuple[float, float]:
        x, y, _ = self.driver.ground_truth()
        return x, y

    def distance(self) -> float:
        x, y, _ = self.driver.ground_truth()
        return (x - self.x0) * math.cos(self.h0) + (y - self.y0) * math.sin(self.h0)


class OperatorEntry(PositionSource):
    """A person measures the distance after the trial and types it (``ask`` prompts)."""

    def __init__(self, ask: Callable[[str], str] = input):
        self.ask = ask

    def distance(self) -> float:
        while True:
            text = self.ask("distance walked forward in metres (negative if backwards): ")
            try:
                d = float(text)
                if math.isfinite(d) and abs(d) < 100:
                    return d
            except ValueError:
                pass
            print(f"not a distance: {text!r}; type a number such as 0.42")


class Tracker(PositionSource):
    """An external tracker (motion capture, overhead camera): ``pose()`` returns the
    latest ``(x, y, heading)`` in metres / radians, or None while it has none."""

    def __init__(self, pose: Callable[[], tuple[float, float, float] | None]):
        self.pose = pose
        self.first: tuple[float, float, float] | None = None
        self.last: tuple[float, float, float] | None = None

    def start(self) -> None:
        self.first = self.last = self.pose()

    def sample(self) -> tuple[float, float] | None:
        p = self.pose()
        if p is not None:
            self.last = p
            if self.first is None:
                self.first = p
        return None if p is None else (p[0], p[1])

    def distance(self) -> float:
        if self.first is None or self.last is None:
            raise DriverError("the tracker never saw the robot")
        x0, y0, h0 = self.first
        return (self.last[0] - x0) * math.cos(h0) + (self.last[1] - y0) * math.sin(h0)
