import mujoco
import numpy as np
import pytest

from sgoce_dist.sim.environment import Environment
from sgoce_dist.sim.evaluate import MOTORS, compiled
from sgoce_dist.sim.model import LEGS, BodyConfig


@pytest.fixture(scope="module")
def model():
    return compiled(Environment(), BodyConfig())[0]


def test_structure(model):
    names = {model.joint(i).name for i in range(model.njnt)}
    for leg in LEGS:
        assert {f"swing.{leg}", f"lateral.{leg}", f"foot.{leg}"} <= names
        assert model.jnt_type[model.joint(f"foot.{leg}").id] == mujoco.mjtJoint.mjJNT_SLIDE
        assert model.jnt_stiffness[model.joint(f"lateral.{leg}").id] > 0  # return spring
        assert model.jnt_stiffness[model.joint(f"foot.{leg}").id] > 0     # DOWN muscle
        np.testing.assert_allclose(model.jnt_range[model.joint(f"swing.{leg}").id], [-0.7, 0.7])
    assert model.nu == 18
    assert {model.actuator(i).name for i in range(model.nu)} == set(MOTORS)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert model.opt.timestep == pytest.approx(0.005)  # the fast profile
    body = BodyConfig()
    total = body.torso_mass + 6 * (body.leg_mass + body.foot_mass)
    assert model.body_subtreemass[model.body("torso").id] == pytest.approx(total)
    assert model.body_mass[model.body("torso").id] == pytest.approx(body.torso_mass)
    for side in ("left", "right"):  # antennae sense but never collide
        g = model.geom(f"antenna.{side}").id
        assert model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0


def test_muscles_only_pull(model):
    """PS never pushes theta forward, RS never backward, UP never pushes the foot down."""
    d = mujoco.MjData(model)
    rng = np.random.Generator(np.random.PCG64(0))
    sign = {"PS": -1, "RS": 1, "UP": 1}
    for _ in range(50):
        d.qpos[7:] = rng.uniform(-0.7, 0.7, model.nq - 7)
        d.ctrl[:] = rng.uniform(0, 1, model.nu)
        mujoco.mj_forward(model, d)
        for i in range(model.nu):
            kind = model.actuator(i).name.split(".")[0]
            assert sign[kind] * d.actuator_force[i] >= 0.0
    # a fully activated PS at the forward limit pulls back with k * range
    d.qpos[7:] = 0
    leg_q = model.jnt_qposadr[model.joint("swing.L1").id]
    d.qpos[leg_q] = 0.7
    d.ctrl[:] = 0
    d.ctrl[model.actuator("PS.L1").id] = 1.0
    mujoco.mj_forward(model, d)
    assert d.actuator_force[model.actuator("PS.L1").id] == pytest.approx(-8.0 * 1.4)


def _all_feet_raised(body: BodyConfig, seconds: float = 1.5) -> tuple[float, np.ndarray, float]:
    """Stand, then saturate every UP muscle: (torso touch, foot touches, torso bottom z)."""
    model = compiled(Environment(), body)[0]
    d = mujoco.MjData(model)
    for i in range(model.nu):
        d.ctrl[i] = 1.0 if model.actuator(i).name.startswith("UP.") else 0.0
    mujoco.mj_step(model, d, nstep=round(seconds / model.opt.timestep))
    touch = d.sensor("touch.torso").data[0]
    feet = np.array([d.sensor(f"touch.{leg}").data[0] for leg in LEGS])
    bottom = d.xpos[model.body("torso").id][2] - body.torso_size[2] / 2
    return float(touch), feet, float(bottom)


def _slung() -> BodyConfig:
    from sgoce_dist.sim.profiles import BODY_MODELS
    return BodyConfig(**BODY_MODELS["slung"])


def test_upright_body_stands_on_raised_feet():
    """The upright body: foot travel < torso clearance, so six raised feet still carry it."""
    touch, feet, bottom = _all_feet_raised(BodyConfig())
    assert touch == 0.0 and np.all(feet > 0) and bottom > 0.03


def test_slung_body_drops_onto_the_ground_and_raised_feet_bear_no_weight():
    """The slung body: with every foot raised the torso lies on the ground carrying the
    whole weight, and no raised foot touches it."""
    body = _slung()
    touch, feet, bottom = _all_feet_raised(body)
    weight = 9.81 * (body.torso_mass + 6 * (body.leg_mass + body.foot_mass))
    assert np.all(feet == 0.0)
    assert touch == pytest.approx(weight, rel=0.05)
    assert bottom == pytest.approx(0.0, abs=0.003)


def test_slung_body_stands_clear_of_the_ground_with_feet_down():
    body = _slung()
    model = compiled(Environment(), body)[0]
    d = mujoco.MjData(model)
    mujoco.mj_step(model, d, nstep=300)
    bottom = d.xpos[model.body("torso").id][2] - body.torso_size[2] / 2
    clearance = body.leg_length + body.foot_radius - body.hip_z - body.torso_size[2] / 2
    assert d.sensor("touch.torso").data[0] == 0.0
    assert bottom == pytest.approx(clearance, abs=0.004)  # feet sink a little under load
    assert clearance < 0.04 - 0.005  # below the height of a fully raised foot
