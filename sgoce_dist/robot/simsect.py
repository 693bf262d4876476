"""``sim-sect``: a MuJoCo model of a SECT-like 12-servo hexapod, as a robot driver.

The body: a 0.30 x 0.20 x 0.05 m torso of 1.2 kg; six legs, each an L of a 0.07 m coxa
and a 0.09 m tibia ending in a foot sphere, moved by two position servos: ``H.<leg>``
turns the leg about the vertical axis (horizontal swing, +-0.45 rad = normalised +-1),
``V.<leg>`` about the body's long axis (vertical swing: normalised -1 = foot pressed
down, +1 = raised 0.5 rad). Each servo is a position actuator whose set point moves
towards the commanded pulse at the commanded speed (the controller's ``S``), through
``backlash`` (a dead zone of that many normalised units on direction changes). Sensors:
two infra-red range finders on the front corners (20 degrees outwards, 0.6 m range,
read as ``1 - d / range``), two tactile antennae (touch > 0.05 N), servo positions read
back (the set point, as an SSC-32 ``QP`` reads it), with Gaussian ``sensor_noise``.

:class:`SectWorld` lists what differs between the training model and "the robot":
``latency_s`` (commands take effect that much later), ``sensor_noise``, ``backlash``,
``friction`` and ``mass_scale``. :data:`ROBOT` is the perturbed world the robot
endpoint uses by default; :data:`TRAINING` the clean one evolution sees.

:class:`SimSectDriver` runs in ``realtime`` (a physics thread follows the wall clock, so
the body keeps moving while a stalled controller sends nothing: the endpoint's watchdog
matters) or ``lockstep`` (one control period of physics per command: deterministic, as
fast as the CPU goes; evolution and tests).
"""

from __future__ import annotations

import functools
import math
import threading
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from ..sim.environment import Circle, Environment, add_environment
from .calibration import LEGS, SERVOS, Calibration
from .driver import Driver, Observation

H_RANGE = 0.45   # rad at normalised +-1
V_DOWN, V_UP = -0.12, 0.5  # rad at normalised -1 / +1 (negative presses the foot down)
HIP_X = {"1": 0.12, "2": 0.0, "3": -0.12}
IR_RANGE = 0.6
TIMESTEP = 0.002
STABLE_HEIGHT = 0.06


@dataclass(frozen=True)
class SectWorld:
    """Physics and sensing constants of one world (training or "the robot")."""

    latency_s: float = 0.0
    sensor_noise: float = 0.0   # std of the noise on IR and servo read-back (normalised)
    backlash: float = 0.0       # dead zone, normalised position units
    friction: float = 1.0
    mass_scale: float = 1.0
    kp: float = 8.0             # servo stiffness, N m / rad
    obstacles: tuple[tuple[float, float, float], ...] = ()  # (x, y, radius) cylinders


TRAINING = SectWorld()
ROBOT = SectWorld(latency_s=0.02, sensor_noise=0.02, backlash=0.03, friction=0.7,
                  mass_scale=1.15)


@functools.lru_cache(maxsize=8)
def build_model(world: SectWorld) -> mujoco.MjModel:
    """The compiled model of ``world`` (cached: MjModels are read-only once compiled)."""
    spec = mujoco.MjSpec()
    spec.modelname = "sect"
    spec.compiler.degree = False
    spec.option.timestep = TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    env = Environment(obstacles=tuple(Circle(x, y, r) for x, y, r in world.obstacles))
    add_environment(spec, env, world.friction)
    G, fr = mujoco.mjtGeom, [world.friction, 0.005, 0.0001]
    torso = spec.worldbody.add_body(name="torso", pos=[0, 0, 0.12])
    torso.add_freejoint(name="root")
    torso.add_geom(name="torsogeom", type=G.mjGEOM_BOX, size=[0.15, 0.10, 0.025],
                   mass=1.2 * world.mass_scale, friction=fr, rgba=[0.3, 0.4, 0.6, 1])
    for k, side in enumerate(("left", "right")):
        s = 1 if k == 0 else -1
        yaw = s * math.radians(20)
        # rangefinders look along the site's +z: turn it forward (y-rot) then outwards
        torso.add_site(name=f"ir.{side}", pos=[0.15, s * 0.08, 0], size=[0.005, 0, 0],
                       quat=_quat_mul(_quat_z(yaw), _quat_y(math.pi / 2)))
        ant = torso.add_body(name=f"antenna.{side}", pos=[0.15, s * 0.04, 0.01])
        tip = [0.10 * math.cos(yaw), 0.10 * math.sin(yaw), 0]
        ant.add_geom(name=f"antennageom.{side}", type=G.mjGEOM_CAPSULE, size=[0.004, 0, 0],
                     fromto=[0, 0, 0, *tip], mass=0.005, rgba=[0.9, 0.9, 0.1, 1])
        ant.add_site(name=f"touchsite.{side}", type=G.mjGEOM_CAPSULE, size=[0.008, 0, 0],
                     fromto=[0, 0, 0, *tip])
    for leg in LEGS:
        s = 1 if leg[0] == "L" else -1
        hip = torso.add_body(name=f"hip.{leg}", pos=[HIP_X[leg[1]], s * 0.10, 0])
        hip.add_joint(name=f"H.{leg}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, -s],
                      range=[-H_RANGE, H_RANGE], damping=0.05, armature=0.002)
        hip.add_geom(type=G.mjGEOM_SPHERE, size=[0.015, 0, 0], mass=0.03, contype=0,
                     conaffinity=0)  # the H servo's horn
        v = hip.add_body(name=f"leg.{leg}")
        v.add_joint(name=f"V.{leg}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[s, 0, 0],
                    range=[V_DOWN, V_UP], damping=0.05, armature=0.002)
        v.add_geom(type=G.mjGEOM_CAPSULE, size=[0.01, 0, 0], fromto=[0, 0, 0, 0, s * .07, 0],
                   mass=0.05, contype=0, conaffinity=0)
        v.add_geom(type=G.mjGEOM_CAPSULE, size=[0.008, 0, 0],
                   fromto=[0, s * .07, 0, 0, s * .07, -0.09], mass=0.04, contype=0,
                   conaffinity=0)
        v.add_geom(name=f"foot.{leg}", type=G.mjGEOM_SPHERE, size=[0.012, 0, 0],
                   pos=[0, s * .07, -0.09], mass=0.01, friction=fr)
        spec.add_exclude(bodyname1="torso", bodyname2=f"leg.{leg}")
    for name in SERVOS:
        lo, hi = (-H_RANGE, H_RANGE) if name[0] == "H" else (V_DOWN, V_UP)
        spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          gaintype=mujoco.mjtGain.mjGAIN_FIXED, gainprm=[world.kp] + [0] * 9,
                          biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                          biasprm=[0, -world.kp, -0.1] + [0] * 7, ctrlrange=[lo, hi], ctrllimited=1,
                          forcerange=[-1.5, 1.5], forcelimited=1)
    S, O = mujoco.mjtSensor, mujoco.mjtObj
    for side in ("left", "right"):
        spec.add_sensor(name=f"ir.{side}", type=S.mjSENS_RANGEFINDER, objtype=O.mjOBJ_SITE,
                        objname=f"ir.{side}",
                        intprm=[1 << int(mujoco.mjtRayDataField.mjRAYDATA_DIST), 0, 0])
    for side in ("left", "right"):
        spec.add_sensor(name=f"touch.{side}", type=S.mjSENS_TOUCH, objtype=O.mjOBJ_SITE,
                        objname=f"touchsite.{side}")
    return spec.compile()


def _quat_z(a: float) -> list[float]:
    return [math.cos(a / 2), 0, 0, math.sin(a / 2)]


def _quat_y(a: float) -> list[float]:
    return [math.cos(a / 2), 0, math.sin(a / 2), 0]


def _quat_mul(p: list[float], q: list[float]) -> list[float]:
    w1, x1, y1, z1 = p
    w2, x2, y2, z2 = q
    return [w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2]


def to_angle(position: np.ndarray) -> np.ndarray:
    """Normalised positions (SERVOS order) -> joint angles."""
    p = np.clip(position, -1.0, 1.0)
    out = np.empty(len(SERVOS))
    out[0::2] = p[0::2] * H_RANGE
    out[1::2] = V_DOWN + (p[1::2] + 1.0) / 2.0 * (V_UP - V_DOWN)
    return out


class SimSectDriver(Driver):
    """The SECT-like model behind the driver interface (see the module docstring)."""

    can_reset = True

    def __init__(self, calibration: Calibration | None = None, world: SectWorld = ROBOT,
                 realtime: bool = True, period_s: float = 0.01, seed: int = 0):
        self.calibration = calibration or Calibration()
        self.world, self.realtime, self.period_s = world, realtime, float(period_s)
        self.model = build_model(world)
        self.data = mujoco.MjData(self.model)
        self.nsub = max(1, int(round(self.period_s / TIMESTEP)))
        a = self.calibration.arrays()
        self._span = a["span"]
        self._safe = np.asarray(a["safe"], float)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.rng = np.random.default_rng(seed)
        self.reset(seed)

    # -- physics -------------------------------------------------------------------------
    def _settle(self) -> None:
        for _ in range(int(0.5 / TIMESTEP)):
            self._physics_step()

    def reset(self, seed: int | None = None) -> None:
        with self._lock:
            if seed is not None:
                self.rng = np.random.default_rng(seed)
            mujoco.mj_resetData(self.model, self.data)
            self.setpoint = self._safe.copy()
            self.output = self._safe.copy()
            self.target = self._safe.copy()
            self.speed = np.full(len(SERVOS), np.inf)
            self.pending: list[tuple[float, np.ndarray, np.ndarray]] = []
            self._settle()
            self._t0_sim = self.data.time
            self._t0_wall = time.monotonic()

    def _physics_step(self) -> None:
        d, w = self.data, self.world
        while self.pending and self.pending[0][0] <= d.time:
            _, self.target, self.speed = self.pending.pop(0)
        step = self.speed * TIMESTEP
        self.setpoint = self.setpoint + np.clip(self.target - self.setpoint, -step, step)
        if w.backlash:
            half = w.backlash / 2
            self.output = np.clip(self.output, self.setpoint - half, self.setpoint + half)
        else:
            self.output = self.setpoint
        d.ctrl[:] = to_angle(self.output)
        mujoco.mj_step(self.model, d)

    def _follow_wall_clock(self) -> None:
        """One physics step at a time, the lock released between steps (a reading waits
        for one step at most), sleeping while the simulation is ahead of the clock."""
        while not self._stop.is_set():
            with self._lock:
                ahead = self.data.time - (self._t0_sim + (time.monotonic() - self._t0_wall))
                if ahead < 0:
                    self._physics_step()
            if ahead >= 0:
                time.sleep(min(TIMESTEP, ahead + TIMESTEP / 2))

    def open(self) -> None:
        if self.realtime and self._thread is None:
            self._t0_wall = time.monotonic()
            self._thread = threading.Thread(target=self._follow_wall_clock,
                                            name="sim-sect-physics", daemon=True)
            self._thread.start()

    # -- the driver interface -----------------------------------------------------------
    def read(self) -> Observation:
        with self._lock:
            d, w = self.data, self.world
            pos = self.setpoint.copy()
            ir = np.array(d.sensor("ir.left").data[0]), np.array(d.sensor("ir.right").data[0])
            touch = float(d.sensor("touch.left").data[0]), float(d.sensor("touch.right").data[0])
            if w.sensor_noise:
                pos = pos + self.rng.normal(0, w.sensor_noise, pos.size)
            sensors = {}
            for side, r in zip(("left", "right"), ir, strict=True):
                v = 0.0 if r < 0 or r > IR_RANGE else 1.0 - float(r) / IR_RANGE
                if w.sensor_noise:
                    v += float(self.rng.normal(0, w.sensor_noise))
                sensors[f"ir.{side}"] = min(1.0, max(0.0, v))
            for side, f in zip(("left", "right"), touch, strict=True):
                sensors[f"touch.{side}"] = 1.0 if f > 0.05 else 0.0
        return Observation(time.time(), pos, sensors)

    def command(self, pulses: np.ndarray, speeds: np.ndarray) -> None:
        target = self.calibration.to_position(pulses)
        speed = np.asarray(speeds, float) / self._span  # normalised units per second
        with self._lock:
            self.pending.append((self.data.time + self.world.latency_s, target, speed))
            if not self.realtime:
                for _ in range(self.nsub):
                    self._physics_step()

    def safe_pose(self) -> None:
        speed = self.calibration.arrays()["max_speed"] / self._span
        with self._lock:
            self.pending = [(self.data.time, self._safe.copy(), speed)]

    def ground_truth(self) -> tuple[float, float, float]:
        with self._lock:
            q = self.data.qpos
            w, z = q[3], q[6]
            return float(q[0]), float(q[1]), 2.0 * math.atan2(z, w)

    def torso_height(self) -> float:
        with self._lock:
            return float(self.data.qpos[2])

    def stable(self) -> bool:
        """The torso stands clear of the ground (its centre above 0.06 m; lying, 0.025)."""
        return self.torso_height() > STABLE_HEIGHT

    def close(self) -> None:
        self.safe_pose()
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
            self._thread = None


def lockstep(world: SectWorld = TRAINING, **kw: object) -> SimSectDriver:
    """A deterministic driver (one control period of physics per command)."""
    return SimSectDriver(world=world, realtime=False, **kw)


__all__ = ["ROBOT", "TRAINING", "SectWorld", "SimSectDriver", "build_model", "lockstep",
           "to_angle"]
