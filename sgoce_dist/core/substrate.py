"""Developmental substrates: modules, fixed cells, precursor frames, permissions, config.

A :class:`Setup` is the experimenter's initial arrangement (paper §3.1, Figure 1):

* **modules** (:class:`Module`): one rectangular region each, in one shared 2-D
  coordinate plane; each module is a separate *layer* (cells of different modules never
  see each other through GROW/DRAW, only through GROW2/DRAW2). Module ``i`` has ``id == i``;
  module 0 is the locomotion module (the paper's "Module 1").
* **sensory cells** (:class:`SensorCell`): inputs, named after their sensor
  (``angle.L1``, ``command.0``, ``odour.left``...).
* **motoneurons** (:class:`Motoneuron`): neurons named after the actuator they drive
  (``PS.L1``...), with their bias and time constant.
* **precursor cells** (:class:`Precursor`): the cells that read the genome, each with a
  local frame (origin = its position, orientation ``phi``, handedness ``h = +-1``) and the
  index of the subprogram it starts reading.
* **inter-module permissions** ``inter``: the ordered module pairs ``(src, dst)`` for
  which a cell of ``src`` executing GROW2/DRAW2 looks for partners in ``dst``. ``None``
  (the default) means "every module other than 0 into module 0" (the paper's setups:
  new modules connect into the locomotion module only; Module 3 -> Module 2 forbidden).

The projection of a local frame of module ``src`` into module ``dst`` is the affine map
that sends ``src``'s rectangle onto ``dst``'s rectangle (per-axis scale + offset, see
:meth:`Setup.projection`): a target point computed in the acting cell's frame in its own
layer is mapped by it into ``dst``'s layer. Two modules with equal sizes are related by a
pure translation; all the paper's setups (:mod:`sgoce_dist.core.setups`) use equal sizes.

See ``docs/core.md`` for the full semantics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

DEFAULT_BIAS = 0.0
"""Default bias of interneurons (and precursors) and motoneurons."""
DEFAULT_TAU = 1.0
"""Default time constant of interneurons and motoneurons, in the unit of `instructions.TAU`."""

_SNAP = 1e-12


class SetupError(ValueError):
    """An inconsistent developmental setup."""


def _snap(v: float) -> float:
    """Round values within 1e-12 of 0 or +-1 to them (exact mirror frames, see Precursor)."""
    for t in (0.0, 1.0, -1.0):
        if abs(v - t) < _SNAP:
            return t + 0.0
    return v


def frame_basis(phi: float, h: int) -> tuple[tuple[float, float], tuple[float, float]]:
    """Unit vectors ``(e1, e2)`` of a local frame: local angle ``a`` maps to the global
    direction ``cos(a) e1 + sin(a) e2 = (cos, sin)(phi + h a)``.

    ``e1 = (cos phi, sin phi)``, ``e2 = h (-sin phi, cos phi)``; components within 1e-12
    of 0 or +-1 are snapped, so frames at multiples of pi/2 are exact and mirrored frames
    give bit-exactly mirrored positions.
    """
    c, s = _snap(math.cos(phi)), _snap(math.sin(phi))
    return (c, s), (_snap(-h * s) + 0.0, _snap(h * c) + 0.0)


def _pt(p: tuple[float, float], what: str) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in p)
    except (TypeError, ValueError):
        raise SetupError(f"{what}: position must be a pair of numbers, got {p!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise SetupError(f"{what}: position {p!r} is not finite")
    return (x, y)


@dataclass(frozen=True)
class Module:
    """One module's substrate: a rectangle ``(xmin, ymin, xmax, ymax)`` of its own layer."""

    id: int
    name: str
    bounds: tuple[float, float, float, float]

    def __post_init__(self) -> None:
        try:
            b = tuple(float(v) for v in self.bounds)
        except (TypeError, ValueError):
            raise SetupError(f"module {self.name!r}: bounds must be 4 numbers") from None
        if len(b) != 4 or not all(math.isfinite(v) for v in b) or not (b[0] < b[2]
                                                                       and b[1] < b[3]):
            raise SetupError(f"module {self.name!r}: bounds {self.bounds!r} must be finite "
                             "(xmin, ymin, xmax, ymax) with xmin < xmax and ymin < ymax")
        object.__setattr__(self, "bounds", b)

    def contains(self, p: tuple[float, float]) -> bool:
        """Whether point ``p`` lies in the (closed) rectangle."""
        x0, y0, x1, y1 = self.bounds
        return x0 <= p[0] <= x1 and y0 <= p[1] <= y1


@dataclass(frozen=True)
class SensorCell:
    """A sensory cell (network input) named after its sensor."""

    name: str
    module: int
    pos: tuple[float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "pos", _pt(self.pos, f"sensor {self.name!r}"))


@dataclass(frozen=True)
class Motoneuron:
    """A motoneuron named after the actuator it drives."""

    name: str
    module: int
    pos: tuple[float, float]
    bias: float = DEFAULT_BIAS
    tau: float = DEFAULT_TAU

    def __post_init__(self) -> None:
        object.__setattr__(self, "pos", _pt(self.pos, f"motoneuron {self.name!r}"))
        if not math.isfinite(self.bias) or not (math.isfinite(self.tau) and self.tau > 0):
            raise SetupError(f"motoneuron {self.name!r}: bias must be finite and tau > 0")


@dataclass(frozen=True)
class Precursor:
    """A precursor cell: local frame (origin ``pos``, orientation ``phi`` in radians,
    handedness ``h``), the subprogram it starts reading, and optional initial bias/tau
    (``None``: the development config's defaults)."""

    name: str
    module: int
    pos: tuple[float, float]
    phi: float
    h: int
    program: int
    bias: float | None = None
    tau: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "pos", _pt(self.pos, f"precursor {self.name!r}"))
        if self.h not in (1, -1):
            raise SetupError(f"precursor {self.name!r}: handedness h must be +1 or -1, "
                             f"got {self.h!r}")
        if not math.isfinite(self.phi):
            raise SetupError(f"precursor {self.name!r}: phi must be finite")
        if not isinstance(self.program, int) or self.program < 0:
            raise SetupError(f"precursor {self.name!r}: program must be an int >= 0")
        if self.bias is not None and not math.isfinite(self.bias):
            raise SetupError(f"precursor {self.name!r}: bias must be finite")
        if self.tau is not None and not (math.isfinite(self.tau) and self.tau > 0):
            raise SetupError(f"precursor {self.name!r}: tau must be > 0")

    def basis(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """``(e1, e2)`` of the local frame (see :func:`frame_basis`)."""
        return frame_basis(self.phi, self.h)

    def to_global(self, u: float, v: float) -> tuple[float, float]:
        """Global coordinates of the point ``u e1 + v e2`` of the local frame."""
        (a, b), (c, d) = self.basis()
        return (self.pos[0] + u * a + v * c, self.pos[1] + u * b + v * d)


@dataclass(frozen=True)
class Setup:
    """A developmental setup (see module docstring). Validated on construction."""

    name: str
    modules: tuple[Module, ...]
    sensors: tuple[SensorCell, ...] = ()
    motors: tuple[Motoneuron, ...] = ()
    precursors: tuple[Precursor, ...] = ()
    inter: tuple[tuple[int, int], ...] | None = None
    description: str = ""

    def __post_init__(self) -> None:
        for f in ("modules", "sensors", "motors", "precursors"):
            object.__setattr__(self, f, tuple(getattr(self, f)))
        if not self.modules:
            raise SetupError(f"setup {self.name!r}: needs at least one module")
        for i, m in enumerate(self.modules):
            if m.id != i:
                raise SetupError(f"setup {self.name!r}: module {m.name!r} has id {m.id}, "
                                 f"expected {i} (modules are numbered 0..n-1 in order)")
        if not self.precursors:
            raise SetupError(f"setup {self.name!r}: needs at least one precursor cell")
        names: set[str] = set()
        for kind, cells in (("sensor", self.sensors), ("motoneuron", self.motors),
                            ("precursor", self.precursors)):
            for c in cells:
                if not isinstance(c.module, int) or not 0 <= c.module < len(self.modules):
                    raise SetupError(f"setup {self.name!r}: {kind} {c.name!r} is in unknown "
                                     f"module {c.module!r}")
                if not self.modules[c.module].contains(c.pos):
                    raise SetupError(f"setup {self.name!r}: {kind} {c.name!r} at {c.pos} lies "
                                     f"outside module {self.modules[c.module].name!r} bounds "
                                     f"{self.modules[c.module].bounds}")
                if kind != "precursor" or c.name:
                    if c.name in names:
                        raise SetupError(f"setup {self.name!r}: duplicate cell name {c.name!r}")
                    names.add(c.name)
        inter = self.inter
        if inter is None:
            inter = tuple((m, 0) for m in range(1, len(self.modules)))
        pairs = []
        for p in inter:
            try:
                s, d = (int(v) for v in p)
            except (TypeError, ValueError):
                raise SetupError(f"setup {self.name!r}: inter-module pair {p!r} must be "
                                 "(src, dst)") from None
            if not (0 <= s < len(self.modules) and 0 <= d < len(self.modules)) or s == d:
                raise SetupError(f"setup {self.name!r}: inter-module pair {p!r} must name two "
                                 f"different modules among 0..{len(self.modules) - 1}")
            if (s, d) in pairs:
                raise SetupError(f"setup {self.name!r}: duplicate inter-module pair {p!r}")
            pairs.append((s, d))
        object.__setattr__(self, "inter", tuple(sorted(pairs)))

    def allows(self, src: int, dst: int) -> bool:
        """Whether a cell of module ``src`` may GROW2/DRAW2 into module ``dst``."""
        return (src, dst) in (self.inter or ())

    def projection(self, src: int, dst: int) -> tuple[np.ndarray, np.ndarray]:
        """``(scale, offset)`` of the affine map ``q = p * scale + offset`` that sends
        module ``src``'s rectangle onto module ``dst``'s rectangle."""
        a, b = self.modules[src].bounds, self.modules[dst].bounds
        scale = np.array([(b[2] - b[0]) / (a[2] - a[0]), (b[3] - b[1]) / (a[3] - a[1])])
        offset = np.array([b[0] - a[0] * scale[0], b[1] - a[1] * scale[1]])
        return scale, offset

    def check_genome(self, n_subprograms: int) -> None:
        """Raise SetupError if a precursor starts at a subprogram the genome lacks."""
        for p in self.precursors:
            if p.program >= n_subprograms:
                raise SetupError(f"setup {self.name!r}: precursor {p.name!r} starts at "
                                 f"subprogram {p.program}, genome has {n_subprograms}")


@dataclass(frozen=True)
class DevConfig:
    """Development guard rails and defaults (all documented in docs/core.md).

    Attributes:
        max_steps: development stops after this many steps (outcome ``"max_steps"``).
        max_cells: most developing cells + interneurons alive at once (precursors count;
            sensory cells and motoneurons do not); births beyond it are dropped and
            development stops (outcome ``"max_cells"``).
        bias: default bias of precursors (hence of their descendants).
        tau: default time constant of precursors.
        prune: return the pruned network (interneurons with no path to a motoneuron
            removed); sizes before and after pruning are reported either way.
        max_actions_per_step: bound on the instructions one cell may execute in one step
            (SIMULT/JP expansion); exceeding it (e.g. a JP cycle) ends that cell's
            program and stops development with outcome ``"max_steps"``.
    """

    max_steps: int = 64
    max_cells: int = 1024
    bias: float = DEFAULT_BIAS
    tau: float = DEFAULT_TAU
    prune: bool = True
    max_actions_per_step: int = 4096

    def __post_init__(self) -> None:
        if self.max_steps < 1 or self.max_cells < 1 or self.max_actions_per_step < 1:
            raise SetupError("DevConfig: max_steps, max_cells, max_actions_per_step must be "
                             ">= 1")
        if not math.isfinite(self.bias) or not (math.isfinite(self.tau) and self.tau > 0):
            raise SetupError("DevConfig: bias must be finite and tau > 0")


__all__ = ["DEFAULT_BIAS", "DEFAULT_TAU", "DevConfig", "Module", "Motoneuron", "Precursor",
           "SensorCell", "Setup", "SetupError", "frame_basis"]
