"""How a network drives a SECT-like robot: motoneurons -> servo targets, sensors -> inputs.

Servo positions are normalised (``-1`` = fully back / fully down, ``+1`` = fully forward /
fully up; ``robot/calibration.py`` turns them into pulses), speeds are fractions of each
servo's ``max_speed``. Two kinds of network are accepted:

* **SECT networks** (motoneurons ``HP``, ``VP``, ``HS``, ``VS`` per leg: the end
  positions of the horizontal and vertical swings and their speeds, paper section 5.6):
  ``position = 2 HP - 1``, ``speed = HS`` (and the same for ``V``). Missing motoneurons
  hold their servo at the safe pose at the slowest speed.
* **SWAN networks** (``PS``, ``RS``, ``UP`` per leg: the simulated insect's muscles, so
  the locomotion champions run unchanged): each leg's horizontal position follows the
  leg model of ``core/legloop.py``, the angle its two pull-only swing muscles would set
  (``x`` in ``[0, 1]``, ``position = 2 x - 1``), and its vertical position follows the
  foot height its UP muscle would hold against the DOWN spring (the equilibrium
  ``h = (k_up u r_up + k_down d_ref) / (k_up + k_down)`` of the slung SWAN body,
  ``sim/model.py``, as a fraction ``f`` of the foot travel: ``V = 2 f - 1``); speeds are
  ``swan_speed``.

Inputs: ``angle.<leg>`` reads the leg's horizontal servo position back (``(p + 1) / 2``),
``ir.*``/``touch.*`` read the sensors of the calibration (``[0, 1]``); any other input
(a command unit) reads 0.
"""

from __future__ import annotations

import numpy as np

from ..core.legloop import LegLoop
from ..core.network import NetworkSpec
from ..sim.model import BodyConfig
from ..sim.profiles import BODY_MODELS
from .calibration import LEGS, SERVOS
from .driver import Observation

SECT_MOTORS = ("HP", "VP", "HS", "VS")
SWAN_MOTORS = ("PS", "RS", "UP")


def swan_foot(body: BodyConfig | None = None) -> tuple[float, float]:
    """``(a, b)`` with the SWAN foot's equilibrium height fraction ``f = a u + b``."""
    if body is None:
        slung = {k: v for k, v in BODY_MODELS["slung"].items()
                 if k in BodyConfig.__dataclass_fields__}
        body = BodyConfig(**slung)
    k = body.up_k + body.down_k
    return (body.up_k * body.up_reach / k / body.foot_travel,
            body.down_k * body.down_ref / k / body.foot_travel)


class MotorMap:
    """The mapping of one network (see the module docstring); ``reset()`` per trial."""

    def __init__(self, spec: NetworkSpec, *, dt: float = 0.1, leg_tau: float = 0.2,
                 swan_speed: float = 1.0, safe: np.ndarray | None = None):
        self.motor = {n: i for i, n in enumerate(spec.motor_names)}
        self.input_names = tuple(spec.input_names)
        names = set(self.motor)
        sect = {f"{m}.{g}" for m in SECT_MOTORS for g in LEGS} & names
        swan = {f"{m}.{g}" for m in SWAN_MOTORS for g in LEGS} & names
        if sect and swan:
            raise ValueError("network has both SECT (HP/VP/HS/VS) and SWAN (PS/RS/UP) "
                             "motoneurons")
        self.kind = "swan" if swan else "sect"
        self.safe = np.zeros(len(SERVOS)) if safe is None else np.asarray(safe, float)
        self.swan_speed = float(swan_speed)
        # every leg with both swing muscles, whether or not it has an angle input
        self.legs = [g for g in LEGS if f"PS.{g}" in names and f"RS.{g}" in names]
        if not leg_tau >= 2.0 * dt:
            raise ValueError(f"leg_tau must be at least twice dt = {dt}, got {leg_tau!r}")
        self.legloop = LegLoop(np.zeros(0, np.int64), tuple(
            (self.motor[f"PS.{g}"], self.motor[f"RS.{g}"]) for g in self.legs),
            float(dt) / float(leg_tau)) if self.kind == "swan" else None
        self.servo = {n: i for i, n in enumerate(SERVOS)}
        self.foot = swan_foot()
        self.reset()

    def reset(self) -> None:
        self.x = self.legloop.start() if self.legloop else []

    def targets(self, motors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(positions, speeds) of the 12 servos from one row of motoneuron outputs."""
        m = np.asarray(motors, float)
        pos, spd = self.safe.copy(), np.zeros(len(SERVOS))
        get = self.motor.get
        if self.kind == "sect":
            for g in LEGS:
                for axis in ("H", "V"):
                    k = self.servo[f"{axis}.{g}"]
                    ip, isp = get(f"{axis}P.{g}"), get(f"{axis}S.{g}")
                    if ip is not None:
                        pos[k] = 2.0 * m[ip] - 1.0
                        spd[k] = m[isp] if isp is not None else self.swan_speed
            return pos, spd
        self.x = self.legloop.advance(self.x, m)
        for g, x in zip(self.legs, self.x, strict=True):
            pos[self.servo[f"H.{g}"]] = 2.0 * x - 1.0
            spd[self.servo[f"H.{g}"]] = self.swan_speed
        for g in LEGS:
            iu = get(f"UP.{g}")
            if iu is not None:
                a, b = self.foot
                pos[self.servo[f"V.{g}"]] = 2.0 * min(1.0, max(0.0, a * m[iu] + b)) - 1.0
                spd[self.servo[f"V.{g}"]] = self.swan_speed
        return pos, spd

    def inputs(self, obs: Observation) -> np.ndarray:
        """The network's input row from one observation."""
        out = np.zeros(len(self.input_names))
        for j, name in enumerate(self.input_names):
            if name.startswith("angle."):
                k = self.servo.get(f"H.{name[6:]}")
                if k is not None:
                    out[j] = min(1.0, max(0.0, (float(obs.positions[k]) + 1.0) / 2.0))
            else:
                v = obs.sensors.get(name, 0.0)
                out[j] = v if np.isfinite(v) else 0.0
        return out
