import math

import msgpack
import numpy as np
import pytest

from sgoce_dist.sim import gait
from sgoce_dist.sim.environment import Circle, Environment, OdourSource, RoughTerrain
from sgoce_dist.sim.evaluate import SimConfig, evaluate, evaluate_batch
from sgoce_dist.sim.fitness import FitnessSpec
from sgoce_dist.sim.model import BodyConfig
from sgoce_dist.sim.profiles import profile_config
from sgoce_dist.sim.reference import sized_network, tripod_cpg
from sgoce_dist.sim.schedule import InputSchedule
from sgoce_dist.sim.trace import Trace
from tests.sim.helpers import constant_net

FLAT = Environment()
NONE = InputSchedule()


@pytest.fixture(scope="module")
def tripod_result():
    return evaluate(tripod_cpg(), FLAT, NONE, 1000, 0)


def test_reference_tripod_walks(tripod_result):
    r = tripod_result
    assert not r.failed, r.reason
    stats = gait.analyse(r.trace, skip=50)
    assert r.terms["x"] >= 1.0          # 10 s; measured 1.30 m
    assert stats.stable_fraction >= 0.9  # measured 0.989
    assert stats.tripod >= 0.7           # measured 0.78
    assert stats.falls == 0
    assert abs(r.trace.com[-1, 1]) < 0.3  # roughly straight


def test_tipping_pattern_is_a_fall():
    """All three left feet raised on command at cycle 100: the animat tips over."""
    motors = {f"UP.{leg}": -6.0 for leg in ("L1", "L2", "L3")}
    links = tuple(("command.0", m, 12.0) for m in motors)
    net = constant_net(motors, inputs=("command.0",), links=links)
    r = evaluate(net, FLAT, InputSchedule(((100, (1.0, 0.0)),)), 300, 0)
    assert not r.failed
    assert r.trace.stable[60:100].all()
    assert not r.trace.stable[150:].any()
    assert gait.falls(r.trace) == 1
    assert r.trace.leg_up[:3, 150:].all() and not r.trace.leg_up[3:, 150:].any()


def test_determinism_alone_and_batched():
    specs = [tripod_cpg(), sized_network(30, 1), sized_network(50, 2)]
    cfg = SimConfig(noise=0.1)
    alone = [evaluate(s, FLAT, NONE, 150, 7 + i, cfg) for i, s in enumerate(specs)]
    again = evaluate(specs[1], FLAT, NONE, 150, 8, cfg)
    batch = evaluate_batch(specs, FLAT, NONE, 150, [7, 8, 9], cfg)
    threaded = evaluate_batch(specs, FLAT, NONE, 150, [7, 8, 9], SimConfig(noise=0.1, threads=2))
    for a, b, c in zip(alone, batch, threaded, strict=True):
        assert a.terms == b.terms == c.terms and a.total == b.total == c.total
        np.testing.assert_array_equal(a.trace.com, b.trace.com)
        np.testing.assert_array_equal(a.trace.com, c.trace.com)
        np.testing.assert_array_equal(a.trace.leg_up, b.trace.leg_up)
    assert again.terms == alone[1].terms
    assert evaluate(specs[1], FLAT, NONE, 150, 99, cfg).terms != alone[1].terms  # seed matters


@pytest.mark.parametrize("profile", ["reference", "fast"])
def test_golden_values(profile):
    """Hard-coded: these change whenever the model, sensors or CTRNN change. The
    reference value was recorded before the closed loop was restructured for speed (one
    check block per 10 cycles, recording derived afterwards)."""
    r = evaluate(tripod_cpg(), FLAT, NONE, 200, 0, profile_config(profile))
    assert r.terms == pytest.approx(GOLDEN[profile], rel=1e-9, abs=1e-12)


GOLDEN = {"reference": {'x': 0.2548756379229555, 'motion': 21.963922262486005},
          "fast": {'x': 0.25572911696427336, 'motion': 22.23236748234457}}  # mujoco 4.0.1


def test_divergence_is_a_failed_result():
    nan_in = constant_net({"PS.L1": 0.0}, ("command.0",), (("command.0", "PS.L1", 1.0),))
    r = evaluate(nan_in, FLAT, InputSchedule.constant(float("nan")), 50, 0)
    assert r.failed and "non-finite motor" in r.reason and r.total == -math.inf
    stiff = SimConfig(body=BodyConfig(muscle_k=1e9, swing_damping=0.0))
    r = evaluate(tripod_cpg(), FLAT, NONE, 100, 0, stiff)
    assert r.failed and r.reason.startswith("diverged"), r.reason
    assert r.trace.cycles < 100


def test_bad_names_raise():
    with pytest.raises(ValueError, match="unknown input 'eye.left'"):
        evaluate(constant_net({"PS.L1": 0.0}, ("eye.left",)), FLAT, NONE, 10, 0)
    with pytest.raises(ValueError, match="unknown motor 'WING.L1'"):
        evaluate(constant_net({"WING.L1": 0.0}), FLAT, NONE, 10, 0)
    with pytest.raises(ValueError, match="unknown fitness"):
        evaluate(tripod_cpg(), FLAT, NONE, 10, 0, fitness="dance")
    with pytest.raises(ValueError, match="odour source"):
        evaluate(tripod_cpg(), FLAT, NONE, 10, 0, fitness="goal")


def test_trace_wire_round_trip(tripod_result):
    wire = msgpack.unpackb(msgpack.packb(tripod_result.to_wire()))
    t = Trace.from_wire(wire["trace"])
    np.testing.assert_array_equal(t.com, tripod_result.trace.com)
    np.testing.assert_array_equal(t.leg_up, tripod_result.trace.leg_up)
    np.testing.assert_array_equal(t.stable, tripod_result.trace.stable)
    assert len(wire["trace"]["leg_up"]) == math.ceil(6 * 1000 / 8)


def test_locomotion_stability_share_pays_distance_only_while_stable(tripod_result):
    """stability = a: total = x (1 - a + a s_bar) + eps motion; the trajectory itself
    does not change, and the tipping pattern (a fall) loses most of its distance."""
    eps = FitnessSpec().epsilon
    for a in (0.5, 1.0):
        r = evaluate(tripod_cpg(), FLAT, NONE, 1000, 0, fitness=FitnessSpec(stability=a))
        assert r.terms["x"] == tripod_result.terms["x"]
        s_bar = r.terms["stable"]
        assert s_bar == pytest.approx(gait.stable_fraction(r.trace))
        assert r.total == pytest.approx(r.terms["x"] * (1 - a + a * s_bar)
                                        + eps * r.terms["motion"])
    assert "stable" not in tripod_result.terms  # a = 0: the paper's fitness, unchanged
    with pytest.raises(ValueError, match="stability"):
        FitnessSpec(stability=1.5)


def test_locomotion_stability_gate_cuts_distance_below_stable_min(tripod_result):
    """stable_min = m, stable_power = k: the distance share is multiplied by
    min(1, s_bar / m) ** k; a walker above the gate keeps it, one below loses it steeply."""
    eps = FitnessSpec().epsilon
    base = evaluate(tripod_cpg(), FLAT, NONE, 1000, 0, fitness=FitnessSpec(stability=1.0))
    s_bar = base.terms["stable"]
    for m, k in ((0.5, 2.0), (1.0, 2.0), (1.0, 4.0)):
        r = evaluate(tripod_cpg(), FLAT, NONE, 1000, 0,
                     fitness=FitnessSpec(stability=1.0, stable_min=m, stable_power=k))
        assert r.terms["x"] == base.terms["x"] and r.terms["stable"] == s_bar
        gate = min(1.0, s_bar / m) ** k
        assert r.terms["gate"] == pytest.approx(gate)
        assert r.total == pytest.approx(r.terms["x"] * s_bar * gate + eps * r.terms["motion"])
    assert s_bar > 0.5  # the reference tripod passes a gate at 0.5 untouched
    # the gate works without the stability share too (a = 0: x * g)
    r = evaluate(tripod_cpg(), FLAT, NONE, 1000, 0, fitness=FitnessSpec(stable_min=1.0))
    assert r.total == pytest.approx(r.terms["x"] * s_bar ** 2 + eps * r.terms["motion"])
    assert "gate" not in base.terms
    for bad in ({"stable_min": 1.5}, {"stable_min": -0.1}, {"stable_power": -1.0}):
        with pytest.raises(ValueError, match="stable_"):
            FitnessSpec(**bad)


def test_locomotion_lift_factor_pays_distance_only_for_lifted_feet(tripod_result):
    """lift_min = u: the distance share is multiplied by the mean over legs of
    min(1, u_p / u), u_p = fraction of cycles foot p is above lift_height; the stepping
    tripod keeps most of it, feet that never clear the height lose all of it."""
    eps = FitnessSpec().epsilon
    up = tripod_result.trace.leg_up.mean(axis=1)  # the trace's 1 cm threshold
    for u in (0.05, 0.5):
        r = evaluate(tripod_cpg(), FLAT, NONE, 1000, 0,
                     fitness=FitnessSpec(stability=1.0, stable_min=0.9, lift_min=u))
        lift = float(np.minimum(1.0, up / u).mean())
        assert r.terms["lift"] == pytest.approx(lift)
        assert r.total == pytest.approx(r.terms["x"] * r.terms["stable"] * r.terms["gate"]
                                        * lift + eps * r.terms["motion"])
    assert up.min() > 0.05  # every foot of the reference tripod steps above 1 cm
    high = evaluate(tripod_cpg(), FLAT, NONE, 1000, 0,
                    fitness=FitnessSpec(lift_min=0.5, lift_height=1.0))  # never that high
    assert high.terms["lift"] == 0.0 and "stable" not in high.terms
    assert high.total == pytest.approx(eps * high.terms["motion"])
    with pytest.raises(ValueError, match="lift_min"):
        FitnessSpec(lift_min=2.0)


def test_locomotion_tripod_factor_pays_distance_for_tripod_phases(tripod_result):
    """tripod = true: the distance share is multiplied by the tripod factor of the
    lifted-feet raster (the trace's, at the same 1 cm height); the reference tripod keeps
    nearly all of it, and without the factor the term is absent."""
    from sgoce_dist.sim import gait

    eps = FitnessSpec().epsilon
    tr = tripod_result.trace
    want = gait.tripod_factor(gait.raster_phases(tr.leg_up, tr.legs, tr.dt), 0.1)
    assert want > 0.9
    r = evaluate(tripod_cpg(), FLAT, NONE, 1000, 0,
                 fitness=FitnessSpec(stability=1.0, tripod=True))
    assert r.terms["tripod"] == pytest.approx(want)
    assert r.total == pytest.approx(r.terms["x"] * r.terms["stable"] * want
                                    + eps * r.terms["motion"])
    assert "tripod" not in tripod_result.terms
    for bad in ({"tripod_tol": 0.0}, {"tripod_tol": 0.3}, {"tripod": "yes"}):
        with pytest.raises(ValueError, match="tripod"):
            FitnessSpec(**bad)


def test_speed_control_rewards_standing():
    sched = InputSchedule.boolean((100, 200))
    stand = evaluate(constant_net({"PS.L1": 0.0}), FLAT, sched, 250, 0, fitness="speed")
    walk = evaluate(tripod_cpg(), FLAT, sched, 250, 0, fitness="speed")
    assert stand.terms["stable_on"] == pytest.approx(1.0, abs=0.02)
    assert stand.total > walk.total
    assert stand.total == pytest.approx(0.01 * stand.terms["stable_on"] - stand.terms["moved_on"])


def test_goal_and_obstacle_fitness():
    goal = Environment(sources=(OdourSource(0.8, 0.0),))
    r = evaluate(tripod_cpg(), goal, NONE, 1000, 0, fitness=FitnessSpec("goal", goal_radius=0.1))
    assert r.reason == "goal" and r.terms["reached"] == 1.0
    assert r.total == pytest.approx(-r.terms["t_end"] * r.terms["d_min"])
    assert r.trace.cycles < 1000
    wall = Environment(sources=(OdourSource(2.0, 0.0),), obstacles=(Circle(0.9, 0.0, 0.2),))
    r = evaluate(tripod_cpg(), wall, NONE, 1000, 0, fitness="obstacle")
    assert r.reason == "collision" and r.terms["collided"] == 1.0


def test_collision_margin_ends_a_collision_sooner():
    """The tripod walks straight into a post: with the torso outline inflated by 5 cm the
    run ends on a collision earlier (the front edge meets the inflated post about 5 cm
    of walking sooner) and scores it as one; 0 is the default."""
    wall = Environment(sources=(OdourSource(2.0, 0.0),), obstacles=(Circle(0.9, 0.0, 0.2),))
    plain = evaluate(tripod_cpg(), wall, NONE, 1000, 0, fitness="obstacle")
    wide = evaluate(tripod_cpg(), wall, NONE, 1000, 0, SimConfig(collision_margin=0.05),
                    fitness="obstacle")
    assert plain.reason == wide.reason == "collision" and wide.terms["collided"] == 1.0
    assert wide.trace.cycles < plain.trace.cycles
    assert SimConfig().collision_margin == 0.0


@pytest.mark.parametrize("bad", [-0.01, 1.0, float("nan"), float("inf"), True, "0.1"])
def test_collision_margin_must_be_a_small_distance(bad):
    with pytest.raises(ValueError, match="collision_margin"):
        SimConfig(collision_margin=bad)


def test_goal_stability_gate_divides_the_cost():
    """stable_min = m: cost / max(0.01, min(1, s_bar / m) ** p); off, the paper's -cost.
    The reference tripod is stable ~99 % of the time: under m = 0.5 the gate is 1, above
    s_bar it is (s_bar / m) ** p < 1."""
    goal = Environment(sources=(OdourSource(0.8, 0.0),))
    paper = evaluate(tripod_cpg(), goal, NONE, 1000, 0, fitness=FitnessSpec("goal"))
    assert "gate" not in paper.terms
    loose = evaluate(tripod_cpg(), goal, NONE, 1000, 0,
                     fitness=FitnessSpec("goal", stable_min=0.5))
    assert loose.terms["gate"] == 1.0 and loose.total == pytest.approx(paper.total)
    s_bar = loose.terms["stable"]
    assert 0.5 < s_bar < 1.0
    strict = evaluate(tripod_cpg(), goal, NONE, 1000, 0,
                      fitness=FitnessSpec("goal", stable_min=1.0, stable_power=3.0))
    assert strict.terms["gate"] == pytest.approx(s_bar ** 3)
    assert strict.total == pytest.approx(-paper.terms["cost"] / s_bar ** 3)
    assert strict.terms["cost"] == paper.terms["cost"]


def test_rough_terrain_runs():
    env = Environment(terrain=RoughTerrain(3, amplitude=0.02))
    r = evaluate(tripod_cpg(), env, NONE, 300, 0)
    assert not r.failed and r.terms["x"] > 0.1


def test_locomotion_distance_cap_pays_at_most_the_cap(tripod_result):
    """distance_cap = c: the share counts min(x, c); the term x stays the true distance."""
    eps = FitnessSpec().epsilon
    spec = {"stability": 1.0, "stable_min": 0.9}
    base = evaluate(tripod_cpg(), FLAT, NONE, 1000, 0, fitness=FitnessSpec(**spec))
    x = base.terms["x"]
    assert x > 0.5  # the reference tripod walks
    for cap, paid in ((0.5, 0.5), (x + 1.0, x)):
        r = evaluate(tripod_cpg(), FLAT, NONE, 1000, 0,
                     fitness=FitnessSpec(**spec, distance_cap=cap))
        assert r.terms["x"] == x
        assert r.total == pytest.approx(paid * r.terms["stable"] * r.terms["gate"]
                                        + eps * r.terms["motion"])
    paper = evaluate(tripod_cpg(), FLAT, NONE, 1000, 0, fitness=FitnessSpec(distance_cap=0.5))
    assert paper.total == pytest.approx(0.5 + eps * paper.terms["motion"])
    with pytest.raises(ValueError, match="distance_cap"):
        FitnessSpec(distance_cap=-1.0)


def test_locomotion_distance_min_pays_distance_quadratically_below_it(tripod_result):
    """distance_min = d: the share is multiplied by clip(x / d, 0, 1), term `pace`."""
    eps = FitnessSpec().epsilon
    spec = {"stability": 1.0, "stable_min": 0.9}
    base = evaluate(tripod_cpg(), FLAT, NONE, 1000, 0, fitness=FitnessSpec(**spec))
    x, share = base.terms["x"], base.total - eps * base.terms["motion"]
    assert x > 0.5 and "pace" not in base.terms
    for d, pace in ((2.0 * x, 0.5), (0.5 * x, 1.0)):
        r = evaluate(tripod_cpg(), FLAT, NONE, 1000, 0,
                     fitness=FitnessSpec(**spec, distance_min=d))
        assert r.terms["pace"] == pytest.approx(pace)
        assert r.total == pytest.approx(share * pace + eps * r.terms["motion"])
    with pytest.raises(ValueError, match="distance_min"):
        FitnessSpec(distance_min=-1.0)


def _slide(dx: float, cycles: int = 100):
    """A Recording of a torso sliding dx along +x at constant speed, always stable."""
    from sgoce_dist.sim.trace import Recording

    com = np.zeros((cycles, 3))
    com[:, 0] = dx * np.arange(1, cycles + 1) / cycles
    z6 = np.zeros((cycles, 6))
    return Recording(dt=0.01, com0=np.zeros(3), goal_point0=np.zeros(2),
                     heading0=np.array([1.0, 0.0]), theta0=np.zeros(6), h0=np.zeros(6),
                     com=com, theta=z6, h=z6, stable=np.ones(cycles, bool),
                     speed=np.full(cycles, abs(dx) / cycles / 0.01),
                     goal_point=np.zeros((cycles, 2)), collision=np.zeros(cycles, bool),
                     commands=np.zeros((cycles, 1)), cycles=cycles, duration=cycles)


def test_pace_is_clipped_to_zero_and_one():
    """x = 0.4 of d = 0.8 pays 0.4 * 0.5; backwards (x < 0) pays 0, not a positive x**2."""
    from sgoce_dist.sim.fitness import locomotion

    f = FitnessSpec(stability=1.0, distance_min=0.8)
    for dx, pace, share in ((0.4, 0.5, 0.2), (-0.3, 0.0, 0.0), (1.6, 1.0, 1.6)):
        terms, total = locomotion(_slide(dx), f)
        assert terms["pace"] == pace and terms["stable"] == 1.0
        assert total == pytest.approx(share)  # no leg motion: the epsilon term is 0


def test_speed_walk_weight_pays_forward_distance_while_false():
    """A slide of 0.5 m over 100 cycles, command True on cycles 40-59: 0.1 m is walked
    while True (|v| integral), 0.4 m while False; walk_weight w adds w * 0.4 to the
    paper's reward k * 0.2 s - 0.1 m. Backwards, the False part subtracts."""
    from dataclasses import replace

    from sgoce_dist.sim.fitness import speed_control

    for dx in (0.5, -0.5):
        rec = _slide(dx)
        commands = np.zeros((100, 1))
        commands[40:60] = 1.0
        rec = replace(rec, commands=commands)
        paper_terms, paper = speed_control(rec, FitnessSpec("speed", k=0.01))
        assert "walk_off" not in paper_terms
        assert paper == pytest.approx(0.01 * 0.2 - 0.1)
        terms, total = speed_control(rec, FitnessSpec("speed", k=0.01, walk_weight=0.25))
        assert terms["walk_off"] == pytest.approx(0.8 * dx)
        assert total == pytest.approx(paper + 0.25 * 0.8 * dx)
    with pytest.raises(ValueError, match="walk_weight"):
        FitnessSpec("speed", walk_weight=-0.1)


def test_each_fitness_is_a_task_with_its_stopping_rules():
    from sgoce_dist.sim.fitness import FITNESS_NAMES, TASKS, score

    assert tuple(TASKS) == FITNESS_NAMES
    stops = {n: (FitnessSpec(name=n).stops_at_goal, FitnessSpec(name=n).stops_at_collision)
             for n in FITNESS_NAMES}
    assert stops == {"locomotion": (False, False), "speed": (False, False),
                     "goal": (True, False), "obstacle": (True, True),
                     "switch": (False, False)}
    assert [n for n, t in TASKS.items() if t.phased] == ["switch"]
    with pytest.raises(ValueError, match="phased evaluation"):
        score(None, FitnessSpec(name="switch"), None)  # never reaches the recording
