"""The closed loop of a batch: sensors -> CTRNN -> ctrl -> physics, cycle after cycle.

Per cycle the loop does only what the next cycle needs: the sensory channels, one CTRNN
step, the motor outputs into ``ctrl``, the physics steps, and a copy of every animat's
sensor row into the record ``sd`` (B, T, nsensordata). Everything derived from the state
(stability, speed, the goal point) is computed afterwards on the whole record at once;
those computations are row-wise, so the values are bit-identical to computing them cycle
by cycle.

Failures are looked for once every ``check_every`` cycles over the rows of the block just
simulated (non-finite motor output, non-finite or huge state, MuJoCo warning counters),
and the *first* failing cycle is recorded, exactly as a per-cycle check would. A failed
animat is stepped at most until the end of its block; the rows after its failure are
never read. Early stops that are not failures (goal, collision) are checked every cycle,
only when the fitness uses them.

Physics of one cycle is one ``mj_step(nstep=substeps)`` call per animat, each with its
own model: the animats of a batch may live in different environments
(:class:`~sgoce_dist.sim.arenas.Arenas`).

Branches: ``snap_at`` keeps an animat's whole state after a given cycle (a
:class:`Branch`: its MjData, its network's state, its record so far), and a later loop
given that branch continues the animat from there, bit for bit as if it had never
stopped. Two runs of one animat whose inputs differ only from cycle ``c`` on share
their first ``c`` cycles this way (the conditional phases of the transient-stimuli
stage). The loop starts at the earliest branch's cycle; an animat whose branch is later
waits, unstepped, until its own.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from sgoce_dist.core.ctrnn import CTRNN
from sgoce_dist.sim.arenas import Arenas
from sgoce_dist.sim.environment import Environment
from sgoce_dist.sim.fitness import FitnessSpec
from sgoce_dist.sim.model import SensorLayout
from sgoce_dist.sim.sensing import CHANNELS, Frame, channels, obstacle_contacts

if TYPE_CHECKING:
    from sgoce_dist.sim.evaluate import SimConfig

_WARNING_NAMES = tuple(w.name for w in mujoco.mjtWarning.__members__.values())[:-1]


@dataclass
class LoopRecord:
    """What the loop leaves behind (index t = state after cycle t).

    Attributes:
        sd0: (B, nsensordata) sensor rows at t = 0.
        sd: (B, T, nsensordata) sensor rows after each cycle (valid up to ``cycles``).
        cycles: (B,) cycles that count for each animat.
        failed: (B,) the animat's simulation diverged.
        reasons: why each animat stopped early ("" if it ran to the end).
        branches: per animat, its state after cycle ``snap_at - 1`` (None if none was
            asked or it stopped before).
    """

    sd0: np.ndarray
    sd: np.ndarray
    cycles: np.ndarray
    failed: np.ndarray
    reasons: list[str]
    branches: list[Branch | None]


@dataclass(frozen=True)
class Branch:
    """One animat's state after ``cycle`` cycles, to continue from (never mutated: a
    loop continues a copy of ``data``).

    Attributes:
        cycle: cycles simulated.
        data: its MjData after them.
        m, x: its network's potentials and outputs (:meth:`CTRNN.state`).
        sd0: (nsensordata,) its sensor row at t = 0.
        sd: (cycle, nsensordata) its sensor rows after each cycle.
    """

    cycle: int
    data: mujoco.MjData
    m: np.ndarray
    x: np.ndarray
    sd0: np.ndarray
    sd: np.ndarray


@dataclass(frozen=True)
class Wiring:
    """Index maps between channels, network inputs/motors and actuators (flat, batched)."""

    in_idx: np.ndarray   # (B * max_inputs,) into the flat (B, len(CHANNELS)) channels
    dest: np.ndarray     # flat (B, nu) ctrl positions
    src: np.ndarray      # flat (B, max_motors) motor positions


def run_loop(models: Sequence[mujoco.MjModel], lay: SensorLayout,
             datas: Sequence[mujoco.MjData | None], net: CTRNN, wiring: Wiring,
             env: Environment | Arenas, commands: np.ndarray, cfg: SimConfig,
             fit: FitnessSpec, source: np.ndarray | None,
             observer: Callable[[mujoco.MjData], None] | None = None,
             resume: Sequence[Branch | None] | None = None,
             snap_at: np.ndarray | None = None) -> LoopRecord:
    """Run the batch to cycle ``len(commands)``.

    ``models[i]`` steps ``datas[i]`` (one sensor layout ``lay`` and actuator count for
    all); ``env`` is their environment, or an :class:`Arenas` with one per row;
    ``source`` the (B, 2) goals, or None. ``observer(data)``, if given, is called after
    each cycle's physics of each animat still stepped (it may read, never write; an
    animat may be stepped a few cycles past its failure). ``resume[i]``, if given and
    not None, is the :class:`Branch` animat ``i`` continues (``datas[i]`` unused; ``net``
    freshly reset); ``snap_at[i]`` >= 1 asks for its branch after that many cycles.
    """
    B, T, nu = len(datas), len(commands), models[0].nu
    resume = list(resume) if resume is not None else [None] * B
    datas = [copy.copy(b.data) if b is not None else d
             for d, b in zip(datas, resume, strict=True)]
    begin = np.array([b.cycle if b is not None else 0 for b in resume], np.int64)
    t0 = int(begin.min(initial=0))
    starts: dict[int, list[int]] = {}
    for i in np.flatnonzero(begin > t0):
        starts.setdefault(int(begin[i]), []).append(int(i))
    started = begin <= t0
    snaps: dict[int, list[int]] = {}
    if snap_at is not None:
        for i in np.flatnonzero(snap_at >= 1):
            snaps.setdefault(int(snap_at[i]), []).append(int(i))
    branches: list[Branch | None] = [None] * B
    sd = np.stack([d.sensordata for d in datas])
    sd0 = sd.copy()
    rec = np.empty((B, T, sd.shape[1]))
    mrec = np.empty((B, T, net.max_motors))
    if t0:
        net.skip(t0)

    def begin_row(i: int, t: int) -> None:
        """Animat ``i`` continues its branch at cycle ``t``: state, record so far."""
        b = resume[i]
        if b is not None:
            net.load(i, b.m, b.x)
            sd0[i], rec[i, :t], mrec[i, :t] = b.sd0, b.sd, 0.0  # motors: only checked finite
        started[i] = True

    for i in np.flatnonzero(started):
        begin_row(int(i), t0)
    fr = Frame(sd, lay, cfg.body, cfg.contact_threshold, cfg.leg_up_height,
               cfg.collision_margin)
    ch, inp = np.zeros((B, len(CHANNELS))), np.zeros((B, net.max_inputs))
    mot, ctrl = np.zeros((B, net.max_motors)), np.zeros((B, nu))
    inp_flat, ctrl_flat, mot_flat = inp.reshape(-1), ctrl.reshape(-1), mot.reshape(-1)
    active = np.ones(B, bool)
    cycles = np.full(B, T)
    reasons = [""] * B
    failed = np.zeros(B, bool)
    per_cycle_stops = bool(fit.stops_at_collision and env.obstacles) or fit.stops_at_goal
    # Obstacle contacts of the current state: the next cycle's antenna channels and this
    # cycle's collision stop read the same state, so they are computed once.
    contacts = obstacle_contacts(fr, env) if env.obstacles else None
    # Views bound once: MjData arrays are stable buffers, so no per-step wrapper objects.
    rows = [(m, d, d.ctrl, ctrl[i], d.sensordata, sd[i])
            for i, (m, d) in enumerate(zip(models, datas, strict=True))]
    warnings = [d.warning.number for d in datas]
    step, nstep = mujoco.mj_step, cfg.substeps
    threads = cfg.threads if cfg.threads > 1 and B > 1 else 1

    def stepped() -> list[list[int]]:
        return [[i for i in range(k, B, threads) if active[i] and started[i]]
                for k in range(threads)]

    live = stepped()

    def physics(idx: Sequence[int]) -> None:
        for i in idx:
            m, d, c, c_row, s, s_row = rows[i]
            c[:] = c_row
            step(m, d, nstep=nstep)
            s_row[:] = s
            if observer is not None:
                observer(d)

    def stop(i: int, t: int, why: str, fail: bool) -> None:
        active[i], cycles[i], reasons[i], failed[i] = False, t, why, fail

    def bad_rows(idx: np.ndarray, lo: int, hi: int) -> tuple[np.ndarray, np.ndarray]:
        """(bad motor, bad state) flags of animats ``idx`` over cycles ``[lo, hi]``."""
        r = rec[idx, lo:hi + 1]
        bad_m = ~np.isfinite(mrec[idx, lo:hi + 1]).all(axis=2)
        f = Frame(r.reshape(-1, r.shape[2]), lay, cfg.body, cfg.contact_threshold,
                  cfg.leg_up_height)
        ok = np.isfinite(r).all(axis=2) & (f.speed() < cfg.max_speed).reshape(r.shape[:2]) & (
            np.abs(f.comvel[:, 2]) < cfg.max_speed).reshape(r.shape[:2])
        return bad_m, bad_m | ~ok

    def first_failure(i: int, lo: int, hi: int) -> tuple[int, str] | None:
        """The first failing cycle of animat ``i`` in ``[lo, hi]``, with its reason."""
        bad_m, bad = bad_rows(np.array([i]), lo, hi)
        return _first_failure(bad_m[0], bad[0], lo)

    pool = ThreadPoolExecutor(threads) if threads > 1 else None
    lo, n_active, every = t0, B, cfg.check_every
    try:
        for t in range(t0, T):
            if t in starts:
                for i in starts[t]:
                    begin_row(i, t)
                live = stepped()
            channels(fr, env, commands[t], cfg.odour_ref, ch,
                     None if contacts is None else contacts[0])
            ch.take(wiring.in_idx, out=inp_flat)
            net.step(inp, out=mot)
            ctrl_flat[wiring.dest] = mot_flat[wiring.src]
            mrec[:, t] = mot
            if pool:
                list(pool.map(physics, live))
            else:
                physics(live[0])
            rec[:, t] = sd
            for i in snaps.get(t + 1, ()):
                if active[i] and started[i]:
                    branches[i] = Branch(t + 1, copy.copy(datas[i]), *net.state(i),
                                         sd0[i].copy(), rec[i, :t + 1].copy())
            if contacts is not None:
                contacts = obstacle_contacts(fr, env)
            if (t + 1) % every == 0 or t == T - 1:
                idx = np.flatnonzero(active & started)
                bad_m, bad = bad_rows(idx, lo, t)
                for j in np.flatnonzero(bad.any(axis=1)):
                    stop(int(idx[j]), *_first_failure(bad_m[j], bad[j], lo), True)
                for i in idx:
                    if active[i] and warnings[i].any():
                        w = _WARNING_NAMES[int(np.flatnonzero(warnings[i])[0])]
                        stop(int(i), t, f"diverged: MuJoCo warning {w}", True)
                lo = t + 1
            if per_cycle_stops:
                for i, why in _early_stops(fr, fit, source, active & started,
                                           None if contacts is None else contacts[1]):
                    f = first_failure(i, lo, t)
                    stop(i, *(f if f else (t + 1, why)), bool(f))
            if (lo == t + 1 or per_cycle_stops) and active.sum() != n_active:
                n_active = int(active.sum())
                live = stepped()
                if not n_active:
                    break
    finally:
        if pool:
            pool.shutdown()
    branches = [b if b is not None and b.cycle <= cycles[i] else None
                for i, b in enumerate(branches)]  # none from past an animat's stop
    return LoopRecord(sd0, rec, cycles, failed, reasons, branches)


def _first_failure(bad_m: np.ndarray, bad: np.ndarray, lo: int) -> tuple[int, str] | None:
    """(cycle, reason) of the first flagged row (row 0 = cycle ``lo``), or None."""
    k = np.flatnonzero(bad)
    if not k.size:
        return None
    why = "non-finite motor output" if bad_m[k[0]] else "non-finite or huge state"
    return lo + int(k[0]), f"diverged: {why}"


def _early_stops(fr: Frame, fit: FitnessSpec, source: np.ndarray | None,
                 active: np.ndarray, collided: np.ndarray | None) -> list[tuple[int, str]]:
    """Active animats that end this cycle without failing: collision (``collided``:
    (B,) torso flags, None without obstacles), then goal."""
    out = []
    if fit.stops_at_collision and collided is not None:
        out += [(int(i), "collision") for i in np.flatnonzero(active & collided)]
    if fit.stops_at_goal and source is not None:
        gp = fr.goal_point()
        gd = np.hypot(gp[:, 0] - source[:, 0], gp[:, 1] - source[:, 1])
        hit = active & (gd <= fit.goal_radius)
        hit[[i for i, _ in out]] = False
        out += [(int(i), "goal") for i in np.flatnonzero(hit)]
    return out
