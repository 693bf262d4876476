"""Tests of the batched CTRNN: golden values, exactness, stability, batching, noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sgoce_dist.core.ctrnn import CTRNN, NOISE_BLOCK, logistic
from sgoce_dist.core.network import NetworkSpec


def make_spec(tau, bias, conns, inputs=(), motors=(), motor_index=()) -> NetworkSpec:
    pre, post, w = (zip(*conns, strict=True) if conns else ((), (), ()))
    return NetworkSpec(tau=np.asarray(tau, float), bias=np.asarray(bias, float),
                       pre=np.asarray(pre, np.int64), post=np.asarray(post, np.int64),
                       weight=np.asarray(w, float), input_names=tuple(inputs),
                       motor_names=tuple(motors), motor_index=np.asarray(motor_index, np.int64))


def random_spec(rng: np.random.Generator, n: int, n_in: int, n_conn: int, n_mot: int):
    conns = [(int(rng.integers(n + n_in)), int(rng.integers(n)), float(rng.normal(0, 3)))
             for _ in range(n_conn)] if n else []
    return make_spec(rng.uniform(0.05, 2.0, n), rng.normal(0, 1, n), conns,
                     [f"in{i}" for i in range(n_in)], [f"mot{i}" for i in range(n_mot)],
                     rng.permutation(n)[:n_mot] if n else [])


def reference_run(spec: NetworkSpec, dt: float, inputs: np.ndarray) -> np.ndarray:
    """Plain-Python loop of the documented update order (no noise); returns x per step."""
    sig = lambda z: 1.0 / (1.0 + math.exp(-z))  # noqa: E731
    n = spec.n_neurons
    m = [0.0] * n
    x = [sig(b) for b in spec.bias]
    xs = []
    for u in inputs:
        src = x + list(u)
        s = [0.0] * n
        for p, q, w in zip(spec.pre, spec.post, spec.weight, strict=True):
            s[q] += w * src[p]
        a = [math.exp(-dt / t) for t in spec.tau]
        m = [a[i] * m[i] + (1 - a[i]) * s[i] for i in range(n)]
        x = [sig(m[i] + spec.bias[i]) for i in range(n)]
        xs.append(x)
    return np.array(xs)


TWO = make_spec([1.0, 0.5], [0.0, 1.0], [(2, 0, 2.0), (0, 1, -1.0), (1, 1, 0.5)],
                inputs=["I"], motors=["M"], motor_index=[1])


def test_golden_two_neurons_hard_coded():
    net = CTRNN([TWO], dt=0.1)
    golden = [(0.09516258196404048, -0.02437540445893809, 0.5237727078923848, 0.7262391782903109),
              (0.18126924692201823, -0.0490783631002306, 0.545193629724398, 0.7213004888712067),
              (0.25918177931828223, -0.07363400565662609, 0.5644351444092433, 0.7163374432920273)]
    for m0, m1, x0, x1 in golden:
        out = net.step(np.array([[0.5]]))
        np.testing.assert_allclose(net.potentials[0], [m0, m1], rtol=0, atol=1e-14)
        np.testing.assert_allclose(net.outputs[0], [x0, x1], rtol=0, atol=1e-14)
        np.testing.assert_allclose(out, [[x1]], rtol=0, atol=1e-14)


def test_matches_reference_loop_three_neurons():
    spec = make_spec([0.3, 1.0, 2.0], [-0.5, 0.2, 1.0],
                     [(0, 0, 1.5), (1, 0, -2.0), (3, 1, 1.0), (4, 2, -0.7), (2, 1, 0.9),
                      (0, 2, 3.0), (0, 2, -1.0)],
                     inputs=["a", "b"], motors=["m2", "m0"], motor_index=[2, 0])
    inputs = np.random.default_rng(0).uniform(0, 1, (20, 2))
    ref = reference_run(spec, 0.05, inputs)
    net = CTRNN([spec], dt=0.05)
    for k, u in enumerate(inputs):
        out = net.step(u[None, :])
        np.testing.assert_allclose(net.outputs[0], ref[k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(out[0], ref[k][[2, 0]], rtol=0, atol=1e-12)


def test_constant_drive_matches_analytic_solution():
    w, value, tau, dt = 1.3, 0.7, 0.3, 0.01
    net = CTRNN([make_spec([tau], [0.0], [(1, 0, w)], inputs=["I"])], dt=dt)
    for k in range(1, 501):
        net.step(np.array([[value]]))
        exact = w * value * (1.0 - math.exp(-k * dt / tau))
        assert abs(net.potentials[0][0] - exact) < 1e-12


def test_tau_much_smaller_than_dt_is_stable():
    spec = make_spec([1e-6, 1e-5], [0.0, -1.0], [(0, 0, 50.0), (1, 0, -80.0), (0, 1, 60.0),
                                                 (2, 1, 10.0)], inputs=["I"])
    net = CTRNN([spec], dt=0.1)
    for _ in range(200):
        net.step(np.array([[1.0]]))
        m = net.potentials[0]
        assert np.all(np.isfinite(m))
        assert np.all(np.abs(m) <= 130.0 + 1e-9)  # bounded by sum |w| * max |x|
        # decay == 0 to double precision: m equals the drive computed from the previous x
    prev = net.outputs[0]
    net.step(np.array([[1.0]]))
    np.testing.assert_allclose(net.potentials[0][1], 60.0 * prev[0] + 10.0, rtol=1e-12)


def _trajectory(net: CTRNN, inputs: np.ndarray, rows: list[int]) -> tuple:
    outs, xs, ms = [], [], []
    for u in inputs:
        outs.append(net.step(u).copy()[rows])
        xs.append(np.concatenate([net.outputs[r] for r in rows]))
        ms.append(np.concatenate([net.potentials[r] for r in rows]))
    return np.array(outs), np.array(xs), np.array(ms)


@pytest.mark.parametrize("noise", [0.0, 0.4])
def test_bit_identical_alone_and_in_mixed_batch(noise):
    rng = np.random.default_rng(42)
    sizes = [(50, 6, 200, 18), (3, 1, 4, 1), (0, 2, 0, 0), (17, 0, 40, 5), (1, 0, 0, 1),
             (33, 4, 120, 18), (8, 3, 0, 2)]
    specs = [random_spec(rng, *s) for s in sizes]
    seeds = [11, 12, 13, 14, 15, 16, 17]
    steps = NOISE_BLOCK + 20  # crosses a noise-block refill
    inputs = rng.uniform(0, 1, (steps, len(specs), max(s[1] for s in sizes)))
    batch = _trajectory(CTRNN(specs, 0.05, noise, seeds), inputs, list(range(len(specs))))
    for b, spec in enumerate(specs):
        alone = CTRNN([spec], 0.05, noise, [seeds[b]])
        o, x, m = _trajectory(alone, inputs[:, b:b + 1, :spec.n_inputs], [0])
        n_mot = len(spec.motor_names)
        assert np.array_equal(o[:, 0, :n_mot], batch[0][:, b, :n_mot])
        assert np.all(batch[0][:, b, n_mot:] == 0.0)  # padding
        lo = sum(s.n_neurons for s in specs[:b])
        assert np.array_equal(x, batch[1][:, lo:lo + spec.n_neurons])
        assert np.array_equal(m, batch[2][:, lo:lo + spec.n_neurons])
    # a different batch order does not change anything either
    order = [3, 0, 6, 1]
    shuffled = CTRNN([specs[i] for i in order], 0.05, noise, [seeds[i] for i in order])
    o2, _, _ = _trajectory(shuffled, inputs[:, order, :shuffled.max_inputs], [0, 1, 2, 3])
    for k, i in enumerate(order):
        n_mot = len(specs[i].motor_names)
        assert np.array_equal(o2[:, k, :n_mot], batch[0][:, i, :n_mot])


def test_seeded_determinism_and_reset():
    spec = random_spec(np.random.default_rng(1), 10, 2, 30, 4)
    u = np.full((1, 2), 0.3)
    runs = []
    for seeds in ([5], [5], [6]):
        net = CTRNN([spec], 0.05, noise=0.5, seeds=seeds)
        runs.append(np.array([net.step(u).copy() for _ in range(300)]))
    assert np.array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])
    net = CTRNN([spec], 0.05, noise=0.5, seeds=[5])
    for _ in range(77):
        net.step(u)
    net.reset()
    assert np.all(net.potentials[0] == 0.0)
    assert np.array_equal(net.outputs[0], logistic(spec.bias.copy()))
    assert np.array_equal(np.array([net.step(u).copy() for _ in range(300)]), runs[0])


def test_reset_to_given_potentials_continues_a_run():
    """Resetting to the potentials reached after k steps continues that run exactly
    (noise off), network by network in a batch; wrong shapes are named."""
    rng = np.random.default_rng(3)
    specs = [random_spec(rng, n, 2, 3 * n, 2) for n in (4, 7)]
    u = np.full((2, 2), 0.2)
    net = CTRNN(specs, 0.05)
    for _ in range(40):
        net.step(u)
    mid = net.potentials
    tail = np.array([net.step(u).copy() for _ in range(60)])
    fresh = CTRNN(specs, 0.05)
    fresh.reset(mid)
    assert np.array_equal(fresh.potentials[1], mid[1])
    assert np.array_equal(fresh.outputs[0], logistic(mid[0] + specs[0].bias))
    assert np.array_equal(np.array([fresh.step(u).copy() for _ in range(60)]), tail)
    with pytest.raises(ValueError, match="2 networks"):
        fresh.reset(mid[:1])
    with pytest.raises(ValueError, match="network 1 potentials"):
        fresh.reset([mid[0], np.zeros(3)])


@pytest.mark.parametrize("k", [0, 1, 100, NOISE_BLOCK, NOISE_BLOCK + 44])
def test_a_saved_state_continues_a_noisy_run_bit_for_bit(k):
    """``skip(k)`` + ``load`` of network 1's state after k steps continues its noisy run
    exactly, whatever network 0 does (its own noise stream and state are untouched)."""
    rng = np.random.default_rng(4)
    specs = [random_spec(rng, n, 2, 3 * n, 2) for n in (5, 9)]
    u = rng.uniform(0, 1, (3 * NOISE_BLOCK, 2, 2))
    net = CTRNN(specs, 0.05, noise=0.3, seeds=[11, 12])
    for t in range(k):
        net.step(u[t])
    m, x = net.state(1)
    tail = np.array([net.step(u[t]).copy() for t in range(k, k + 300)])
    fresh = CTRNN(specs, 0.05, noise=0.3, seeds=[11, 12])
    fresh.skip(k)
    fresh.load(1, m, x)
    again = np.array([fresh.step(u[t]).copy() for t in range(k, k + 300)])
    assert np.array_equal(again[:, 1], tail[:, 1])
    with pytest.raises(ValueError, match="network 0 has 5 neurons"):
        fresh.load(0, m, x)
    with pytest.raises(ValueError, match="cycles must be >= 0"):
        fresh.skip(-1)


def test_noise_bounds_and_consistency():
    delta = 0.3
    spec = random_spec(np.random.default_rng(2), 12, 1, 30, 3)
    net = CTRNN([spec], 0.05, noise=delta, seeds=[9])
    seen = []
    for _ in range(2 * NOISE_BLOCK + 3):
        net.step(np.array([[0.5]]))
        bn = net.noisy_bias[0]
        lo, hi = spec.bias - delta, spec.bias + delta
        assert np.all(bn >= lo) and np.all(bn <= hi)
        np.testing.assert_allclose(net.outputs[0], logistic(net.potentials[0] + bn), atol=1e-15)
        seen.append(bn - spec.bias)
    seen = np.array(seen)
    assert seen.min() < -0.9 * delta and seen.max() > 0.9 * delta  # spans the interval
    assert abs(seen.mean()) < 0.02
    assert len(np.unique(seen[:, 0])) == len(seen)  # resampled every step
    quiet = CTRNN([spec], 0.05, noise=0.0)
    quiet.step(np.array([[0.5]]))
    assert np.array_equal(quiet.noisy_bias[0], spec.bias)


def test_inputs_routed_by_input_order():
    # neuron i listens only to input i (pre = n_neurons + i) with weight 1, tau tiny => m = input
    spec = make_spec([1e-9] * 3, [0.0] * 3, [(3, 0, 1.0), (4, 1, 1.0), (5, 2, 1.0)],
                     inputs=["a", "b", "c"])
    other = make_spec([1e-9], [0.0], [(1, 0, 1.0)], inputs=["z"])
    net = CTRNN([other, spec], dt=0.01)
    assert net.max_inputs == 3
    net.step(np.array([[7.0, 99.0, 99.0], [0.1, 0.2, 0.3]]))  # padding of row 0 ignored
    np.testing.assert_allclose(net.potentials[1], [0.1, 0.2, 0.3], rtol=1e-15)
    np.testing.assert_allclose(net.potentials[0], [7.0], rtol=1e-15)


def test_motor_output_order_and_padding():
    bias = np.array([-2.0, -1.0, 0.0, 1.0])
    spec = make_spec([1.0] * 4, bias, [], motors=["c", "a", "b"], motor_index=[3, 0, 2])
    small = make_spec([1.0], [0.5], [], motors=["q"], motor_index=[0])
    net = CTRNN([spec, small], dt=0.1)
    out = net.step(np.zeros((2, 0)))
    assert out.shape == (2, 3)
    np.testing.assert_allclose(out[0], logistic(bias[[3, 0, 2]]), rtol=1e-15)
    np.testing.assert_allclose(out[1], [logistic(np.array([0.5]))[0], 0.0, 0.0], rtol=1e-15)
    buf = np.full((2, 3), 7.0)
    assert net.step(np.zeros((2, 0)), out=buf) is buf
    assert buf[1, 1] == 0.0 and buf[1, 2] == 0.0


def test_degenerate_networks_and_errors():
    empty = make_spec([], [], [])
    lone = make_spec([0.5], [0.0], [])
    net = CTRNN([empty, lone], dt=0.1)
    assert (net.batch_size, net.max_inputs, net.max_motors) == (2, 0, 0)
    assert net.step(np.zeros((2, 0))).shape == (2, 0)
    assert net.outputs[0].size == 0 and net.outputs[1][0] == 0.5
    assert CTRNN([], dt=0.1).step(np.zeros((0, 0))).shape == (0, 0)
    with pytest.raises(ValueError):
        net.step(np.zeros((2, 1)))
    with pytest.raises(ValueError):
        CTRNN([lone], dt=0.0)
    with pytest.raises(ValueError):
        CTRNN([lone], dt=0.1, noise=-1.0)
    with pytest.raises(ValueError):
        CTRNN([lone], dt=0.1, seeds=[1, 2])


def test_logistic_no_overflow():
    z = np.array([-1e308, -800.0, 0.0, 800.0, 1e308])
    with np.errstate(all="raise"):
        np.testing.assert_array_equal(logistic(z), [0.0, 0.0, 0.5, 1.0, 1.0])
