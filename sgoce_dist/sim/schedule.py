"""Piecewise-constant command inputs over control cycles (``command.0``, ``command.1``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

N_COMMANDS = 2


@dataclass(frozen=True)
class InputSchedule:
    """Command values that change at given cycles and hold until the next change.

    Attributes:
        changes: ``(cycle, (command.0, command.1))`` pairs with strictly increasing cycles;
            values before the first change are 0.
    """

    changes: tuple[tuple[int, tuple[float, ...]], ...] = ()

    def __post_init__(self) -> None:
        last = -1
        norm = []
        for cycle, values in self.changes:
            vals = tuple(float(v) for v in values)
            if int(cycle) <= last or int(cycle) < 0:
                raise ValueError(f"InputSchedule cycles must be >= 0 and increasing, got {cycle}")
            if len(vals) != N_COMMANDS:
                raise ValueError(f"InputSchedule values need {N_COMMANDS} entries, got {vals}")
            last = int(cycle)
            norm.append((last, vals))
        object.__setattr__(self, "changes", tuple(norm))

    @classmethod
    def constant(cls, command0: float = 0.0, command1: float = 0.0) -> InputSchedule:
        """The same values for the whole evaluation."""
        return cls(((0, (command0, command1)),))

    @classmethod
    def boolean(cls, switches: tuple[int, ...], start: bool = False) -> InputSchedule:
        """``command.0`` toggling between 0 and 1 at each cycle in ``switches``."""
        changes, value = [(0, (float(start), 0.0))], start
        for c in switches:
            value = not value
            changes.append((int(c), (float(value), 0.0)))
        return cls(tuple(changes))

    def table(self, cycles: int) -> np.ndarray:
        """(cycles, 2) value of every command at every cycle."""
        out = np.zeros((cycles, N_COMMANDS))
        for cycle, values in self.changes:
            if cycle < cycles:
                out[cycle:] = values
        return out
