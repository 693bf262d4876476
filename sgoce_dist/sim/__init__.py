"""sim: the SWAN hexapod in MuJoCo, environments, closed-loop evaluation and fitness.

Imports only ``sgoce_dist.core``. See docs/sim.md.
"""

from sgoce_dist.sim.environment import (
    Circle,
    Environment,
    OdourSource,
    Polygon,
    RoughTerrain,
    box,
    polygon,
    triangle,
    walls,
)
from sgoce_dist.sim.evaluate import (
    MOTORS,
    SimConfig,
    evaluate,
    evaluate_arenas,
    evaluate_batch,
    evaluate_multi,
)
from sgoce_dist.sim.fitness import FitnessSpec
from sgoce_dist.sim.model import LEGS, BodyConfig
from sgoce_dist.sim.schedule import InputSchedule
from sgoce_dist.sim.sensing import CHANNELS
from sgoce_dist.sim.trace import SimResult, Trace

__all__ = [
    "CHANNELS", "LEGS", "MOTORS", "BodyConfig", "Circle", "Environment", "FitnessSpec",
    "InputSchedule", "OdourSource", "Polygon", "RoughTerrain", "SimConfig", "SimResult",
    "Trace", "box", "evaluate", "evaluate_arenas", "evaluate_batch", "evaluate_multi",
    "polygon", "triangle", "walls",
]
