"""Closed-loop evaluation: CTRNN <-> SWAN in MuJoCo, alone or batched.

Time: one control step ("cycle") = ``substeps`` physics steps = 10 ms by default. The
CTRNN advances ``neural_dt`` network time units per cycle (default 0.1, so tau = 1 is a
100 ms time constant; development's tau range 0.1-10 spans 10 ms to 1 s).
Order of one cycle: sensors of the current state -> one CTRNN step -> motor outputs set
``ctrl`` -> ``substeps`` physics steps -> record the new state.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import mujoco
import numpy as np

from sgoce_dist.core.ctrnn import CTRNN
from sgoce_dist.core.network import NetworkSpec
from sgoce_dist.sim.environment import Environment
from sgoce_dist.sim.fitness import FitnessSpec, as_fitness, score
from sgoce_dist.sim.model import LEGS, MUSCLES, BodyConfig, SensorLayout, build_model
from sgoce_dist.sim.schedule import InputSchedule
from sgoce_dist.sim.sensing import CHANNEL_INDEX, CHANNELS, Frame, channels, collided
from sgoce_dist.sim.trace import Recording, SimResult, make_trace

MOTORS: tuple[str, ...] = tuple(f"{m}.{leg}" for leg in LEGS for m in MUSCLES)
"""Every actuator a network may drive."""
_WARNINGS = tuple(mujoco.mjtWarning.__members__.values())[:-1]  # all but mjNWARNING


@dataclass(frozen=True)
class SimConfig:
    """Simulation settings (see docs/sim.md).

    Attributes:
        body: physical constants of the animat.
        substeps: physics steps per control step.
        neural_dt: CTRNN time units per control step.
        noise: half-width delta of the CTRNN bias noise (0 = none).
        odour_ref: reference distance d0 of the odour law min(1, s (d0/d)^2), m.
        contact_threshold: touch force above which a foot / the torso is in contact, N.
        leg_up_height: foot slide above which a leg counts as raised in the trace, m.
        max_speed: CoM speed beyond which the simulation is declared diverged, m/s.
        check_every: cycles between checks of MuJoCo's warning counters.
        threads: threads stepping the physics of a batch (1 = in the calling thread).
    """

    body: BodyConfig = field(default_factory=BodyConfig)
    substeps: int = 5
    neural_dt: float = 0.1
    noise: float = 0.0
    odour_ref: float = 0.3
    contact_threshold: float = 1e-6
    leg_up_height: float = 0.01
    max_speed: float = 20.0
    check_every: int = 10
    threads: int = 1

    @property
    def control_dt(self) -> float:
        """Seconds per control step (one cycle)."""
        return self.body.timestep * self.substeps


@functools.lru_cache(maxsize=32)
def compiled(env: Environment, body: BodyConfig) -> tuple[mujoco.MjModel, SensorLayout]:
    """The compiled model of ``body`` in ``env`` and its sensor layout (cached)."""
    model = build_model(env, body)
    return model, SensorLayout.of(model)


def _wiring(specs: Sequence[NetworkSpec], model: mujoco.MjModel, max_in: int, max_mot: int
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    nch, nu = len(CHANNELS), model.nu
    in_idx = np.zeros(len(specs) * max_in, np.int64)
    dest, src = [], []
    for b, s in enumerate(specs):
        for j, name in enumerate(s.input_names):
            if name not in CHANNEL_INDEX:
                raise ValueError(f"network {b}: unknown input {name!r}; known: {CHANNELS}")
            in_idx[b * max_in + j] = b * nch + CHANNEL_INDEX[name]
        if len(set(s.motor_names)) != len(s.motor_names):
            raise ValueError(f"network {b}: duplicate motor names in {s.motor_names}")
        for j, name in enumerate(s.motor_names):
            if name not in MOTORS:
                raise ValueError(f"network {b}: unknown motor {name!r}; known: {MOTORS}")
            dest.append(b * nu + model.actuator(name).id)
            src.append(b * max_mot + j)
    return in_idx, np.array(dest, np.int64), np.array(src, np.int64)


def _start(model: mujoco.MjModel, env: Environment, body: BodyConfig) -> mujoco.MjData:
    d = mujoco.MjData(model)
    x, y, yaw = env.start
    lift = env.terrain.amplitude if env.terrain is not None else 0.0
    d.qpos[0:3] = (x, y, body.start_height + lift)
    d.qpos[3:7] = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
    mujoco.mj_forward(model, d)
    return d


def _warning(d: mujoco.MjData) -> str:
    for w in _WARNINGS:
        if d.warning[w].number:
            return f"MuJoCo warning {w.name}"
    return ""


def evaluate_batch(specs: Sequence[NetworkSpec], env: Environment, schedule: InputSchedule,
                   duration_cycles: int, seeds: Sequence[int],
                   config: SimConfig | None = None,
                   fitness: str | FitnessSpec = "locomotion") -> list[SimResult]:
    """Evaluate several networks at once (one MjData each, one batched CTRNN).

    A network's result is bit-identical alone or in any batch. Divergence gives
    ``failed=True`` with a reason; bad names or arguments raise ValueError.
    """
    cfg = config or SimConfig()
    fit = as_fitness(fitness)
    specs = list(specs)
    if len(seeds) != len(specs):
        raise ValueError(f"evaluate_batch got {len(seeds)} seeds for {len(specs)} networks")
    if duration_cycles < 1:
        raise ValueError(f"duration_cycles must be >= 1, got {duration_cycles}")
    if not specs:
        return []
    source = np.array([env.sources[0].x, env.sources[0].y]) if env.sources else None
    if fit.name in ("goal", "obstacle") and source is None:
        raise ValueError(f"fitness {fit.name!r} needs an environment with an odour source")
    model, lay = compiled(env, cfg.body)
    net = CTRNN(specs, dt=cfg.neural_dt, noise=cfg.noise, seeds=seeds)
    B, T, nu = len(specs), int(duration_cycles), model.nu
    in_idx, dest, src = _wiring(specs, model, net.max_inputs, net.max_motors)
    datas = [_start(model, env, cfg.body) for _ in specs]
    sd = np.stack([d.sensordata for d in datas])
    fr = Frame(sd, lay, cfg.body, cfg.contact_threshold, cfg.leg_up_height)
    ch, inp = np.zeros((B, len(CHANNELS))), np.zeros((B, net.max_inputs))
    mot, ctrl = np.zeros((B, net.max_motors)), np.zeros((B, nu))
    commands = schedule.table(T)
    r_com, r_th, r_h = np.zeros((B, T, 3)), np.zeros((B, T, 6)), np.zeros((B, T, 6))
    r_st, r_sp = np.zeros((B, T), bool), np.zeros((B, T))
    r_gp, r_col = np.zeros((B, T, 2)), np.zeros((B, T), bool)
    com0, gp0, head0 = fr.com.copy(), fr.goal_point(), fr.heading
    th0, h0 = fr.theta.copy(), fr.h.copy()
    active = np.ones(B, bool)
    cycles = np.full(B, T)
    reasons = [""] * B
    failed = np.zeros(B, bool)
    pool = ThreadPoolExecutor(cfg.threads) if cfg.threads > 1 and B > 1 else None
    chunks = [list(range(i, B, cfg.threads)) for i in range(cfg.threads)] if pool else []

    # Views bound once: MjData arrays are stable buffers, so no per-step wrapper objects.
    ctrl_views = [d.ctrl for d in datas]
    sd_views = [d.sensordata for d in datas]
    ctrl_rows, sd_rows = list(ctrl), list(sd)
    step, nstep = mujoco.mj_step, cfg.substeps

    def physics(idx: Sequence[int]) -> None:
        for i in idx:
            if active[i]:
                np.copyto(ctrl_views[i], ctrl_rows[i])
                step(model, datas[i], nstep=nstep)
                np.copyto(sd_rows[i], sd_views[i])

    def stop(i: int, t: int, why: str, fail: bool) -> None:
        active[i], cycles[i], reasons[i], failed[i] = False, t, why, fail

    for t in range(T):
        channels(fr, env, commands[t], cfg.odour_ref, ch)
        np.take(ch, in_idx, out=inp.reshape(-1))
        net.step(inp, out=mot)
        ctrl.reshape(-1)[dest] = mot.reshape(-1)[src]
        bad_ctrl = ~np.isfinite(ctrl).all(axis=1)
        for i in np.flatnonzero(bad_ctrl & active):
            stop(int(i), t, "diverged: non-finite motor output", True)
        if pool:
            list(pool.map(physics, chunks))
        else:
            physics(range(B))
        r_com[:, t], r_th[:, t], r_h[:, t] = fr.com, fr.theta, fr.h
        r_st[:, t], r_sp[:, t], r_gp[:, t] = fr.stable(), fr.speed(), fr.goal_point()
        ok = np.isfinite(sd).all(axis=1) & (r_sp[:, t] < cfg.max_speed) & (
            np.abs(fr.comvel[:, 2]) < cfg.max_speed)
        for i in np.flatnonzero(active & ~ok):
            stop(int(i), t, "diverged: non-finite or huge state", True)
        if (t + 1) % cfg.check_every == 0 or t == T - 1:
            for i in np.flatnonzero(active):
                w = _warning(datas[i])
                if w:
                    stop(int(i), t, f"diverged: {w}", True)
        if fit.stops_at_collision and env.obstacles:
            r_col[:, t] = collided(fr, env)
            for i in np.flatnonzero(active & r_col[:, t]):
                stop(int(i), t + 1, "collision", False)
        if fit.stops_at_goal:
            gd = np.hypot(r_gp[:, t, 0] - source[0], r_gp[:, t, 1] - source[1])
            for i in np.flatnonzero(active & (gd <= fit.goal_radius)):
                stop(int(i), t + 1, "goal", False)
        if not active.any():
            break
    if pool:
        pool.shutdown()

    results = []
    for b in range(B):
        rec = Recording(cfg.control_dt, com0[b], gp0[b], head0[b], th0[b], h0[b], r_com[b],
                        r_th[b], r_h[b], r_st[b], r_sp[b], r_gp[b], r_col[b], commands,
                        int(cycles[b]), T).trim()
        trace = make_trace(rec, cfg.leg_up_height)
        if failed[b]:
            results.append(SimResult({}, float("-inf"), True, reasons[b], trace))
            continue
        terms, total = score(rec, fit, source)
        if not np.isfinite(total) or not all(np.isfinite(v) for v in terms.values()):
            results.append(SimResult(terms, float("-inf"), True, "non-finite fitness", trace))
        else:
            results.append(SimResult(terms, float(total), False, reasons[b], trace))
    return results


def evaluate(spec: NetworkSpec, env: Environment, schedule: InputSchedule,
             duration_cycles: int, seed: int, config: SimConfig | None = None,
             fitness: str | FitnessSpec = "locomotion") -> SimResult:
    """Evaluate one network: ``evaluate_batch([spec], ..., [seed], ...)[0]``."""
    return evaluate_batch([spec], env, schedule, duration_cycles, [seed], config, fitness)[0]


def evaluate_multi(spec: NetworkSpec, envs: Sequence[Environment], schedule: InputSchedule,
                   duration_cycles: int, seed: int, config: SimConfig | None = None,
                   fitness: str | FitnessSpec = "locomotion") -> SimResult:
    """Mean over environments (paper §5.4/5.5: N = 5). Terms are means, plus
    ``env<i>.total``; the trace is the first environment's; failed if any failed."""
    res = [evaluate(spec, e, schedule, duration_cycles, seed, config, fitness) for e in envs]
    terms: dict[str, float] = {}
    for k in res[0].terms:
        terms[k] = float(np.mean([r.terms.get(k, np.nan) for r in res]))
    for i, r in enumerate(res):
        terms[f"env{i}.total"] = r.total
    bad = [f"env{i}: {r.reason}" for i, r in enumerate(res) if r.failed]
    total = float("-inf") if bad else float(np.mean([r.total for r in res]))
    return SimResult(terms, total, bool(bad), "; ".join(bad), res[0].trace)
