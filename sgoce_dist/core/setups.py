"""The paper's developmental setups (Figures 1, 12, 16, 19, 22) as builders.

Each builder returns ``(setup, template)``: the :class:`~sgoce_dist.core.substrate.Setup`
and a :class:`~sgoce_dist.core.templates.GenomeTemplate` (re-exported here) that holds
the fixed subprograms (``JP``, default ``DRAW`` and ``WAIT`` programs, frozen modules of
earlier stages) and says which subprogram evolves under which grammar.
``template.genome(tree)`` makes the full genome.

Coordinates (substrate units; see docs/core.md for a drawing). ``x`` is lateral
(left < 0), ``y`` along the body axis (front > 0); the body's mirror is ``x -> -x``.

* Module 0, locomotion (paper's Module 1): rectangle ``[-4, 4] x [-4.5, 4.5]``. Leg
  precursors at ``x = -1`` (left legs) / ``+1`` (right legs), ``y = 1.5, 0, -1.5``
  (front, middle, hind). Every local frame has ``phi = pi/2`` (local angle 0 points to
  the front); left legs ``h = +1``, right legs ``h = -1``, so a positive local angle turns
  *outwards* on both sides and the two sides are exact mirror images. In local
  coordinates ``(u, v)`` (``u`` to the front, ``v`` outwards): ``PS`` at ``(0.5, 1)``,
  ``RS`` at ``(-0.5, 1)``, ``UP`` at ``(0, 1.5)``, the angle sensor at ``(0, -0.5)``.
* Further modules (paper's Modules 2, 3) have the same size, centred at ``y = 10`` and
  ``y = 20``: their projection into module 0 is a translation by ``-10`` / ``-20`` in ``y``.
  Their precursors use the same kind of frames (``phi = pi/2``, left ``h = +1``).

The scale matches the instruction ranges of :mod:`sgoce_dist.core.instructions`:
three DIVIDEs of ``r <= 1`` keep a leg's cells within 3 units of its precursor, and links
of ``r <= 2`` reach the leg's motoneurons and sensor (about 1.1 away) and the neighbouring
legs' cells (precursors 1.5 to 2 apart).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

from .grammar import GRAM1, GRAM2, GRAM3, GRAM3_DRAW, GRAMP, GRAMT, Grammar
from .instructions import ANGLE, LINK_R, WEIGHT, ParamSpec
from .substrate import Module, Motoneuron, Precursor, SensorCell, Setup
from .templates import GenomeTemplate
from .tree import Genome, Tree, parse_tree

LEGS = ("L1", "L2", "L3", "R1", "R2", "R3")
"""Legs in setup order: front, middle, hind on the left, then on the right."""
MUSCLES = ("PS", "RS", "UP")
"""Tunable muscles per leg, in setup order (motoneuron ``<muscle>.<leg>``)."""

MODULE_SIZE = (8.0, 9.0)
"""Width and height of every module's rectangle."""
MODULE_SPACING = 10.0
"""Distance along y between the centres of consecutive modules."""
LEG_X = 1.0
LEG_Y = {"1": 1.5, "2": 0.0, "3": -1.5}
MOTOR_LOCAL = {"PS": (0.5, 1.0), "RS": (-0.5, 1.0), "UP": (0.0, 1.5)}
SENSOR_LOCAL = (0.0, -0.5)
MOTOR_BIAS = {"PS": 0.0, "RS": 0.0, "UP": -2.0}
"""Default motoneuron biases: with UP at sigma(-2) = 0.12 an undeveloped network stands on
its six feet (UP at sigma(0) = 0.5 would hold every foot 2 cm up: the torso sinks and the
animat starts "fallen"); PS and RS at 0.5 hold the legs at mid-swing."""
PHI = math.pi / 2

DEFAULT_COMMAND_BIAS = -4.0
"""Default bias of the speed-control precursors (off while the command is False)."""
DEFAULT_DRAW_WEIGHT = 8.0
"""Weight of the default DRAW connections from a control unit / sensor to a precursor."""


# -- geometry helpers ---------------------------------------------------------------------
def module_bounds(index: int) -> tuple[float, float, float, float]:
    """Rectangle of module ``index`` (equal sizes, centres at y = index * MODULE_SPACING)."""
    w, h = MODULE_SIZE
    cy = index * MODULE_SPACING
    return (-w / 2, cy - h / 2, w / 2, cy + h / 2)


def aim(precursor: Precursor, point: tuple[float, float]) -> tuple[float, float]:
    """``(a, r)`` in ``precursor``'s local frame so that the target point is ``point``."""
    (e1x, e1y), (e2x, e2y) = precursor.basis()
    dx, dy = point[0] - precursor.pos[0], point[1] - precursor.pos[1]
    u, v = dx * e1x + dy * e1y, dx * e2x + dy * e2y
    return math.atan2(v, u), math.hypot(u, v)


def _side(name: str) -> int:
    """+1 for left (x < 0, h = +1), -1 for right."""
    return 1 if name.startswith("L") or name == "left" else -1


def _jp(k: int) -> Tree:
    return parse_tree(f"JP(k={k})")


def _draw_then(precursor: Precursor, point: tuple[float, float], weight: float, waits: int,
               k: int) -> Tree:
    a, r = aim(precursor, point)
    text = f"DRAW(a={a!r},r={r!r},w={float(weight)!r})"
    tail = f"JP(k={k})"
    for _ in range(waits):
        tail = f"WAIT[{tail}]"
    return parse_tree(f"{text}[{tail}]")


def _waits_then(waits: int, k: int) -> Tree:
    text = f"JP(k={k})"
    for _ in range(waits):
        text = f"WAIT[{text}]"
    return parse_tree(text)


def _locomotion_cells(muscles: Sequence[str] = MUSCLES,
                      local: Mapping[str, tuple[float, float]] = MOTOR_LOCAL,
                      bias: Mapping[str, float] = MOTOR_BIAS):
    """Module 0's sensors, motoneurons and leg precursors (Figure 1; other motoneurons
    per leg with ``muscles``, their local positions and biases); precursor ``j`` starts
    with subprogram ``j``."""
    sensors, motors, precs = [], [], []
    for j, leg in enumerate(LEGS):
        s = _side(leg)
        p = Precursor(f"precursor.{leg}", 0, (-s * LEG_X, LEG_Y[leg[1]]), PHI, s, j)
        precs.append(p)
        sensors.append(SensorCell(f"angle.{leg}", 0, p.to_global(*SENSOR_LOCAL)))
        for m in muscles:
            motors.append(Motoneuron(f"{m}.{leg}", 0, p.to_global(*local[m]), bias=bias[m]))
    return sensors, motors, precs


def _module(index: int, name: str) -> Module:
    return Module(index, name, module_bounds(index))


# -- the setups ---------------------------------------------------------------------------
def locomotion_setup(grammar: Grammar = GRAM1) -> tuple[Setup, GenomeTemplate]:
    """Figure 1: six leg precursors; subprograms 0-5 are ``JP(k=6)``, 6 evolves (GRAM1)."""
    sensors, motors, precs = _locomotion_cells()
    setup = Setup("locomotion", (_module(0, "locomotion"),), tuple(sensors), tuple(motors),
                  tuple(precs), description="Figure 1: straight locomotion (GRAM1)")
    fixed = tuple([_jp(6)] * 6) + (None,)
    names = tuple(f"precursor {leg}: JP 6" for leg in LEGS) + ("locomotion (evolved)",)
    return setup, GenomeTemplate(fixed, ((6, grammar),), (), names)


def speed_control_setup(locomotion: Tree | None = None, *, waits: int = 2,
                        bias: float = DEFAULT_COMMAND_BIAS,
                        draw_weight: float = DEFAULT_DRAW_WEIGHT
                        ) -> tuple[Setup, GenomeTemplate]:
    """Figure 12: control unit ``command.0`` and precursors 6-11 in module 1 (one per leg,
    at the leg precursors' positions + 10 in y, same frames, initial bias ``bias``);
    subprograms 0-5 ``JP(k=12)``, 6-11 ``DRAW(to command.0)[WAIT[WAIT[JP(k=13)]]]``,
    12 the frozen locomotion tree, 13 evolves under GRAMT (GROW2 into module 0)."""
    sensors, motors, precs = _locomotion_cells()
    dy = MODULE_SPACING
    unit = SensorCell("command.0", 1, (0.0, dy))
    precs2 = [Precursor(f"precursor.speed.{leg}", 1, (p.pos[0], p.pos[1] + dy), p.phi, p.h,
                        6 + j, bias=bias) for j, (leg, p) in enumerate(zip(LEGS, precs,
                                                                             strict=True))]
    setup = Setup("speed_control", (_module(0, "locomotion"), _module(1, "speed")),
                  (*sensors, unit), tuple(motors), (*precs, *precs2),
                  description="Figure 12: boolean speed command (GRAMT, GROW2)")
    fixed = ([_jp(12)] * 6 + [_draw_then(p, unit.pos, draw_weight, waits, 13) for p in precs2]
             + [locomotion, None])
    names = (tuple(f"precursor {leg}: JP 12" for leg in LEGS)
             + tuple(f"speed precursor {leg}: DRAW command.0; WAIT x{waits}; JP 13"
                     for leg in LEGS) + ("locomotion (frozen)", "speed command (evolved)"))
    return setup, GenomeTemplate(tuple(fixed), ((13, GRAMT),), (12,), names)


def switch_setup(locomotion: Tree | None = None, *, waits: int = 2
                 ) -> tuple[Setup, GenomeTemplate]:
    """Figure 16: control units ``command.0`` = S1 at (0, 11), ``command.1`` = S2 at (0, 9)
    and two precursors 6, 7 in module 1 at (-1, 10) / (1, 10); subprograms 0-5
    ``JP(k=8)``, 6-7 ``WAIT[WAIT[JP(k=9)]]``, 8 frozen locomotion, 9 evolves (GRAMP)."""
    sensors, motors, precs = _locomotion_cells()
    dy = MODULE_SPACING
    units = (SensorCell("command.0", 1, (0.0, dy + 1.0)),
             SensorCell("command.1", 1, (0.0, dy - 1.0)))
    precs2 = [Precursor(f"precursor.switch.{side}", 1, (-s * LEG_X, dy), PHI, s, 6 + j)
              for j, (side, s) in enumerate((("left", 1), ("right", -1)))]
    setup = Setup("switch", (_module(0, "locomotion"), _module(1, "switch")),
                  (*sensors, *units), tuple(motors), (*precs, *precs2),
                  description="Figure 16: transient stimuli S1/S2 (GRAMP, DRAW2)")
    fixed = [_jp(8)] * 6 + [_waits_then(waits, 9)] * 2 + [locomotion, None]
    names = (tuple(f"precursor {leg}: JP 8" for leg in LEGS)
             + (f"switch precursor left: WAIT x{waits}; JP 9",
                f"switch precursor right: WAIT x{waits}; JP 9",
                "locomotion (frozen)", "switch (evolved)"))
    return setup, GenomeTemplate(tuple(fixed), ((9, GRAMP),), (8,), names)


def _sensor_module(index: int, kind: str, k_next: int, draw_weight: float, waits: int,
                   first_program: int, mirrored: bool = True, k_right: int | None = None):
    """Two mirrored precursors at (-+1, cy) with sensors ``<kind>.left/right`` at (-+2, cy)
    (local (0, 1), outwards) and their ``DRAW(sensor)[WAIT..[JP k_next]]`` subprograms.
    ``mirrored=False``: the right precursor has the left one's handedness (the sensors
    stay where they are), so one subprogram grows a translated copy on the right, not a
    mirror image. ``k_right``: the right precursor jumps there instead of ``k_next``."""
    cy = index * MODULE_SPACING
    precs, sensors, progs = [], [], []
    for j, (side, s) in enumerate((("left", 1), ("right", -1))):
        p = Precursor(f"precursor.{kind}.{side}", index, (-s * LEG_X, cy), PHI, s,
                      first_program + j)
        sen = SensorCell(f"{kind}.{side}", index, p.to_global(0.0, 1.0))
        if not mirrored:
            p = dataclasses.replace(p, h=1)
        precs.append(p)
        sensors.append(sen)
        k = k_right if side == "right" and k_right is not None else k_next
        progs.append(_draw_then(p, sen.pos, draw_weight, waits, k))
    return precs, sensors, progs


def goal_seeking_setup(locomotion: Tree | None = None, *, waits: int = 1,
                       draw_weight: float = DEFAULT_DRAW_WEIGHT
                       ) -> tuple[Setup, GenomeTemplate]:
    """Figure 19: odour sensors ``odour.left/right`` and precursors 6, 7 in module 1;
    subprograms 0-5 ``JP(k=8)``, 6-7 ``DRAW(to the odour sensor)[WAIT[JP(k=9)]]``,
    8 frozen locomotion, 9 evolves under GRAM2."""
    sensors, motors, precs = _locomotion_cells()
    p2, s2, progs = _sensor_module(1, "odour", 9, draw_weight, waits, 6)
    setup = Setup("goal_seeking", (_module(0, "locomotion"), _module(1, "goal")),
                  (*sensors, *s2), tuple(motors), (*precs, *p2),
                  description="Figure 19: goal seeking (GRAM2)")
    fixed = [_jp(8)] * 6 + progs + [locomotion, None]
    names = (tuple(f"precursor {leg}: JP 8" for leg in LEGS)
             + (f"goal precursor left: DRAW odour.left; WAIT x{waits}; JP 9",
                f"goal precursor right: DRAW odour.right; WAIT x{waits}; JP 9",
                "locomotion (frozen)", "goal seeking (evolved)"))
    return setup, GenomeTemplate(tuple(fixed), ((9, GRAM2),), (8,), names)


def obstacle_avoidance_setup(locomotion: Tree | None = None, goal_seeking: Tree | None = None,
                             *, waits: tuple[int, int] = (1, 3),
                             draw_weight: float = DEFAULT_DRAW_WEIGHT, mirrored: bool = True,
                             separate: bool = False, into_goal: bool = False,
                             reach: float = LINK_R.hi, recurrent: bool = False
                             ) -> tuple[Setup, GenomeTemplate]:
    """Figure 22: module 1 (goal seeking: ``odour.left/right``, precursors 6, 7) and
    module 2 (obstacle avoidance: ``antenna.left/right``, precursors 8, 9); GROW2/DRAW2
    allowed from modules 1 and 2 into module 0 only (Module 3 -> Module 2 forbidden);
    subprograms 0-5 ``JP(k=10)``, 6-7 ``DRAW[WAIT[JP(k=11)]]``,
    8-9 ``DRAW[WAIT[WAIT[WAIT[JP(k=12)]]]]``, 10 frozen locomotion, 11 frozen goal
    seeking, 12 evolves under GRAM3. ``mirrored=False`` gives precursor 9 precursor 8's
    handedness: a mirrored pair answers both antennae touching at once (a flat face
    square ahead) symmetrically, with no turn. ``separate=True``: precursor 9 jumps to a
    subprogram 13 of its own, evolved under GRAM3 beside 12, so each side of the module
    grows its own network. ``into_goal=True`` also lets module 3's GROW2/DRAW2 reach the
    goal-seeking module (the nearest cell of the two wins), which the paper forbids.
    ``reach``: the longest ``GROW2`` of the avoidance module (GRAM3's ``r`` range, 2 by
    default: module 3's precursors then reach no leg motoneuron of the other side).
    ``recurrent=True``: module 3 evolves under ``GRAM3_DRAW``, whose links may also be
    DRAWs from cells of its own module (a self-connection, the other side's neuron, an
    antenna's sensory cell), which GRAM3 leaves out."""
    sensors, motors, precs = _locomotion_cells()
    p2, s2, progs2 = _sensor_module(1, "odour", 11, draw_weight, waits[0], 6)
    right = 13 if separate else 12          # the right avoidance precursor's subprogram
    p3, s3, progs3 = _sensor_module(2, "antenna", 12, draw_weight, waits[1], 8, mirrored,
                                    right)
    setup = Setup("obstacle_avoidance", (_module(0, "locomotion"), _module(1, "goal"),
                                         _module(2, "avoidance")),
                  (*sensors, *s2, *s3), tuple(motors), (*precs, *p2, *p3),
                  inter=((1, 0), (2, 0), (2, 1)) if into_goal else ((1, 0), (2, 0)),
                  description="Figure 22: obstacle avoidance (GRAM3); 2 -> 1 "
                  + ("allowed" if into_goal else "forbidden"))
    fixed = [_jp(10)] * 6 + progs2 + progs3 + [locomotion, goal_seeking, None]
    names = (tuple(f"precursor {leg}: JP 10" for leg in LEGS)
             + tuple(f"goal precursor {s}: DRAW odour.{s}; WAIT x{waits[0]}; JP 11"
                     for s in ("left", "right"))
             + tuple(f"avoidance precursor {s}: DRAW antenna.{s}; WAIT x{waits[1]}; "
                     f"JP {k}" for s, k in (("left", 12), ("right", right)))
             + ("locomotion (frozen)", "goal seeking (frozen)"))
    if separate:
        fixed.append(None)
        names += ("obstacle avoidance, left (evolved)", "obstacle avoidance, right (evolved)")
    else:
        names += ("obstacle avoidance (evolved)",)
    gram3 = GRAM3_DRAW if recurrent else GRAM3
    if reach != LINK_R.hi:
        gram3 = dataclasses.replace(
            gram3, name=gram3.name.replace("GRAM3", f"GRAM3(r<={reach:g})"),
            params={"GROW2": (ANGLE, ParamSpec("r", 0.0, float(reach)), WEIGHT)})
    evolved = tuple((k, gram3) for k in sorted({12, right}))
    return setup, GenomeTemplate(tuple(fixed), evolved, (10, 11), names)


SECT_MOTORS = ("HP", "VP", "HS", "VS")
"""A SECT leg's motoneurons: end positions of the horizontal and vertical swings, and the
speeds of those swings (paper section 5.6; ``robot/mapping.py``)."""
SECT_MOTOR_LOCAL = {"HP": (0.5, 1.0), "HS": (-0.5, 1.0), "VP": (0.0, 1.5), "VS": (0.0, 0.5)}
SECT_MOTOR_BIAS = {"HP": 0.0, "VP": -3.0, "HS": 0.0, "VS": 0.0}
"""HP at sigma(0) = 0.5 holds a leg at mid-swing; VP at sigma(-3) = 0.05 keeps its foot
down (it leaves flat ground above about 0.08); speeds at half the servos' maximum."""
SECT_SENSORS = {"ir.left": (-2.5, 4.0), "ir.right": (2.5, 4.0), "touch.left": (-1.0, 4.0),
                "touch.right": (1.0, 4.0)}
"""The robot's infra-red range finders and tactile antennae, at the front of module 0."""


def sect_setup(grammar: Grammar = GRAM1) -> tuple[Setup, GenomeTemplate]:
    """Figure 1's substrate for the SECT robot: the six leg precursors, per leg the
    motoneurons ``HP HS VP VS`` and the angle sensor (the horizontal servo read back), and
    the robot's IR and tactile sensors; subprograms 0-5 ``JP(k=6)``, 6 evolves (GRAM1)."""
    sensors, motors, precs = _locomotion_cells(SECT_MOTORS, SECT_MOTOR_LOCAL, SECT_MOTOR_BIAS)
    sensors += [SensorCell(n, 0, pos) for n, pos in SECT_SENSORS.items()]
    setup = Setup("sect", (_module(0, "locomotion"),), tuple(sensors), tuple(motors),
                  tuple(precs), description="SECT robot: locomotion with its servos and "
                  "sensors (GRAM1)")
    fixed = tuple([_jp(6)] * 6) + (None,)
    names = tuple(f"precursor {leg}: JP 6" for leg in LEGS) + ("locomotion (evolved)",)
    return setup, GenomeTemplate(fixed, ((6, grammar),), (), names)


SETUPS = {"locomotion": locomotion_setup, "sect": sect_setup, "speed_control": speed_control_setup,
          "switch": switch_setup, "goal_seeking": goal_seeking_setup,
          "obstacle_avoidance": obstacle_avoidance_setup}
"""Builders by name (the frozen trees are keyword arguments of the later stages)."""


def make_genome(template: GenomeTemplate, evolved: Tree | Sequence[Tree] | Mapping[int, Tree],
                frozen: Mapping[int, Tree] | None = None) -> Genome:
    """The full genome of ``template`` from its evolved tree(s) (see GenomeTemplate.genome)."""
    return template.genome(evolved, frozen)


__all__ = ["LEGS", "MUSCLES", "SECT_MOTORS", "SETUPS", "GenomeTemplate", "aim",
           "goal_seeking_setup", "locomotion_setup", "make_genome", "module_bounds",
           "obstacle_avoidance_setup", "sect_setup", "speed_control_setup", "switch_setup"]
