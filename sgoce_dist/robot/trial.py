"""One trial on a robot: the real-time control loop, its timing, its fitness.

Each tick ``k`` (scheduled at ``t0 + k * period``): read the driver, feed the network,
wait for its outputs for half a tick, map them to servo targets, pass them through
the :class:`~sgoce_dist.robot.safety.Limiter`, command the driver, kick the watchdog,
sleep to the next tick. Anything wrong ends the trial in the safe pose with a failed
result that says why: an e-stop, an abort (the coordinator left, the endpoint stops), a
driver error, a network that did not answer within half a tick twice running (stalled
or stopped process: a single late answer only holds the servos' targets for that tick),
non-finite outputs.

Timing (``terms``): ``jitter_rms_ms`` / ``jitter_max_ms`` (tick start against its
schedule), ``missed_deadlines`` (ticks whose command left after the tick's end),
``late_network`` (ticks the network's answer came too late for), ``loop_ms_max``.
Fitness: ``distance``, the forward displacement the position source measured. The
trace (a :class:`~sgoce_dist.sim.trace.Trace`: leg-up raster from the vertical servos
read back, positions where known) gives the gait class.
"""

from __future__ import annotations

import gc
import math
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.ctrnn import CTRNN
from ..core.experiment import ROBOT_EVALUATOR_KEYS
from ..core.network import NetworkSpec
from ..core.runner import experiment_spec
from ..core.tree import Genome
from ..sim.gait import classify
from ..sim.trace import Trace
from .brain import Brain, BrainError
from .calibration import LEGS, SERVOS
from .driver import Driver, DriverError
from .mapping import MotorMap
from .position import PositionSource
from .safety import EStop, Limiter, Watchdog


@dataclass(frozen=True)
class TrialConfig:
    """The ``[evaluator]`` table of a ``robot`` or ``sect`` experiment (all optional).

    Attributes:
        duration_cycles: control periods of a trial.
        period_s: the control period, s (the paper's network step: 10 ms).
        neural_dt: CTRNN time units per control period.
        noise: half-width of the CTRNN bias noise (0 = none).
        leg_tau: SWAN networks only: time constant of the leg model that turns the PS/RS
            muscles into a horizontal servo position (network time units).
        swan_speed: SWAN networks only: servo speed, a fraction of each servo's maximum.
        leg_up: a vertical servo read back above this (normalised) counts as a raised leg
            in the trace (on sim-sect's flat ground a foot leaves it at about -0.85).
    """

    duration_cycles: int = 1000
    period_s: float = 0.01
    neural_dt: float = 0.1
    noise: float = 0.0
    leg_tau: float = 0.2
    swan_speed: float = 1.0
    leg_up: float = -0.7

    @classmethod
    def from_evaluator(cls, ev: dict, kind: str = "robot") -> TrialConfig:
        unknown = sorted(set(ev) - {"kind", *ROBOT_EVALUATOR_KEYS})
        if unknown:
            raise ValueError(f"unknown [evaluator] key(s) {unknown} for kind {kind!r}; known: "
                             f"{sorted(ROBOT_EVALUATOR_KEYS)}")
        cfg = cls(**{k: ev[k] for k in ROBOT_EVALUATOR_KEYS if k in ev})
        if not (isinstance(cfg.duration_cycles, int) and 1 <= cfg.duration_cycles <= 100_000):
            raise ValueError(f"duration_cycles must be an integer in 1..100000, got "
                             f"{cfg.duration_cycles!r}")
        if not 0.001 <= cfg.period_s <= 1.0:
            raise ValueError(f"period_s must be in [0.001, 1], got {cfg.period_s!r}")
        return cfg


# -- networks: in the endpoint's process, or in their own (Brain) -------------------------
class InlineNet:
    """The :class:`Brain` interface in-process (deterministic lockstep runs, evolution)."""

    def load(self, experiment: dict, genome_wire: Any, seed: int, dt: float, noise: float,
             timeout_s: float = 60.0) -> dict:
        try:
            dev = experiment_spec(experiment).develop(Genome.from_wire(genome_wire))
        except Exception as e:  # noqa: BLE001
            raise BrainError(f"{type(e).__name__}: {e}"[:500]) from None
        spec = dev.network
        self.net = CTRNN([spec], dt=dt, noise=noise, seeds=[seed])
        return {"spec": spec.to_wire(), "interneurons": spec.n_neurons - len(spec.motor_names),
                "connections": len(spec.weight)}

    def send(self, inputs: np.ndarray) -> None:
        self._out = self.net.step(np.asarray(inputs, float)[None, :])[0].copy()

    def receive(self, timeout_s: float) -> np.ndarray:
        return self._out


# -- the trial ------------------------------------------------------------------------------
class TrialAbort(Exception):
    """The trial stops early for a reason that is not the genome's fitness."""


@dataclass
class Guard:
    """What keeps a trial safe, owned by the endpoint: the limiter, the watchdog, the
    e-stop, and ``abort`` (set with ``abort_reason`` by whoever wants the trial ended)."""

    limiter: Limiter
    estop: EStop
    watchdog: Watchdog | None = None
    abort: threading.Event | None = None
    abort_reason: str = ""

    def check(self) -> None:
        if self.estop.tripped:
            raise TrialAbort(f"emergency stop: {self.estop.reason}")
        if self.abort is not None and self.abort.is_set():
            raise TrialAbort(self.abort_reason or "aborted")


def _failed(reason: str, terms: dict | None = None, **extra: Any) -> dict:
    return {"fitness": -math.inf, "terms": terms or {}, "failed": True, "reason": reason[:1000],
            **extra}


def run_trial(driver: Driver, net: Brain | InlineNet, experiment: dict, genome_wire: Any,
              seed: int, cfg: TrialConfig, source: PositionSource, guard: Guard,
              realtime: bool = True) -> dict:
    """One evaluation on the robot (see the module docstring); never raises for what the
    genome, the driver or a stop request does: the result says it."""
    try:
        info = net.load(experiment, genome_wire, seed, cfg.neural_dt, cfg.noise)
    except BrainError as e:
        return _failed(f"development failed: {e}")
    spec = NetworkSpec.from_wire(info["spec"])
    cal = driver.calibration
    mapping = MotorMap(spec, dt=cfg.neural_dt, leg_tau=cfg.leg_tau, swan_speed=cfg.swan_speed,
                       safe=cal.arrays()["safe"])
    T, P = cfg.duration_cycles, cfg.period_s
    leg_up, com = np.zeros((len(LEGS), T), bool), np.full((T, 3), np.nan)
    stable = np.ones(T, bool)
    late, loop = np.zeros(T), np.zeros(T)
    v_idx = [SERVOS.index(f"V.{g}") for g in LEGS]
    missed, late_net, held, k, reason = 0, 0, False, 0, ""
    gc_was = gc.isenabled()
    if realtime:  # a full collection can take tens of ms: collect now, not during ticks
        gc.collect()
        gc.disable()
    try:
        guard.check()
        driver.check_period(P)
        obs = driver.read()
        t0 = time.monotonic()
        guard.limiter.reset(cal.to_pulse(obs.positions), t0)
        source.start()
        if guard.watchdog:
            guard.watchdog.arm()
        for k in range(T):  # noqa: B007 (k is read after the loop)
            due = t0 + k * P
            if realtime:
                wait = due - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
            ts = time.monotonic()
            late[k] = ts - due if realtime else 0.0
            guard.check()
            obs = driver.read()
            net.send(mapping.inputs(obs))
            out = net.receive(due + P / 2 - time.monotonic() if realtime else 60.0)
            if out is None:  # late: this tick holds the servos' targets; twice: stalled
                late_net += 1
                if held:
                    raise TrialAbort(f"controller stalled: the network did not answer "
                                     f"within {P * 500:.0f} ms (half its tick), twice running")
                held = True
            else:
                held = False
                if not np.isfinite(out).all():
                    raise TrialAbort("non-finite motor output")
                pos, spd = mapping.targets(out)
                guard.check()
                # the limiter's clock: the wall clock, or in lockstep the simulated one
                now = time.monotonic() if realtime else due + P
                pulses, speeds = guard.limiter.limit(cal.to_pulse(pos), cal.to_speed(spd),
                                                     now)
                driver.command(pulses, speeds)
            te = time.monotonic()
            loop[k] = te - ts
            missed += int(realtime and te > due + P)
            if guard.watchdog:
                guard.watchdog.kick()
            leg_up[:, k] = obs.positions[v_idx] > cfg.leg_up
            p = source.sample()
            if p is not None:
                com[k, :2] = p
            ok = driver.stable()
            stable[k] = True if ok is None else ok
        k = T
    except (TrialAbort, DriverError, BrainError) as e:
        reason = str(e)
    finally:
        if gc_was:
            gc.enable()
        if guard.watchdog:
            guard.watchdog.disarm()
        try:
            driver.safe_pose()
        except DriverError as e:
            reason = reason or f"safe pose failed: {e}"
    n = max(k, 1)
    terms = {"jitter_rms_ms": float(np.sqrt(np.mean(late[:n] ** 2)) * 1000),
             "jitter_max_ms": float(np.max(np.abs(late[:n])) * 1000),
             "missed_deadlines": float(missed), "late_network": float(late_net),
             "loop_ms_max": float(loop[:n].max() * 1000),
             "ticks": float(k)}
    trace = Trace(dt=P, leg_up=leg_up[:, :k], com=com[:k], stable=stable[:k], speed=0.0,
                  distance=0.0)
    extra = {"interneurons": info["interneurons"], "connections": info["connections"]}
    if reason:
        return _failed(reason, terms, trace=trace, **extra)
    try:
        dist = float(source.distance())
    except DriverError as e:
        return _failed(str(e), terms, trace=trace, **extra)
    terms["distance"] = dist
    terms["stable_fraction"] = float(stable.mean())
    gait = classify(trace).label
    trace = Trace(dt=P, leg_up=trace.leg_up, com=trace.com, stable=trace.stable,
                  speed=dist / (T * P), distance=dist)
    return {"fitness": dist, "terms": terms, "failed": False, "reason": "", "trace": trace,
            "gait": gait, **extra}
