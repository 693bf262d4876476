"""The SWAN hexapod built programmatically with ``mujoco.MjSpec``.

Frame: x forward, y left, z up. Legs are named ``L1 L2 L3 R1 R2 R3`` (1 = front,
2 = middle, 3 = hind). Each leg has three joints:

* ``swing.<leg>``: hinge about the body's lateral axis; ``theta > 0`` = foot forward.
* ``lateral.<leg>``: passive hinge about the body's long axis with a return spring.
* ``foot.<leg>``: slide along the leg axis; ``h > 0`` = foot raised (its own spring is
  the DOWN muscle).

Muscles are pull-only springs of fixed stiffness and variable resting length, built as
one-sided affine actuators (``force = gain*u + b0 + b1*q`` clamped by ``forcerange``):
``PS.<leg>`` pulls theta backward, ``RS.<leg>`` pulls it forward, ``UP.<leg>`` lifts
the foot. See docs/sim.md for every constant.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from sgoce_dist.sim.environment import Environment, add_environment

LEGS: tuple[str, ...] = ("L1", "L2", "L3", "R1", "R2", "R3")
MUSCLES: tuple[str, ...] = ("PS", "RS", "UP")
ANTENNAE: tuple[str, ...] = ("left", "right")
BIG_FORCE = 1e6  # effectively unbounded side of a one-sided force range


@dataclass(frozen=True)
class BodyConfig:
    """Physical constants of the SWAN animat (SI units).

    Attributes:
        torso_size: full (x, y, z) extent of the torso box, m.
        torso_mass: torso mass, kg (high, so symmetric leaps are unstable, paper §5.1).
        leg_x: hip x positions of front/middle/hind legs, m.
        leg_length: hip-to-foot-centre length with the foot slide at 0, m.
        hip_z: height of the hips above the torso centre, m (> 0: the torso hangs low
            between the legs, so a torso without support drops onto the ground while
            fully raised feet stay clear of it).
        leg_mass: mass of one leg segment, kg.
        foot_mass: mass of one foot, kg.
        foot_radius: radius of the foot sphere, m.
        swing_range: swing hinge limit, rad (theta in [-swing_range, swing_range]).
        swing_damping: viscous damping of the swing hinge, N m s/rad.
        muscle_k: stiffness of the PS and RS muscles, N m/rad.
        lateral_range: limit of the passive lateral hinge, rad.
        lateral_k: return-spring stiffness of the lateral hinge, N m/rad.
        lateral_damping: damping of the lateral hinge, N m s/rad.
        foot_travel: foot slide travel, m (h in [0, foot_travel]).
        down_k: stiffness of the DOWN muscle (the slide's own spring), N/m.
        down_ref: resting position of the DOWN spring, m (< 0: preloaded downward).
        up_k: stiffness of the UP muscle, N/m.
        up_reach: UP resting length at u = 1 above h = 0, m.
        foot_damping: damping of the foot slide, N s/m.
        friction: sliding friction of feet and ground.
        antenna_length: antenna length, m.
        antenna_angle: antenna angle from the body axis, rad (left +, right -).
        start_height: initial torso centre height above the ground, m.
        timestep: physics timestep, s (the defaults here are the ``fast`` profile of
            :mod:`sgoce_dist.sim.profiles`; ``reference`` is 2 ms).
        armature: joint armature added for numerical stability, kg m^2.
        contact_timeconst: solref time constant of foot / torso contacts, s (stiff
            contacts keep feet from sinking; MuJoCo raises it to 2 timesteps unless
            ``refsafe`` is off, and below 1 timestep the contacts are unstable).
        limit_timeconst: solref time constant of joint limits, s.
        refsafe: keep MuJoCo's floor of two timesteps on solref time constants. Off (the
            ``fast`` profile), a time constant of one timestep acts as given, so 5 ms
            steps keep the 5 ms contacts of the 2 ms reference; it must then be at least
            one timestep (checked).
        warmstart: start the constraint solver from the previous step's accelerations
            (MuJoCo's default; the reference profile). Off (the ``fast`` profile), it
            starts from the unconstrained ones: the solver converges to the same
            tolerance (results differ by ~1e-11) and a step is ~5-10 % cheaper here.
    """

    torso_size: tuple[float, float, float] = (0.50, 0.16, 0.05)
    torso_mass: float = 1.0
    leg_x: tuple[float, float, float] = (0.18, 0.0, -0.18)
    leg_length: float = 0.10
    hip_z: float = 0.0
    leg_mass: float = 0.02
    foot_mass: float = 0.01
    foot_radius: float = 0.012
    swing_range: float = 0.7
    swing_damping: float = 0.05
    muscle_k: float = 8.0
    lateral_range: float = 0.35
    lateral_k: float = 3.0
    lateral_damping: float = 0.05
    foot_travel: float = 0.04
    down_k: float = 400.0
    down_ref: float = -0.02
    up_k: float = 800.0
    up_reach: float = 0.06
    foot_damping: float = 2.0
    friction: float = 1.2
    antenna_length: float = 0.12
    antenna_angle: float = 0.45
    start_height: float = 0.115
    timestep: float = 0.005
    armature: float = 0.001
    contact_timeconst: float = 0.005
    limit_timeconst: float = 0.005
    refsafe: bool = False
    warmstart: bool = False

    def __post_init__(self) -> None:
        if self.timestep <= 0:
            raise ValueError(f"BodyConfig.timestep must be > 0, got {self.timestep!r}")
        floor = self.timestep if not self.refsafe else 0.0
        for name in ("contact_timeconst", "limit_timeconst"):
            if getattr(self, name) < floor:
                raise ValueError(f"BodyConfig.{name} = {getattr(self, name)!r} is below the "
                                 f"timestep {self.timestep!r}: unstable with refsafe off")

    def leg_hip(self, leg: str) -> tuple[float, float]:
        """(x, y) of a leg's hip on the torso side."""
        side = 1.0 if leg[0] == "L" else -1.0
        return self.leg_x[int(leg[1]) - 1], side * self.torso_size[1] / 2


def antenna_tips(body: BodyConfig) -> np.ndarray:
    """(2, 3) antenna tip positions in the torso frame (left, right)."""
    hx = body.torso_size[0] / 2
    a, length = body.antenna_angle, body.antenna_length
    return np.array([[hx + length * np.cos(a), s * length * np.sin(a), 0.0] for s in (1, -1)])


def _add_leg(spec: mujoco.MjSpec, torso: mujoco._specs.MjsBody, leg: str,
             body: BodyConfig) -> None:
    x, y = body.leg_hip(leg)
    hip = torso.add_body(name=f"leg.{leg}", pos=[x, y, body.hip_z])
    hip.add_joint(name=f"lateral.{leg}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[1, 0, 0],
                  range=[-body.lateral_range, body.lateral_range], limited=True,
                  stiffness=body.lateral_k, damping=body.lateral_damping,
                  armature=body.armature, solref_limit=[body.limit_timeconst, 1.0])
    hip.add_joint(name=f"swing.{leg}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, -1, 0],
                  range=[-body.swing_range, body.swing_range], limited=True,
                  damping=body.swing_damping, armature=body.armature,
                  solref_limit=[body.limit_timeconst, 1.0])
    hip.add_geom(name=f"leggeom.{leg}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.006, 0, 0],
                 fromto=[0, 0, 0, 0, 0, -body.leg_length + body.foot_radius],
                 mass=body.leg_mass, contype=0, conaffinity=0, rgba=[0.3, 0.3, 0.8, 1])
    foot = hip.add_body(name=f"foot.{leg}", pos=[0, 0, -body.leg_length])
    foot.add_joint(name=f"foot.{leg}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1],
                   range=[0.0, body.foot_travel], limited=True, stiffness=body.down_k,
                   springref=body.down_ref, damping=body.foot_damping, armature=body.armature,
                   solref_limit=[body.limit_timeconst, 1.0])
    foot.add_geom(name=f"footgeom.{leg}", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                  size=[body.foot_radius, 0, 0], mass=body.foot_mass,
                  friction=[body.friction, 0.005, 0.0001], rgba=[0.1, 0.1, 0.1, 1],
                  solref=[body.contact_timeconst, 1.0])
    foot.add_site(name=f"footsite.{leg}", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                  size=[body.foot_radius * 1.6, 0, 0])

    r, k = 2 * body.swing_range, body.muscle_k
    lo, hi = -body.swing_range, body.swing_range
    # PS: force = k (hi - u r - theta) <= 0 (pulls backward); RS: k (lo + u r - theta) >= 0.
    for name, gain, b0, frange in (("PS", -k * r, k * hi, [-BIG_FORCE, 0.0]),
                                   ("RS", k * r, k * lo, [0.0, BIG_FORCE])):
        spec.add_actuator(name=f"{name}.{leg}", target=f"swing.{leg}",
                          trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          gaintype=mujoco.mjtGain.mjGAIN_FIXED,
                          biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                          gainprm=[gain] + [0] * 9, biasprm=[b0, -k] + [0] * 8,
                          ctrllimited=True, ctrlrange=[0, 1], forcelimited=True,
                          forcerange=frange)
    # UP: force = up_k (u up_reach - h) >= 0 (pulls the foot up only).
    spec.add_actuator(name=f"UP.{leg}", target=f"foot.{leg}", trntype=mujoco.mjtTrn.mjTRN_JOINT,
                      gaintype=mujoco.mjtGain.mjGAIN_FIXED, biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                      gainprm=[body.up_k * body.up_reach] + [0] * 9,
                      biasprm=[0, -body.up_k] + [0] * 8, ctrllimited=True, ctrlrange=[0, 1],
                      forcelimited=True, forcerange=[0.0, BIG_FORCE])


def _sensor(spec: mujoco.MjSpec, name: str, typ: mujoco.mjtSensor, objtype: mujoco.mjtObj,
            objname: str) -> None:
    spec.add_sensor(name=name, type=typ, objtype=objtype, objname=objname)


def build_spec(env: Environment, body: BodyConfig | None = None) -> mujoco.MjSpec:
    """The MjSpec of the animat standing in ``env`` (not compiled)."""
    body = body or BodyConfig()
    spec = mujoco.MjSpec()
    spec.modelname = "swan"
    spec.compiler.degree = False
    spec.option.timestep = body.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    if not body.refsafe:
        spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_REFSAFE)
    if not body.warmstart:
        spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_WARMSTART)
    add_environment(spec, env, body.friction)
    sx, sy, sz = body.torso_size
    torso = spec.worldbody.add_body(name="torso", pos=[0, 0, body.start_height])
    torso.add_freejoint(name="root")
    torso.add_geom(name="torsogeom", type=mujoco.mjtGeom.mjGEOM_BOX,
                   size=[sx / 2, sy / 2, sz / 2], mass=body.torso_mass,
                   friction=[body.friction, 0.005, 0.0001], rgba=[0.8, 0.5, 0.2, 1],
                   solref=[body.contact_timeconst, 1.0])
    torso.add_site(name="torsosite", type=mujoco.mjtGeom.mjGEOM_BOX,
                   size=[sx / 2 + 0.004, sy / 2 + 0.004, sz / 2 + 0.004])
    tips = antenna_tips(body)
    for side, tip in zip(ANTENNAE, tips, strict=True):
        torso.add_geom(name=f"antenna.{side}", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                       size=[0.002, 0, 0], fromto=[sx / 2, 0, 0, *tip], mass=0.0,
                       contype=0, conaffinity=0, rgba=[0.9, 0.9, 0.1, 1])
        torso.add_site(name=f"tip.{side}", pos=list(tip), size=[0.005, 0, 0])
    for leg in LEGS:
        _add_leg(spec, torso, leg, body)
        # Feet collide with the ground and obstacles, never with the torso they hang from.
        spec.add_exclude(bodyname1="torso", bodyname2=f"foot.{leg}")
    S, O = mujoco.mjtSensor, mujoco.mjtObj
    for leg in LEGS:
        _sensor(spec, f"theta.{leg}", S.mjSENS_JOINTPOS, O.mjOBJ_JOINT, f"swing.{leg}")
    for leg in LEGS:
        _sensor(spec, f"h.{leg}", S.mjSENS_JOINTPOS, O.mjOBJ_JOINT, f"foot.{leg}")
    for leg in LEGS:
        _sensor(spec, f"touch.{leg}", S.mjSENS_TOUCH, O.mjOBJ_SITE, f"footsite.{leg}")
    _sensor(spec, "touch.torso", S.mjSENS_TOUCH, O.mjOBJ_SITE, "torsosite")
    for leg in LEGS:
        _sensor(spec, f"footpos.{leg}", S.mjSENS_FRAMEPOS, O.mjOBJ_GEOM, f"footgeom.{leg}")
    for side in ANTENNAE:
        _sensor(spec, f"tippos.{side}", S.mjSENS_FRAMEPOS, O.mjOBJ_SITE, f"tip.{side}")
    _sensor(spec, "com", S.mjSENS_SUBTREECOM, O.mjOBJ_BODY, "torso")
    _sensor(spec, "comvel", S.mjSENS_SUBTREELINVEL, O.mjOBJ_BODY, "torso")
    _sensor(spec, "torsopos", S.mjSENS_FRAMEPOS, O.mjOBJ_BODY, "torso")
    _sensor(spec, "torsoxaxis", S.mjSENS_FRAMEXAXIS, O.mjOBJ_BODY, "torso")
    return spec


def build_model(env: Environment, body: BodyConfig | None = None) -> mujoco.MjModel:
    """Compile the animat in ``env``."""
    return build_spec(env, body).compile()


@dataclass(frozen=True)
class SensorLayout:
    """Slices of ``MjData.sensordata`` (all contiguous, in build_spec order)."""

    theta: slice
    h: slice
    touch: slice
    torso_touch: int
    footpos: slice
    tippos: slice
    com: slice
    comvel: slice
    torsopos: slice
    torsoxaxis: slice

    @classmethod
    def of(cls, model: mujoco.MjModel) -> SensorLayout:
        """Read the layout from a compiled model."""
        def adr(name: str) -> int:
            return int(model.sensor_adr[model.sensor(name).id])

        def span(first: str, n: int) -> slice:
            return slice(adr(first), adr(first) + n)

        return cls(theta=span("theta.L1", 6), h=span("h.L1", 6), touch=span("touch.L1", 6),
                   torso_touch=adr("touch.torso"), footpos=span("footpos.L1", 18),
                   tippos=span("tippos.left", 6), com=span("com", 3), comvel=span("comvel", 3),
                   torsopos=span("torsopos", 3), torsoxaxis=span("torsoxaxis", 3))
