"""Physics-free demonstration fitness: does a network generate a tripod rhythm?

The network (18 motoneurons ``PS.<leg>``, ``RS.<leg>``, ``UP.<leg>`` for the legs
``L1 L2 L3 R1 R2 R3``) is run open loop, every sensory cell held at ``input_value``
(with ``leg_tau > 0`` the leg-angle cells instead read a cheap model of the legs driven
by the PS/RS outputs, :mod:`.legloop`), for
``steps`` control steps of ``dt`` (defaults: 1000 steps of 0.05 = 50 time units of tau);
the first ``transient`` steps (200) are discarded. The remaining window is smoothed by a
moving average of ``smooth`` time units (0.5), so that per-step bias noise does not pass
for oscillation. Per motor ``i`` of the smoothed window: ``std_i``, ``cycles_i`` (half the
number of swings between the bands above ``mean_i + hyst`` and below ``mean_i - hyst``)
and the amplitude gate ``a_i = min(1, std_i / std_ref)``. Constants live in
:class:`OscillationConfig` (``std_ref`` 0.1, ``hyst`` 0.05, ``cycles_ref`` 3).

Terms, each in ``[0, 1]``, with ``r_ij`` the Pearson correlation (0 for a constant signal),
``rho_i = min(1, cycles_i / cycles_ref)`` and the pair gate ``g_ij = sqrt(a_i a_j)``:

- ``hopf``: how close the network is to oscillating at all. 1 when the mean of
  ``a_i rho_i`` reaches ``hopf_rhythm`` (0.5: it already oscillates; the amplitude factor
  keeps strong bias noise from passing for it); else ``clip(1 + mu / hopf_span, 0, 1)``
  where ``mu`` is the real part of the leading oscillatory mode of the network
  linearised at its final state (:func:`.linearize.leading_oscillatory_mode`; 0 when it
  has no complex eigenvalue). A stepping stone: random GRAM1 networks essentially never
  oscillate, and before this term the score was flat until one did;
- ``oscillation``: mean of ``a_i`` over the 18 motors (partial credit for any variance);
- ``rhythm``: mean of ``rho_i``;
- ``in_phase``: mean of ``g_ij (1 + r_ij) / 2`` over the 6 UP pairs inside a tripod
  (A = L1 R2 L3, B = R1 L2 R3);
- ``anti_phase``: mean of ``g_ij (1 - r_ij) / 2`` over the 9 UP pairs across tripods;
- ``tripod`` = ``in_phase * anti_phase``: 1 for two anti-phase tripods, 1/4 for legs of
  unrelated phases, 0 for all legs in phase (a deep trap otherwise: identical leg
  networks started from the same state stay in phase unless their coupling pushes them
  apart);
- ``ps_rs``: mean of ``g_ij (1 - r_ij) / 2`` over the 6 (PS, RS) pairs of a leg;
- ``forward``: does a raised foot swing forward? Per leg, ``phi`` = the phase by which
  ``UP`` leads the swing target ``RS - PS`` (the angle of their cross-spectrum summed
  over positive frequencies); a foot raised while the target is forward (``phi = 0``) or
  moving forward (``phi = +90 deg``) walks forward, one raised in phase with PS
  (``phi = 180 deg``) walks backward; credit ``g (1 + cos(phi - 45 deg)) / 2`` (about 0.85
  at both forward phases, 0.15 backward), ``g`` the pair gate of UP and the target.

- ``stance``: are the feet down long enough to stand on? Per leg, the fraction of the
  window with ``UP < stance_level`` (0.35: about where a foot of the slung body leaves the
  ground), credited ``min(1, fraction / 0.5)`` (a tripod's feet are down at least half
  the time, so both tripods stand around the switch).

- ``stride`` (only when ``stride_weight`` > 0): does the leg sweep far? Per leg,
  ``min(1, p2p / stride_ref)``, ``p2p`` the peak-to-peak of the smoothed swing target
  ``RS - PS`` (``stride_ref`` 1.2 of the possible 2): a CPG whose legs sweep little walks
  slowly in physics whatever the walk stage does.

``total = (hopf + oscillation + rhythm + 2 tripod F S L + ps_rs) / 6`` in ``[0, 1]`` with
``F = 1 - w + w forward``, ``w = forward_weight``, ``S = 1 - v + v stance``, ``v =
stance_weight`` and ``L = 1 - u + u stride``, ``u = stride_weight``, the weights in
``[0, 1]`` (default 0: the demo's score, blind to direction, to how long feet are up and
to how far legs sweep, so a CPG may walk backwards, or with every foot raised, in
physics): a silent network scores 0, a perfect tripod CPG 1. Direction scales
the tripod term rather than adding a term of its own: added, it paid slow drifts of UP
with the swing target (seed 0: forward 0.99, rhythm 0.22, tripod 0.15 at 50 000 events);
as a factor it only ranks tripods (stance likewise: added, it would pay a silent network
whose feet are all down).
History (``docs/results.md``): the first score
(mean of five terms, in/anti-phase credited separately by ``clip(+-r, 0, 1)``) was won
by slow monotone drifts; gating it by rhythm left 5/5 seeds without any oscillation;
this version evolves tripods. Diagnostics (not in the total): ``mu`` (floored at -100),
``corr_within``, ``corr_between``, ``corr_ps_rs`` (raw mean correlations of those pair
sets), ``min_std``, ``min_cycles``.
``success`` is 1.0 iff every motor has ``std >= success_std`` (0.07, ~0.2 peak-to-peak
for a sine) and ``cycles >= cycles_ref``, and ``corr_within >= 0.8``,
``corr_between <= -0.8`` and ``corr_ps_rs <= -0.8`` (``success_corr``); else 0.0.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from sgoce_dist.core.ctrnn import CTRNN
from sgoce_dist.core.legloop import leg_loop
from sgoce_dist.core.linearize import leading_oscillatory_mode
from sgoce_dist.core.network import NetworkSpec

LEGS = ("L1", "L2", "L3", "R1", "R2", "R3")
TRIPOD_A = ("L1", "R2", "L3")
TRIPOD_B = ("R1", "L2", "R3")
MOTOR_NAMES = tuple(f"{m}.{leg}" for leg in LEGS for m in ("PS", "RS", "UP"))
DEFAULT_DT = 0.05  # control step of the open-loop run, in units of tau
MU_FLOOR = -100.0  # reported mu when lower or absent (terms must be finite on the wire)


@dataclass(frozen=True)
class OscillationConfig:
    """Constants of the score (all in output units, outputs are in ``[0, 1]``)."""

    std_ref: float = 0.1        # std giving full amplitude credit (~ 0.28 peak-to-peak sine)
    success_std: float = 0.07   # per-motor std required for success (~ 0.2 peak-to-peak sine)
    hyst: float = 0.05          # hysteresis half-width of the cycle counter
    cycles_ref: float = 3.0     # cycles in the window giving full rhythm credit
    hopf_rhythm: float = 0.5    # mean a_i rho_i from which hopf is 1 (already oscillating)
    hopf_span: float = 1.0      # mu (1/time unit) below 0 at which the hopf term reaches 0
    hopf_min_freq: float = 0.05  # smallest angular frequency counted as an oscillatory mode
    smooth: float = 0.5         # moving-average window, time units (filters per-step noise)
    success_corr: float = 0.8   # |mean correlation| required for success
    forward_weight: float = 0.0  # share of the tripod term that needs ``forward`` (0: none)
    stance_weight: float = 0.0   # share of the tripod term that needs ``stance`` (0: none)
    stance_level: float = 0.35   # UP output below which a foot counts as down
    stride_weight: float = 0.0   # share of the tripod term that needs ``stride`` (0: none)
    stride_ref: float = 1.2      # swing-target peak-to-peak giving full stride credit


DEFAULT_CONFIG = OscillationConfig()


def count_cycles(x: np.ndarray, hyst: float) -> np.ndarray:
    """Per column of ``x`` (T, M): cycles = half the number of swings between the bands
    ``> mean + hyst`` and ``< mean - hyst`` (vectorised hysteresis counter, 0.5 steps)."""
    mu = x.mean(axis=0)
    label = np.where(x > mu + hyst, 1, 0) - np.where(x < mu - hyst, 1, 0)
    t = np.arange(x.shape[0])[:, None]
    last = np.maximum.accumulate(np.where(label != 0, t, 0), axis=0)
    filled = np.take_along_axis(label, last, axis=0)
    return 0.5 * np.sum((filled[1:] != filled[:-1]) & (filled[:-1] != 0), axis=0)


def _corr(x: np.ndarray) -> np.ndarray:
    """Pearson correlation matrix of the columns; 0 where a column is constant."""
    d = x - x.mean(axis=0)
    norm = np.sqrt(np.sum(d * d, axis=0))
    ok = norm > 1e-12
    d = np.where(ok, d / np.where(ok, norm, 1.0), 0.0)
    return np.clip(d.T @ d, -1.0, 1.0)


def _pairs(cols: dict[str, int], a: list[str], b: list[str], same: bool) -> tuple:
    ia, ib = [], []
    for i, u in enumerate(a):
        for v in (a[i + 1:] if same else b):
            ia.append(cols[u])
            ib.append(cols[v])
    return np.array(ia, dtype=np.int64), np.array(ib, dtype=np.int64)


def lead_phase(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Per column: the phase (rad, in (-pi, pi]) by which ``x`` (T, M) leads ``y``
    (T, M), from their cross-spectrum summed over positive frequencies (0 when either
    column is constant)."""
    fx = np.fft.rfft(x - x.mean(axis=0), axis=0)[1:]
    fy = np.fft.rfft(y - y.mean(axis=0), axis=0)[1:]
    return np.angle(np.sum(fx * np.conj(fy), axis=0))


def moving_average(x: np.ndarray, k: int) -> np.ndarray:
    """Moving average over ``k`` rows of ``x`` (T, M), 'valid' mode: (T - k + 1, M)."""
    if k <= 1:
        return x
    c = np.cumsum(np.concatenate([np.zeros((1, x.shape[1])), x]), axis=0)
    return (c[k:] - c[:-k]) / k


def score_motor_traces(traces: np.ndarray, names: tuple[str, ...], dt: float,
                       config: OscillationConfig = DEFAULT_CONFIG,
                       mu: float = float("-inf")) -> dict[str, float]:
    """Score a window of motor outputs ``traces`` (T, n_motors) named by ``names``,
    sampled every ``dt``; ``mu`` is the leading oscillatory mode's real part (for
    ``hopf``; ``-inf``: none)."""
    cols = {n: i for i, n in enumerate(names)}
    missing = [n for n in MOTOR_NAMES if n not in cols]
    if missing:
        raise ValueError(f"tripod_oscillation_fitness: motors missing: {missing}")
    k = max(1, min(len(traces) // 2, round(config.smooth / dt)))
    x = moving_average(traces[:, [cols[n] for n in MOTOR_NAMES]], k)
    cols = {n: i for i, n in enumerate(MOTOR_NAMES)}
    std = x.std(axis=0)
    amp = np.minimum(1.0, std / config.std_ref)
    cycles = count_cycles(x, config.hyst)
    rho = np.minimum(1.0, cycles / config.cycles_ref)
    r = _corr(x)

    def up(legs: tuple[str, ...]) -> list[str]:
        return [f"UP.{leg}" for leg in legs]

    w_a = _pairs(cols, up(TRIPOD_A), [], True)
    w_b = _pairs(cols, up(TRIPOD_B), [], True)
    within = tuple(np.concatenate(p) for p in zip(w_a, w_b, strict=True))
    between = _pairs(cols, up(TRIPOD_A), up(TRIPOD_B), False)
    ps_rs = (np.array([cols[f"PS.{leg}"] for leg in LEGS]),
             np.array([cols[f"RS.{leg}"] for leg in LEGS]))

    def term(pairs: tuple, sign: float) -> tuple[float, float]:
        i, j = pairs
        rij = r[i, j]
        return (float(np.mean(np.sqrt(amp[i] * amp[j]) * (1.0 + sign * rij) / 2.0)),
                float(np.mean(rij)))

    t_in, c_in = term(within, 1.0)
    t_anti, c_between = term(between, -1.0)
    t_psrs, c_psrs = term(ps_rs, -1.0)
    up_i = np.array([cols[f"UP.{leg}"] for leg in LEGS])
    target = x[:, ps_rs[1]] - x[:, ps_rs[0]]
    amp_t = np.minimum(1.0, target.std(axis=0) / config.std_ref)
    phi = lead_phase(x[:, up_i], target)
    forward = float(np.mean(np.sqrt(amp[up_i] * amp_t) * (1.0 + np.cos(phi - np.pi / 4)) / 2))
    down = np.mean(x[:, up_i] < config.stance_level, axis=0)
    stance = float(np.mean(np.minimum(1.0, down / 0.5)))
    stride = float(np.mean(np.minimum(1.0, np.ptp(target, axis=0) / config.stride_ref)))
    rhythm = float(rho.mean())
    hopf = 1.0 if float(np.mean(amp * rho)) >= config.hopf_rhythm else float(
        np.clip(1.0 + max(mu, MU_FLOOR) / config.hopf_span, 0.0, 1.0))
    terms = {"hopf": hopf, "oscillation": float(amp.mean()), "rhythm": rhythm,
             "in_phase": t_in, "anti_phase": t_anti, "tripod": t_in * t_anti,
             "ps_rs": t_psrs, "forward": forward, "stance": stance}
    w, v, u = config.forward_weight, config.stance_weight, config.stride_weight
    gait = (1.0 - w + w * forward) * (1.0 - v + v * stance) * (1.0 - u + u * stride)
    if u > 0.0:
        terms["stride"] = stride
    total = (hopf + terms["oscillation"] + rhythm + 2.0 * terms["tripod"] * gait
             + t_psrs) / 6.0
    sc = config.success_corr
    success = (std.min() >= config.success_std and cycles.min() >= config.cycles_ref
               and c_in >= sc and c_between <= -sc and c_psrs <= -sc)
    return {**terms, "total": float(total), "success": float(success),
            "mu": max(float(mu), MU_FLOOR),
            "corr_within": c_in, "corr_between": c_between, "corr_ps_rs": c_psrs,
            "min_std": float(std.min()), "min_cycles": float(cycles.min()),
            "phase_up_min": float(np.degrees(phi.min())),
            "phase_up_max": float(np.degrees(phi.max()))}


def run_open_loop(spec: NetworkSpec, *, steps: int = 1000, dt: float = DEFAULT_DT,
                  noise: float = 0.0, seed: int = 0, input_value: float = 0.0,
                  init_spread: float = 0.0, leg_tau: float = 0.0
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Run ``spec`` without physics: ``(traces, m)``, the motor outputs ``(steps,
    n_motors)`` in ``spec.motor_names`` order and the final potentials (arguments as in
    :func:`tripod_oscillation_fitness`)."""
    net = CTRNN([spec], dt=dt, noise=noise, seeds=[seed])
    if init_spread > 0:
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, 1])))
        net.reset([rng.uniform(-init_spread, init_spread, spec.n_neurons)])
    inputs = np.full((1, net.max_inputs), float(input_value))
    traces = np.zeros((steps, 1, net.max_motors))
    if leg_tau > 0:
        legs = leg_loop(spec, dt, leg_tau)
        x, row = legs.start(), inputs[0]
        for t in range(steps):
            row[legs.inputs] = x
            net.step(inputs, out=traces[t])
            x = legs.advance(x, traces[t, 0])
    else:
        for t in range(steps):
            net.step(inputs, out=traces[t])
    return traces[:, 0, :len(spec.motor_names)], net.potentials[0]


def tripod_oscillation_fitness(spec: NetworkSpec, *, steps: int = 1000, dt: float = DEFAULT_DT,
                               transient: int = 200, noise: float = 0.0, seed: int = 0,
                               input_value: float = 0.0, init_spread: float = 0.0,
                               leg_tau: float = 0.0,
                               forward_weight: float | None = None,
                               stance_weight: float | None = None,
                               stance_level: float | None = None,
                               stride_weight: float | None = None,
                               stride_ref: float | None = None,
                               config: OscillationConfig = DEFAULT_CONFIG) -> dict[str, float]:
    """Run ``spec`` open loop and score its tripod rhythm (see the module docstring).

    Args:
        spec: a network with the 18 motors of :data:`MOTOR_NAMES` (any order, extra ok).
        steps: control steps simulated (default 1000 = 50 time units).
        dt: control step in the unit of ``tau`` (default 0.05).
        transient: initial steps discarded (default 200 = 10 time units).
        noise: bias-noise half-width ``delta``.
        seed: the bias noise generator's seed (the evaluation's seed).
        input_value: constant value of every sensory cell (but the modelled angles).
        leg_tau: > 0 closes the loop through the legs: each ``angle.<leg>`` input reads
            the angle its ``PS``/``RS`` muscles set, with this time constant
            (:mod:`.legloop`); 0: held at ``input_value`` like every other input.
        init_spread: initial potentials uniform on ``[-init_spread, init_spread]`` (drawn
            from ``SeedSequence([seed, 1])``, independent of the noise); 0: all ``m = 0``.
        forward_weight: share of the tripod term scaled by ``forward`` (raised feet
            swing forward), in [0, 1] (None: ``config``'s, 0).
        stance_weight: share of the tripod term scaled by ``stance`` (feet down at least
            half the time), in [0, 1] (None: ``config``'s, 0).
        stance_level: UP output below which a foot counts as down (None: ``config``'s,
            0.35).
        stride_weight: share of the tripod term scaled by ``stride`` (the swing target
            ``RS - PS`` sweeps at least ``stride_ref`` peak to peak), in [0, 1] (None:
            ``config``'s, 0).
        stride_ref: the swing target's peak-to-peak (smoothed) giving full ``stride``
            credit, in (0, 2] (None: ``config``'s, 1.2).
        config: score constants.

    Returns:
        Terms ``hopf, oscillation, rhythm, in_phase, anti_phase, tripod, ps_rs, forward,
        stance``,
        ``total`` (in [0, 1], see the module docstring), ``success`` (1.0 / 0.0) and raw
        diagnostics (``mu`` floored at :data:`MU_FLOOR`).
    """
    if not 0 <= transient < steps - 1:
        raise ValueError(f"need 0 <= transient < steps - 1, got {transient}, {steps}")
    traces, m = run_open_loop(spec, steps=steps, dt=dt, noise=noise, seed=seed,
                              input_value=input_value, init_spread=init_spread,
                              leg_tau=leg_tau)
    mu = leading_oscillatory_mode(spec, m, config.hopf_min_freq)
    over = {k: float(v) for k, v in (("forward_weight", forward_weight),
                                     ("stance_weight", stance_weight),
                                     ("stance_level", stance_level),
                                     ("stride_weight", stride_weight)) if v is not None}
    for k, v in over.items():
        if not 0.0 <= v <= 1.0:
            raise ValueError(f"{k} must be in [0, 1], got {v!r}")
    if stride_ref is not None:
        if not 0.0 < float(stride_ref) <= 2.0:
            raise ValueError(f"stride_ref must be in (0, 2], got {stride_ref!r}")
        over["stride_ref"] = float(stride_ref)
    config = dataclasses.replace(config, **over)
    return score_motor_traces(traces[transient:], spec.motor_names, dt, config, mu)
