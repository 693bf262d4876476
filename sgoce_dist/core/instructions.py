"""The SGOCE developmental instruction set: names, arities and parameters.

Arity rules (docs/core.md):

* ``DIVIDE`` has two children (mother continues with child 1, daughter with child 2).
* ``SIMULT3`` / ``SIMULT4`` / ``SIMULT8`` have 3 / 4 / 8 children executed in one step.
* ``JP`` and ``DIE`` are leaves (JP jumps to the root of subprogram ``k``).
* Every other instruction is a leaf in the paper's grammars, but may carry one
  *continuation* child in hand-written subprograms (``DRAW(..)[WAIT[WAIT[JP(k=13)]]]``):
  the cell executes the node, then reads the child at the next step.

Parameter ranges are the defaults of every grammar; a grammar (hence an experiment) may
override them. Angles are radians in the acting cell's local frame, distances are
substrate units, ``tau`` is in network time units (the simulator advances the
network 0.1 unit per 10 ms control cycle, so the range 0.1-10 spans 10 ms to 1 s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class ParamSpec:
    """One numeric parameter of an instruction.

    Attributes:
        name: short name used in the text form (``a``, ``r``, ``w``, ``b``, ``tau``, ``k``).
        lo: lower bound (inclusive).
        hi: upper bound (inclusive).
        integer: whether the value is an integer (only ``JP``'s ``k``).
    """

    name: str
    lo: float
    hi: float
    integer: bool = False

    def __post_init__(self) -> None:
        if not self.lo <= self.hi:
            raise ValueError(f"parameter {self.name}: lo={self.lo} > hi={self.hi}")

    def contains(self, value: float) -> bool:
        """Whether ``value`` is finite, within bounds (and integral if required)."""
        if not math.isfinite(value) or not self.lo <= value <= self.hi:
            return False
        return not self.integer or float(value).is_integer()


@dataclass(frozen=True)
class InstructionSpec:
    """Static description of one instruction.

    Attributes:
        name: the instruction symbol.
        params: its parameters, in text-form order.
        arities: the numbers of children a node of this instruction may have.
        structural: executes without consuming a development step (SIMULTn, JP).
    """

    name: str
    params: tuple[ParamSpec, ...]
    arities: tuple[int, ...]
    structural: bool = False


ANGLE = ParamSpec("a", -math.pi, math.pi)
DIV_R = ParamSpec("r", 0.0, 1.0)
LINK_R = ParamSpec("r", 0.0, 2.0)
WEIGHT = ParamSpec("w", -8.0, 8.0)
BIAS = ParamSpec("b", -4.0, 4.0)
TAU = ParamSpec("tau", 0.1, 10.0)
JUMP = ParamSpec("k", 0, 63, integer=True)

_LINK = (ANGLE, LINK_R, WEIGHT)
INSTRUCTIONS: dict[str, InstructionSpec] = {
    s.name: s
    for s in (
        InstructionSpec("DIVIDE", (ANGLE, DIV_R), (2,)),
        InstructionSpec("GROW", _LINK, (0, 1)),
        InstructionSpec("DRAW", _LINK, (0, 1)),
        InstructionSpec("GROW2", _LINK, (0, 1)),
        InstructionSpec("DRAW2", _LINK, (0, 1)),
        InstructionSpec("SETBIAS", (BIAS,), (0, 1)),
        InstructionSpec("SETTAU", (TAU,), (0, 1)),
        InstructionSpec("DIE", (), (0,)),
        InstructionSpec("WAIT", (), (0, 1)),
        InstructionSpec("NOLINK", (), (0, 1)),
        InstructionSpec("DEFBIAS", (), (0, 1)),
        InstructionSpec("DEFTAU", (), (0, 1)),
        InstructionSpec("JP", (JUMP,), (0,), structural=True),
        InstructionSpec("SIMULT3", (), (3,), structural=True),
        InstructionSpec("SIMULT4", (), (4,), structural=True),
        InstructionSpec("SIMULT8", (), (8,), structural=True),
    )
}

LINK_OPS = frozenset({"GROW", "DRAW", "GROW2", "DRAW2"})
"""Instructions that create a connection."""


def spec(op: str) -> InstructionSpec:
    """Return the spec of instruction ``op``; raises ValueError naming unknown symbols."""
    try:
        return INSTRUCTIONS[op]
    except KeyError:
        known = ", ".join(INSTRUCTIONS)
        raise ValueError(f"unknown instruction {op!r}; known: {known}") from None
