"""Closed-loop evaluation: CTRNN <-> SWAN in MuJoCo, alone or batched.

Time: one control step ("cycle") = ``substeps`` physics steps = 10 ms by default
(2 x 5 ms: the ``fast`` profile of :mod:`sgoce_dist.sim.profiles`). The
CTRNN advances ``neural_dt`` network time units per cycle (default 0.1, so tau = 1 is a
100 ms time constant; development's tau range 0.1-10 spans 10 ms to 1 s).
Order of one cycle: sensors of the current state -> one CTRNN step -> motor outputs set
``ctrl`` -> ``substeps`` physics steps -> record the new state.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from sgoce_dist.core.ctrnn import CTRNN
from sgoce_dist.core.network import NetworkSpec
from sgoce_dist.sim.arenas import Arenas
from sgoce_dist.sim.environment import Environment
from sgoce_dist.sim.fitness import FitnessSpec, as_fitness, score
from sgoce_dist.sim.loop import Branch, LoopRecord, Wiring, run_loop
from sgoce_dist.sim.model import LEGS, MUSCLES, BodyConfig, SensorLayout, build_model
from sgoce_dist.sim.schedule import InputSchedule
from sgoce_dist.sim.sensing import CHANNEL_INDEX, CHANNELS, Frame, collided
from sgoce_dist.sim.trace import Recording, SimResult, make_trace

MOTORS: tuple[str, ...] = tuple(f"{m}.{leg}" for leg in LEGS for m in MUSCLES)
"""Every actuator a network may drive."""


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
        collision_margin: m added to every side of the torso outline for the collision
            test, so that an evaluation ending on a collision ends that much sooner and a
            pass must keep that clearance (0 = the torso itself).
    """

    body: BodyConfig = field(default_factory=BodyConfig)
    substeps: int = 2
    neural_dt: float = 0.1
    noise: float = 0.0
    odour_ref: float = 0.3
    contact_threshold: float = 1e-6
    leg_up_height: float = 0.01
    max_speed: float = 20.0
    check_every: int = 10
    threads: int = 1
    collision_margin: float = 0.0

    def __post_init__(self) -> None:
        m = self.collision_margin
        if isinstance(m, bool) or not isinstance(m, (int, float)) or not 0 <= m < 1:
            raise ValueError(f"collision_margin must be a number in [0, 1) m, got {m!r}")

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


MAX_ROWS = 40
"""Most animats in one closed loop when the environments of an evaluation share it. A
batch of 8 in 5 arenas shares one loop (1.1-1.3x faster than 5 loops); batches of 16-32
gained nothing from more rows (animats stopped early still cost their share of sensing),
and the record is rows x cycles x sensors (40 x 3 000 x 55 doubles = 53 MB)."""


def evaluate_batch(specs: Sequence[NetworkSpec], env: Environment,
                   schedule: InputSchedule | Sequence[InputSchedule],
                   duration_cycles: int, seeds: Sequence[int],
                   config: SimConfig | None = None,
                   fitness: str | FitnessSpec = "locomotion",
                   observer: Callable[[mujoco.MjData], None] | None = None) -> list[SimResult]:
    """Evaluate several networks at once (one MjData each, one batched CTRNN).

    ``schedule``: one input schedule for all, or one per network. A network's result is
    bit-identical alone or in any batch. Divergence gives
    ``failed=True`` with a reason; bad names or arguments raise ValueError.
    ``observer(data)`` is called with each animat's MjData at the start and after each
    cycle (see :func:`sgoce_dist.sim.loop.run_loop`); it must not change the state.
    """
    return evaluate_arenas(specs, [env], schedule, duration_cycles, seeds, config, fitness,
                           observer)[0]


def evaluate_arenas(specs: Sequence[NetworkSpec],
                    envs: Sequence[Environment | Sequence[Environment]],
                    schedule: InputSchedule | Sequence[InputSchedule],
                    duration_cycles: int, seeds: Sequence[int],
                    config: SimConfig | None = None,
                    fitness: str | FitnessSpec = "locomotion",
                    observer: Callable[[mujoco.MjData], None] | None = None
                    ) -> list[list[SimResult]]:
    """:func:`evaluate_batch` of the same networks in each of ``envs``: per environment,
    one result per network, each bit-identical to that environment simulated alone.

    An entry of ``envs`` is one environment for every network, or a sequence of one
    environment per network (arenas drawn per evaluation: network ``b`` in ``envs[i][b]``).
    The environments share closed loops of at most :data:`MAX_ROWS` animats (one loop
    for all of them when the batch is small), so the per-cycle Python is paid once for
    several environments. The observer sees environment 0's animats first.
    """
    cfg = config or SimConfig()
    fit = as_fitness(fitness)
    specs = list(specs)
    grid = [[e] * len(specs) if isinstance(e, Environment) else list(e) for e in envs]
    if len(seeds) != len(specs):
        raise ValueError(f"evaluate_batch got {len(seeds)} seeds for {len(specs)} networks")
    if any(len(row) != len(specs) for row in grid):
        raise ValueError(f"evaluate_arenas needs one environment per network ({len(specs)}) "
                         "where an entry is a sequence")
    if duration_cycles < 1:
        raise ValueError(f"duration_cycles must be >= 1, got {duration_cycles}")
    if cfg.substeps < 1:
        raise ValueError(f"substeps must be >= 1, got {cfg.substeps}")
    if fit.name in ("goal", "obstacle") and not all(e.sources for row in grid for e in row):
        raise ValueError(f"fitness {fit.name!r} needs an environment with an odour source")
    if not specs:
        return [[] for _ in grid]
    commands = _commands(schedule, len(specs), duration_cycles)
    per = max(1, MAX_ROWS // len(specs))
    out: list[list[SimResult]] = []
    for k in range(0, len(grid), per):
        out += _run_envs(specs, grid[k:k + per], commands, list(seeds), cfg, fit, observer)[0]
    return out


def evaluate_branched(specs: Sequence[NetworkSpec], env: Environment,
                      schedule: InputSchedule | Sequence[InputSchedule],
                      duration_cycles: int, seeds: Sequence[int], config: SimConfig,
                      fitness: str | FitnessSpec, resume: Sequence[Branch | None],
                      snap_at: Sequence[int]) -> tuple[list[SimResult], list[Branch | None]]:
    """:func:`evaluate_batch` in one environment where network ``i`` continues
    ``resume[i]`` (None: from cycle 0) and leaves its :class:`~sgoce_dist.sim.loop.Branch`
    after ``snap_at[i]`` cycles (0: none). A continued network's result is bit-identical
    to its run from cycle 0 when its schedule, seed and network are those of the run the
    branch was taken from up to the branch's cycle (the caller's promise)."""
    cfg, fit = config, as_fitness(fitness)
    if not (len(seeds) == len(resume) == len(snap_at) == len(specs)):
        raise ValueError(f"evaluate_branched got {len(specs)} networks, {len(seeds)} seeds, "
                         f"{len(resume)} branches and {len(snap_at)} snapshot cycles")
    if not specs:
        return [], []
    commands = _commands(schedule, len(specs), duration_cycles)
    res, branches = _run_envs(list(specs), [[env] * len(specs)], commands, list(seeds), cfg,
                              fit, None, list(resume), np.asarray(snap_at, np.int64))
    return res[0], branches


def _commands(schedule: InputSchedule | Sequence[InputSchedule], n: int,
              duration_cycles: int) -> np.ndarray:
    """The (T, 2) command table of one schedule, or (T, n, 2) of one per network."""
    if isinstance(schedule, InputSchedule):
        return schedule.table(int(duration_cycles))  # (T, 2): the same for all
    if len(schedule) != n:
        raise ValueError(f"evaluate_batch got {len(schedule)} schedules for {n} networks")
    return np.stack([s.table(int(duration_cycles)) for s in schedule], axis=1)


def _run_envs(specs: list[NetworkSpec], grid: list[list[Environment]], commands: np.ndarray,
              seeds: list[int], cfg: SimConfig, fit: FitnessSpec,
              observer: Callable[[mujoco.MjData], None] | None,
              resume: list[Branch | None] | None = None, snap_at: np.ndarray | None = None
              ) -> tuple[list[list[SimResult]], list[Branch | None]]:
    """One closed loop of ``specs``, network ``b`` in each ``grid[i][b]`` (rows
    environment-major: row ``i * n + b``), and the rows' branches
    (:func:`~sgoce_dist.sim.loop.run_loop`'s ``resume``, ``snap_at``)."""
    n, slots = len(specs), len(grid)
    rows = [e for row in grid for e in row]
    unique = list(dict.fromkeys(rows))
    built = {e: compiled(e, cfg.body) for e in unique}
    model, lay = built[unique[0]]
    for m, la in built.values():
        if la != lay or m.nu != model.nu or m.nsensordata != model.nsensordata:
            raise ValueError("environments of one evaluation must give the same sensors "
                             "and actuators")
    net = CTRNN(specs * slots, dt=cfg.neural_dt, noise=cfg.noise, seeds=seeds * slots)
    wiring = Wiring(*_wiring(specs * slots, model, net.max_inputs, net.max_motors))
    models = [built[e][0] for e in rows]
    datas = [_start(models[r], e, cfg.body) if resume is None or resume[r % n] is None
             else None for r, e in enumerate(rows)]
    if observer is not None:
        for d in datas:
            if d is not None:
                observer(d)
    resume = None if resume is None else resume * slots  # per row, as the networks
    snap_at = None if snap_at is None else np.tile(snap_at, slots)
    cmd = commands if commands.ndim == 2 else np.concatenate([commands] * slots, axis=1)
    goals = [np.array([e.sources[0].x, e.sources[0].y]) if e.sources else None for e in rows]
    source = None
    if any(g is not None for g in goals):
        source = np.array([g if g is not None else (np.nan, np.nan) for g in goals])
    index = {e: k for k, e in enumerate(unique)}
    arena = unique[0] if len(unique) == 1 else Arenas(unique, np.array([index[e] for e in rows]))
    loop = run_loop(models, lay, datas, net, wiring, arena, cmd, cfg, fit, source, observer,
                    resume, snap_at)
    return [[_result(loop, r, lay, rows[r], cfg, fit, cmd, goals[r])
             for r in range(i * n, (i + 1) * n)] for i in range(slots)], loop.branches


def _result(loop: LoopRecord, b: int, lay: SensorLayout, env: Environment, cfg: SimConfig,
            fit: FitnessSpec, commands: np.ndarray, source: np.ndarray | None) -> SimResult:
    """Derive network ``b``'s recording from the raw sensor rows, score it, trace it."""
    n, T = int(loop.cycles[b]), len(commands)
    own = commands[:n] if commands.ndim == 2 else commands[:n, b]  # (n, 2) of network b
    f0 = Frame(loop.sd0[b:b + 1], lay, cfg.body, cfg.contact_threshold, cfg.leg_up_height)
    f = Frame(loop.sd[b, :n], lay, cfg.body, cfg.contact_threshold, cfg.leg_up_height,
              cfg.collision_margin)
    col = collided(f, env) if fit.stops_at_collision and env.obstacles else np.zeros(n, bool)
    rec = Recording(cfg.control_dt, f0.com[0].copy(), f0.goal_point()[0], f0.heading[0],
                    f0.theta[0].copy(), f0.h[0].copy(), f.com.copy(), f.theta.copy(),
                    f.h.copy(), f.stable(), f.speed(), f.goal_point(), col, own,
                    n, T)
    trace = make_trace(rec, cfg.leg_up_height)
    if loop.failed[b]:
        return SimResult({}, float("-inf"), True, loop.reasons[b], trace)
    terms, total = score(rec, fit, source)
    if not np.isfinite(total) or not all(np.isfinite(v) for v in terms.values()):
        return SimResult(terms, float("-inf"), True, "non-finite fitness", trace)
    return SimResult(terms, float(total), False, loop.reasons[b], trace)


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
