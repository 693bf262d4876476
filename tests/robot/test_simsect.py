"""sim-sect: the SECT-like body walks a hand-written tripod, senses obstacles, is
deterministic in lockstep, and the robot world differs from the training one."""

from __future__ import annotations

import numpy as np

from sgoce_dist.robot.calibration import LEGS
from sgoce_dist.robot.mapping import MotorMap, swan_foot
from sgoce_dist.robot.position import GroundTruth
from sgoce_dist.robot.safety import EStop, Limiter
from sgoce_dist.robot.simsect import ROBOT, TRAINING, SectWorld, lockstep
from sgoce_dist.robot.trial import Guard, InlineNet, TrialConfig, run_trial

from .helpers import champion_wire, robot_experiment


def hand_tripod(driver, cycles=1000, period=100):
    """Tripod A (L1, R2, L3) swings while B stands, half a period apart; a raised leg
    swings forward (H rises), a standing one pushes back."""
    cal = driver.calibration
    for t in range(cycles):
        ph = 2 * np.pi * t / period
        pos = np.zeros(12)
        for i, leg in enumerate(LEGS):
            s = 1 if leg in ("L1", "R2", "L3") else -1
            pos[2 * i] = 0.8 * s * np.cos(ph)
            pos[2 * i + 1] = 0.6 if s * np.sin(ph) < 0 else -1.0
        driver.command(cal.to_pulse(pos), cal.to_speed(np.ones(12)))
    return driver.ground_truth()


def test_hand_tripod_walks_forward_and_lockstep_is_deterministic():
    a = hand_tripod(lockstep(TRAINING))
    b = hand_tripod(lockstep(TRAINING))
    assert a == b
    assert a[0] > 0.4 and abs(a[1]) < 0.1  # forward, roughly straight
    r = hand_tripod(lockstep(ROBOT, seed=3))
    assert r[0] > 0.3 and r != a  # the robot world walks, differently


def test_legs_lift_and_the_torso_stands():
    d = lockstep(TRAINING)
    assert d.stable() and 0.08 < d.torso_height() < 0.13
    cal = d.calibration
    pos = np.full(12, -1.0)
    pos[1] = 1.0  # raise L1
    for _ in range(50):
        d.command(cal.to_pulse(pos), cal.to_speed(np.ones(12)))
    assert d.data.geom("foot.L1").xpos[2] > 0.025 > d.data.geom("foot.L2").xpos[2]


def test_infra_red_and_antennae_see_an_obstacle():
    free = lockstep(TRAINING).read().sensors
    assert free["ir.left"] == 0.0 and free["ir.right"] == 0.0
    # a wide cylinder ahead: both rays (20 degrees outwards from the front corners) hit it
    wall = lockstep(SectWorld(obstacles=((0.45, 0.0, 0.25),))).read().sensors
    assert 0.0 < wall["ir.left"] < 1.0 and 0.0 < wall["ir.right"] < 1.0
    # a post ahead on the left: seen by the left ray only
    left = lockstep(SectWorld(obstacles=((0.5, 0.21, 0.05),))).read().sensors
    assert left["ir.left"] > 0.0 and left["ir.right"] == 0.0
    # a post at the left antenna's tip: touched on the left only
    touching = lockstep(SectWorld(obstacles=((0.25, 0.075, 0.02),))).read().sensors
    assert touching["touch.left"] == 1.0 and touching["touch.right"] == 0.0


def test_swan_mapping_by_hand():
    from sgoce_dist.core.network import NetworkSpec

    names = tuple(f"{m}.{g}" for g in LEGS for m in ("PS", "RS", "UP"))
    spec = NetworkSpec(tau=np.ones(18), bias=np.zeros(18), pre=np.zeros(0, np.int32),
                       post=np.zeros(0, np.int32), weight=np.zeros(0),
                       input_names=("angle.L1", "ir.left"), motor_names=names,
                       motor_index=np.arange(18))
    mm = MotorMap(spec, dt=0.1, leg_tau=0.2)
    m = np.full(18, 0.5)
    m[0], m[1], m[2] = 0.2, 0.9, 0.6  # PS.L1, RS.L1, UP.L1
    pos, spd = mm.targets(m)
    # L1 starts at x = 0.5: behind RS's target b = 0.9 and behind PS's a = 1 - 0.2 = 0.8
    # (PS only pulls a leg in front of a), so only RS pulls: x += h (b - x), h = 0.5:
    # x = 0.5 + 0.5 * 0.4 = 0.7 -> H = 2 x - 1 = 0.4
    assert np.isclose(pos[0], 0.4)
    a, b = swan_foot()
    assert np.isclose(pos[1], 2 * (a * 0.6 + b) - 1) and spd[0] == 1.0
    # a leg at rest between its targets does not move: PS = RS = 0.5 -> a = b = 0.5 = x
    assert np.isclose(pos[2], 0.0)
    from sgoce_dist.robot.driver import Observation
    obs = Observation(0.0, np.array([0.5] + [0.0] * 11), {"ir.left": 0.3})
    assert list(mm.inputs(obs)) == [0.75, 0.3]


def test_the_champion_runs_on_sim_sect():
    d = lockstep(TRAINING)
    cfg = TrialConfig(noise=0.1)
    g = Guard(Limiter(d.calibration, cfg.period_s), EStop())
    r = run_trial(d, InlineNet(), robot_experiment(), champion_wire(), 1001, cfg,
                  GroundTruth(d), g, realtime=False)
    assert not r["failed"] and r["fitness"] > 0.2 and r["gait"] == "tripod", r
    d2 = lockstep(TRAINING)
    r2 = run_trial(d2, InlineNet(), robot_experiment(), champion_wire(), 1001, cfg,
                   GroundTruth(d2), Guard(Limiter(d2.calibration, cfg.period_s), EStop()),
                   realtime=False)
    assert r2["fitness"] == r["fitness"]  # lockstep: bit for bit
