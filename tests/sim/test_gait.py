"""Gait classification by relative phase, on constructed rasters and a real tripod."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sgoce_dist.sim import gait
from sgoce_dist.sim.environment import Environment
from sgoce_dist.sim.evaluate import evaluate
from sgoce_dist.sim.model import LEGS
from sgoce_dist.sim.reference import tripod_cpg
from sgoce_dist.sim.schedule import InputSchedule
from sgoce_dist.sim.trace import Trace

ROOT = Path(__file__).resolve().parents[2]


def raster(phase: dict[str, float], period: int = 100, duty: float = 0.4, T: int = 1000,
           jitter: int = 0, seed: int = 0) -> Trace:
    """Leg raised during [phase, phase + duty) of each period (in cycles of 10 ms)."""
    rng = np.random.Generator(np.random.PCG64(seed))
    up = np.zeros((6, T), bool)
    for i, leg in enumerate(LEGS):
        for k in range(-1, T // period + 1):
            a = int(round((k + phase[leg]) * period)) + int(rng.integers(-jitter, jitter + 1))
            up[i, max(a, 0):max(a + int(duty * period), 0)] = True
    return Trace(dt=0.01, leg_up=up, com=np.zeros((T, 3)), stable=np.ones(T, bool),
                 speed=0.0, distance=0.0)


TRIPOD = {"L1": 0.0, "R2": 0.0, "L3": 0.0, "R1": 0.5, "L2": 0.5, "R3": 0.5}
WAVE = {"L3": 0.0, "L2": 1 / 3, "L1": 2 / 3, "R3": 0.5, "R2": 5 / 6, "R1": 1 / 6}
BOUND = {"L1": 0.0, "R1": 0.0, "L2": 1 / 3, "R2": 1 / 3, "L3": 2 / 3, "R3": 2 / 3}
PRONK = dict.fromkeys(LEGS, 0.0)


@pytest.mark.parametrize(("phases", "label"), [(TRIPOD, "tripod"), (WAVE, "wave"),
                                                (BOUND, "bound"), (PRONK, "bound")])
def test_constructed_gaits(phases, label):
    for jitter in (0, 3):
        g = gait.classify(raster(phases, jitter=jitter, seed=jitter))
        assert g.label == label, (jitter, g)
        assert g.period == pytest.approx(1.0, abs=0.05)
        for leg in LEGS:  # phases are relative to L1
            want = (phases[leg] - phases["L1"]) % 1.0
            assert gait._circ_dist(g.phases[leg], want) < 0.05


def test_tripod_tolerance_is_015():
    assert gait.classify(raster({**TRIPOD, "R3": 0.64})).label == "tripod"
    assert gait.classify(raster({**TRIPOD, "R3": 0.70})).label != "tripod"


def test_standing_irregular_and_too_few_steps():
    T = 1000
    still = Trace(0.01, np.zeros((6, T), bool), np.zeros((T, 3)), np.ones(T, bool), 0.0, 0.0)
    assert gait.classify(still).label == "standing"
    rng = np.random.Generator(np.random.PCG64(3))
    noisy = np.repeat(rng.random((6, T // 20)) < 0.5, 20, axis=1)
    assert gait.classify(Trace(0.01, noisy, np.zeros((T, 3)), np.ones(T, bool), 0.0,
                               0.0)).label == "irregular"
    short = raster(TRIPOD, T=250)  # L1 lifts at most 3 times, some legs twice
    assert gait.classify(short).label in ("irregular", "standing")


def test_debounce_drops_flickers_but_keeps_swings():
    x = np.zeros(40, bool)
    x[5:15] = True
    x[9] = False          # a 1-cycle gap inside a swing: filled
    x[25:27] = True       # a 2-cycle blip: dropped
    d = gait.debounce(x, 5)
    assert d[5:15].all() and not d[20:].any()
    np.testing.assert_array_equal(gait.swing_onsets(x, 5), [5])


def test_leap_with_front_legs_held_up_is_a_bound():
    held = {**BOUND}
    t = raster(held)
    t.leg_up[[0, 3]] = False  # L1 and R1 never lift; phases then relative to L2
    g = gait.classify(t)
    assert g.label == "bound" and np.isnan(g.phases["L1"]) and g.steps["L1"] == 0
    t.leg_up[4] = False       # R2 idle too: the pairs no longer match
    assert gait.classify(t).label == "irregular"


def test_committed_leaping_champion_is_no_tripod():
    """The 20 000-event leaper: front legs held up, the other four stepping in pairs.
    Its two sides run at slightly different rates (L2 every 0.53 s, R2 every 0.50 s on
    noise seed 12), so their phases drift: a bound on some noise seeds, irregular (locking
    below 0.5) on others. It is never a tripod, and the front legs never step."""
    from sgoce_dist.core.grammar import parse_genome
    from sgoce_dist.sim.runner import simulate_genomes

    exp = {"experiment": {"name": "leaper"}, "setup": {"builder": "locomotion"},
           "evolution": {"pop_size": 4},
           "evaluator": {"kind": "sim", "fitness": "locomotion", "noise": 0.1}}
    text = (ROOT / "docs" / "figures" / "locomotion_seed0_20k_champion.genome").read_text()
    for seed in (11, 12):
        r = simulate_genomes(exp, [parse_genome(text)], [seed])[0][0]
        g = gait.classify(r.trace)
        assert g.label in ("bound", "irregular"), g
        assert g.steps["L1"] < 3 and g.steps["R1"] < 3
        assert min(g.steps[k] for k in ("L2", "L3", "R2", "R3")) >= 10
        assert r.trace.distance > 0.6
        if g.label == "bound":  # pairs in phase
            assert gait._circ_dist(g.phases["L2"], g.phases["R2"]) <= 0.15


def test_hand_written_tripod_is_a_tripod():
    r = evaluate(tripod_cpg(), Environment(), InputSchedule(), 1000, 0)
    g = gait.classify(r.trace)
    assert g.label == "tripod" and min(g.steps.values()) >= 6
    assert g.period == pytest.approx(1.3, abs=0.15)


def _factor(phases: dict[str, float], tol: float = 0.1) -> float:
    t = raster(phases)
    return gait.tripod_factor(gait.raster_phases(t.leg_up, t.legs, t.dt), tol)


def test_tripod_factor_on_constructed_gaits():
    """1 for a tripod; per leg 1 within tol of its tripod phase, 0 at twice tol or
    idle; the mean over six legs."""
    assert _factor(TRIPOD) == pytest.approx(1.0)
    # hind pair a quarter cycle late: tripod A's mean phase moves to
    # atan2(1, 2) / 2pi = 0.07379 (L1, R2 at 0, L3 at 0.25), so L1, R2, R1, L2 are
    # 0.0738 < tol from their targets (score 1) and L3, R3 are 0.25 - 0.0738 = 0.1762
    # away: 2 - 0.1762 / 0.1 = 0.238 each
    drift = {**TRIPOD, "L3": 0.25, "R3": 0.75}
    a = np.arctan2(1.0, 2.0) / (2 * np.pi)
    assert _factor(drift) == pytest.approx((4 + 2 * (2 - (0.25 - a) / 0.1)) / 6, abs=0.01)
    # a pronk: tripod B half a cycle off its target
    assert _factor(PRONK) == pytest.approx(0.5, abs=0.01)
    # the wave: relative to L1, tripod A sits at 0, 1/6, 1/3 (mean 1/6) and B at 1/2,
    # 2/3, 5/6 (target 2/3): two legs on target, four a sixth off (2 - 1/0.6 = 1/3 each)
    assert _factor(WAVE) == pytest.approx((2 + 4 / 3) / 6, abs=0.02)
    t = raster(TRIPOD)
    t.leg_up[LEGS.index("R3")] = False   # five legs stepping in a tripod: 5/6
    assert gait.tripod_factor(gait.raster_phases(t.leg_up, t.legs, t.dt), 0.1) \
        == pytest.approx(5 / 6)
    still = np.zeros((6, 1000), bool)
    assert gait.tripod_factor(gait.raster_phases(still, LEGS, 0.01), 0.1) == 0.0
    with pytest.raises(ValueError, match="tripod tolerance"):
        gait.tripod_factor(gait.raster_phases(still, LEGS, 0.01), 0.3)


def test_tripod_factor_is_graded_between_tol_and_twice_tol():
    for shift, want in ((0.05, 1.0), (0.1, 1.0), (0.15, 0.5), (0.2, 0.0), (0.4, 0.0)):
        # R3 alone moved: tripod A's phase stays 0, R3's target 0.5
        got = _factor({**TRIPOD, "R3": 0.5 + shift})
        assert got == pytest.approx((5 + want) / 6, abs=0.01), shift
