"""Tests of the physics-free tripod oscillation fitness."""

from __future__ import annotations

import numpy as np
import pytest

from sgoce_dist.core.network import NetworkSpec
from sgoce_dist.core.oscillation import (
    MOTOR_NAMES,
    TRIPOD_A,
    OscillationConfig,
    count_cycles,
    lead_phase,
    score_motor_traces,
    tripod_oscillation_fitness,
)

TERMS = ("hopf", "oscillation", "rhythm", "in_phase", "anti_phase", "tripod", "ps_rs")


def half_centre_cpg(tripods: bool = True, order: list[int] | None = None) -> NetworkSpec:
    """Half-centre oscillator: neurons A, B (self-excitation, cross inhibition), each with a
    slow adaptation neuron (SA, SB) that it excites and that inhibits it; every motoneuron is
    driven by +6 (A - B) or +6 (B - A). With ``tripods``: UP and RS of tripod A and PS of
    tripod B follow A, the rest follow B; without, every motor follows A (all in phase)."""
    fast, slow = 0.25, 0.25 * 8.19
    tau = [fast, fast, slow, slow]
    bias = [-0.78, -0.79, -5.62, -5.62]  # tiny asymmetry breaks the A/B tie
    conns = [(0, 0, 4.04), (1, 1, 4.04), (1, 0, -1.9), (0, 1, -1.9),
             (2, 0, -7.41), (3, 1, -7.41), (0, 2, 9.22), (1, 3, 9.22)]
    names = [MOTOR_NAMES[i] for i in (order or range(len(MOTOR_NAMES)))]
    for name in names:
        muscle, leg = name.split(".")
        i = len(tau)
        tau.append(fast)
        bias.append(0.0)
        on = 0 if not tripods or (leg in TRIPOD_A) == (muscle != "PS") else 1
        conns += [(on, i, 6.0), (1 - on, i, -6.0)]
    pre, post, w = zip(*conns, strict=True)
    return NetworkSpec(tau=np.array(tau), bias=np.array(bias), pre=np.array(pre),
                       post=np.array(post), weight=np.array(w), input_names=(),
                       motor_names=tuple(names), motor_index=np.arange(4, 4 + len(names)))


def silent(bias: float = 0.0, n_inputs: int = 0) -> NetworkSpec:
    """18 unconnected motoneurons (what development gives when nothing grows)."""
    return NetworkSpec(tau=np.ones(18), bias=np.full(18, bias), pre=np.zeros(0, np.int64),
                       post=np.zeros(0, np.int64), weight=np.zeros(0),
                       input_names=tuple(f"s{i}" for i in range(n_inputs)),
                       motor_names=MOTOR_NAMES, motor_index=np.arange(18))


def test_half_centre_cpg_scores_high():
    f = tripod_oscillation_fitness(half_centre_cpg())
    assert f["total"] > 0.99 and f["success"] == 1.0
    assert f["corr_within"] > 0.99 and f["corr_between"] < -0.99 and f["corr_ps_rs"] < -0.99
    assert f["min_cycles"] >= 3 and f["min_std"] > 0.3
    assert f["total"] == pytest.approx((f["hopf"] + f["oscillation"] + f["rhythm"]
                                        + 2 * f["tripod"] + f["ps_rs"]) / 6)
    assert f["tripod"] == pytest.approx(f["in_phase"] * f["anti_phase"])
    noisy = tripod_oscillation_fitness(half_centre_cpg(), noise=0.3, seed=3)
    assert noisy["total"] > 0.95 and noisy["success"] == 1.0


def test_silent_network_scores_zero_and_noise_gives_gradient():
    f = tripod_oscillation_fitness(silent(n_inputs=4), input_value=0.5)
    assert f["total"] == 0.0 and f["success"] == 0.0
    noisy = [tripod_oscillation_fitness(silent(b), noise=0.5, seed=1)["total"] for b in
             (0.0, 2.0, 4.0)]
    assert all(0.0 < t < 0.3 for t in noisy)
    assert noisy[0] > noisy[1] > noisy[2]  # flatter logistic => less variance => lower


def test_partial_credit_ordering():
    in_phase = tripod_oscillation_fitness(half_centre_cpg(tripods=False))
    assert in_phase["success"] == 0.0
    assert in_phase["oscillation"] == 1.0 and in_phase["in_phase"] > 0.99
    assert in_phase["anti_phase"] < 0.01 and in_phase["ps_rs"] < 0.01
    assert in_phase["tripod"] < 0.01 and in_phase["hopf"] == 1.0
    assert in_phase["total"] == pytest.approx(0.5, abs=0.01)  # hopf, oscillation, rhythm
    tripod = tripod_oscillation_fitness(half_centre_cpg())
    empty = tripod_oscillation_fitness(silent(), noise=0.5)
    assert empty["total"] < in_phase["total"] < tripod["total"]
    for f in (in_phase, tripod, empty):
        assert all(0.0 <= f[t] <= 1.0 for t in (*TERMS, "total"))


def test_motor_order_does_not_matter_and_is_deterministic():
    order = list(np.random.default_rng(0).permutation(len(MOTOR_NAMES)))
    a = tripod_oscillation_fitness(half_centre_cpg())
    b = tripod_oscillation_fitness(half_centre_cpg(order=order))
    assert a == pytest.approx(b, abs=1e-12)
    spread = [tripod_oscillation_fitness(half_centre_cpg(), init_spread=2.0, seed=k)
              for k in (1, 1, 2)]
    assert spread[0] == spread[1] and spread[0]["mu"] != spread[2]["mu"]
    assert spread[0]["success"] == 1.0  # the CPG is robust to its initial state
    c = tripod_oscillation_fitness(half_centre_cpg(), noise=0.2, seed=5)
    assert c == tripod_oscillation_fitness(half_centre_cpg(), noise=0.2, seed=5)
    assert c != tripod_oscillation_fitness(half_centre_cpg(), noise=0.2, seed=6)


def test_missing_motors_and_bad_window_raise():
    spec = half_centre_cpg()
    short = NetworkSpec(tau=spec.tau, bias=spec.bias, pre=spec.pre, post=spec.post,
                        weight=spec.weight, input_names=(), motor_names=spec.motor_names[:-1],
                        motor_index=spec.motor_index[:-1])
    with pytest.raises(ValueError, match="motors missing"):
        tripod_oscillation_fitness(short)
    with pytest.raises(ValueError):
        tripod_oscillation_fitness(spec, steps=100, transient=100)


def test_count_cycles_hysteresis():
    t = np.linspace(0, 3, 300, endpoint=False)
    sine = 0.5 + 0.3 * np.sin(2 * np.pi * t)
    jitter = 0.5 + np.random.default_rng(0).uniform(-0.04, 0.04, 300)
    counts = count_cycles(np.stack([sine, jitter, np.full(300, 0.2)], axis=1), hyst=0.05)
    assert counts.tolist() == [2.5, 0.0, 0.0]


def test_hopf_term_rewards_closeness_to_oscillation():
    """A damped two-neuron oscillator (no rhythm yet) earns hopf credit growing with its
    leading mode's real part; a network without complex modes earns none."""
    def pair(self_w: float) -> NetworkSpec:
        spec = silent()
        # neurons 0 and 1 (PS.L1, RS.L1) coupled +5 / -5, self weight self_w, bias centred
        return NetworkSpec(tau=spec.tau, bias=np.array([-self_w / 2] * 2 + [0.0] * 16),
                           pre=np.array([0, 1, 0, 1]), post=np.array([1, 0, 0, 1]),
                           weight=np.array([5.0, -5.0, self_w, self_w]), input_names=(),
                           motor_names=MOTOR_NAMES, motor_index=np.arange(18))
    weak, strong = (tripod_oscillation_fitness(pair(w)) for w in (1.0, 2.5))
    assert weak["rhythm"] == strong["rhythm"] == 0.0
    assert -1.0 < weak["mu"] < strong["mu"] < 0.0
    assert 0.0 < weak["hopf"] < strong["hopf"] < 1.0
    assert weak["hopf"] == pytest.approx(1.0 + weak["mu"])
    assert tripod_oscillation_fitness(silent())["hopf"] == 0.0
    assert tripod_oscillation_fitness(silent())["mu"] == -100.0


def _sine_motors(phi: float, n: int = 4000, dt: float = 0.01, period: float = 2.0):
    """Motor traces: RS = 0.5 + 0.4 sin wt, PS = 0.5 - 0.4 sin wt (target RS - PS =
    0.8 sin wt) and UP = 0.5 + 0.4 sin(wt + phi), the same for every leg."""
    t = np.arange(n) * dt
    w = 2 * np.pi / period
    cols = {"RS": 0.5 + 0.4 * np.sin(w * t), "PS": 0.5 - 0.4 * np.sin(w * t),
            "UP": 0.5 + 0.4 * np.sin(w * t + phi)}
    return np.stack([cols[name.split(".")[0]] for name in MOTOR_NAMES], axis=1), dt


@pytest.mark.parametrize("phi", [0.0, np.pi / 2, np.pi, -np.pi / 2, np.pi / 4])
def test_forward_term_is_the_cosine_of_the_up_lead_minus_45_degrees(phi):
    """UP leading the swing target by phi scores (1 + cos(phi - 45 deg)) / 2 with full
    amplitude gates: 0.85 in phase and at +90 deg (foot raised while the target is or
    moves forward), 0.15 raised with PS (backward), 1 at +45 deg."""
    traces, dt = _sine_motors(phi)
    r = score_motor_traces(traces, MOTOR_NAMES, dt)
    assert r["forward"] == pytest.approx((1 + np.cos(phi - np.pi / 4)) / 2, abs=2e-3)
    err = np.angle(np.exp(1j * (np.radians(r["phase_up_min"]) - phi)))  # on the circle
    assert abs(err) < np.radians(0.5)


def test_forward_weight_scales_the_tripod_term():
    traces, dt = _sine_motors(np.pi)  # every leg in phase: tripod 0, direction irrelevant
    base = score_motor_traces(traces, MOTOR_NAMES, dt)
    assert score_motor_traces(traces, MOTOR_NAMES, dt, OscillationConfig(forward_weight=1.0)
                              )["total"] == base["total"]
    spec = half_centre_cpg()  # a tripod CPG
    plain = tripod_oscillation_fitness(spec)
    w = 0.5
    r = tripod_oscillation_fitness(spec, forward_weight=w)
    scale = 1 - w + w * plain["forward"]
    assert r["total"] == pytest.approx(plain["total"] - 2 * plain["tripod"] * (1 - scale) / 6)
    assert r == tripod_oscillation_fitness(spec, config=OscillationConfig(forward_weight=w))
    with pytest.raises(ValueError, match="forward_weight"):
        tripod_oscillation_fitness(spec, forward_weight=2.0)


def test_lead_phase_of_shifted_sines():
    t = np.arange(1000) * 0.01
    x = np.stack([np.sin(t + 0.7), np.cos(3 * t)], axis=1)
    y = np.stack([np.sin(t), np.sin(3 * t)], axis=1)
    np.testing.assert_allclose(lead_phase(x, y), [0.7, np.pi / 2], atol=0.05)
    assert lead_phase(np.ones((50, 1)), y[:50, :1])[0] == 0.0


def test_stance_is_the_share_of_time_feet_are_down_credited_up_to_one_half():
    traces, dt = _sine_motors(np.pi / 2)  # UP = 0.5 + 0.4 sin(wt), period 2
    r = score_motor_traces(traces, MOTOR_NAMES, dt)
    # the score's 0.5-unit moving average scales a sine of period 2 by sinc: amplitude
    # 0.4 sin(pi/4)/(pi/4); below 0.35 for 1/2 - asin(0.15/amp)/pi of the cycle
    amp = 0.4 * np.sin(np.pi / 4) / (np.pi / 4)
    frac = 0.5 - np.arcsin(0.15 / amp) / np.pi
    assert r["stance"] == pytest.approx(frac / 0.5, abs=0.01)
    low = score_motor_traces(traces - 0.3, MOTOR_NAMES, dt)  # UP 0.2 +- 0.4: down > half
    assert low["stance"] == 1.0
    spec = half_centre_cpg()
    plain = tripod_oscillation_fitness(spec)
    both = tripod_oscillation_fitness(spec, forward_weight=0.5, stance_weight=0.5)
    gait = (0.5 + 0.5 * plain["forward"]) * (0.5 + 0.5 * plain["stance"])
    assert both["total"] == pytest.approx(plain["total"] - 2 * plain["tripod"] * (1 - gait) / 6)


def test_stride_is_the_swing_targets_peak_to_peak_over_its_reference():
    """Target RS - PS = 0.8 sin(wt), period 2: the 0.5-unit moving average scales it by
    sin(pi/4)/(pi/4), so its peak-to-peak is 1.6 * 0.9003 = 1.4405: full credit against
    1.2, 0.720 against 2; the term only appears when its weight is on."""
    traces, dt = _sine_motors(np.pi / 2)
    p2p = 1.6 * np.sin(np.pi / 4) / (np.pi / 4)
    assert "stride" not in score_motor_traces(traces, MOTOR_NAMES, dt)
    on = score_motor_traces(traces, MOTOR_NAMES, dt, OscillationConfig(stride_weight=1.0))
    assert on["stride"] == 1.0
    wide = score_motor_traces(traces, MOTOR_NAMES, dt,
                              OscillationConfig(stride_weight=1.0, stride_ref=2.0))
    assert wide["stride"] == pytest.approx(p2p / 2.0, abs=1e-3)
    spec = half_centre_cpg()
    # against 2 (the widest possible sweep) the credit is p2p / 2 itself
    p2p_cpg = 2.0 * tripod_oscillation_fitness(spec, stride_weight=1.0, stride_ref=2.0)["stride"]
    assert 0.0 < p2p_cpg <= 2.0
    r = tripod_oscillation_fitness(spec, stride_weight=0.5, stride_ref=1.5)
    assert r["stride"] == pytest.approx(min(1.0, p2p_cpg / 1.5))
    gait = 0.5 + 0.5 * r["stride"]
    base = tripod_oscillation_fitness(spec)
    assert r["total"] == pytest.approx(base["total"] - 2 * base["tripod"] * (1 - gait) / 6)
    for bad in ({"stride_weight": 1.5}, {"stride_ref": 0.0}, {"stride_ref": 2.5}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            tripod_oscillation_fitness(spec, **bad)
