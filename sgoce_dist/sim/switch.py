"""The conditional three-phase evaluation of the transient-stimuli stage (paper §5.3.2).

Each individual is evaluated up to three times, each time with the same noise seed and a
different input schedule, the stimulus times drawn per evaluation from its seed so that a
network cannot learn to predict them:

1. **walk**: no stimulus; ``f1 = x(T)`` (forward displacement). Passed when
   ``f1 >= walk_min`` and, with ``walk_through``, when it also walks on after ``t1``:
   forward displacement from ``t1`` at least ``walk_min (T - t1) / T`` (an animat that
   walks ``walk_min`` and then stands, stimulus or not, does not pass; scored
   ``min(f1 / walk_min, that displacement / walk_min (T - t1) / T)``); with
   ``walk_at_s1``, when it is also walking in the second before ``t1``: at least
   ``walk_min / T`` per second, the pace that passes (a late starter, still standing
   when S1 comes, would pass phase 2 by never starting; scored with that ratio too).
2. **stop**: a pulse S1 on ``command.0`` at ``t1``; ``f2 = integral from t1 of
   (k s(t) - |v(t)|) dt`` (the boolean stage's reward), scored ``c2 = clip((f2 + P1) /
   (P1 + k (T - t1) dt), 0, 1)`` with ``P1`` the path the same individual walked after
   ``t1`` in phase 1, at least ``walk_min (T - t1) / T`` (1: never moved again and
   always stable; about 0: walked on as if nothing happened; every slowing-down in
   between counts). With ``stop_score = "share"``: ``c2 = clip(1 - path / P1, 0, 1) *
   stable_after / (T - t1) dt``, the share of its own walk the stop removes, weighted by
   stability. The default's stability term is added to the share, so an animat that
   ignores S1 earns ``k ∫s dt / (P1 + k (T - t1) dt)``, largest for the slowest walker
   that passes phase 1 (0.23 for a 0.3 m crawl): a crawl that ignores both stimuli is a
   local optimum. Under ``share`` ignoring S1 scores 0 at any pace. Passed when ``c2 >=
   pass_score``.
3. **resume**: S1 at ``t1``, then a pulse S2 on ``command.1`` at ``t2 = t1 + gap``;
   ``f3 = integral from t2 of v dt`` (forward displacement after S2), scored ``c3 =
   clip(f3 / (walk_min (T - t2) / T), 0, 1)`` (1: as fast as a passing walker). Passed
   when ``c3 >= pass_score``.

A later phase runs only if the previous one passed, and only from its stimulus on: until
``t1`` phase 2 is phase 1 (same network, noise seed and inputs), until ``t2`` phase 3 is
phase 2, so each continues the previous phase's state there
(:func:`~sgoce_dist.sim.evaluate.evaluate_branched`; bit-identical to running the phase
from cycle 0, tested). ``total`` = phase 1's score (< 1) when
phase 1 fails, ``1 + c2`` when phase 2 is the last run, ``2 + c3`` after phase 3; so
each phase passed is worth more than anything an earlier phase can give. ``success`` = 1
when all three passed. Constants: :class:`~sgoce_dist.sim.fitness.FitnessSpec`
(``walk_min`` 0.3 m, ``pass_score`` 0.8, ``pulse_cycles`` 20, ``s1_window`` (200, 400),
``s2_gap`` (150, 300), ``k`` 0.01).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from sgoce_dist.core.network import NetworkSpec
from sgoce_dist.sim.environment import Environment
from sgoce_dist.sim.evaluate import SimConfig, evaluate_branched
from sgoce_dist.sim.fitness import FitnessSpec
from sgoce_dist.sim.schedule import InputSchedule
from sgoce_dist.sim.trace import SimResult

STIMULUS_STREAM = 7  # SeedSequence([seed, 7]) draws the stimulus times of an evaluation


def stimulus_times(seed: int, f: FitnessSpec) -> tuple[int, int]:
    """``(t1, t2)``: the cycles of S1 and S2 for an evaluation seed."""
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(seed),
                                                                      STIMULUS_STREAM])))
    t1 = int(rng.integers(f.s1_window[0], f.s1_window[1] + 1))
    return t1, t1 + int(rng.integers(f.s2_gap[0], f.s2_gap[1] + 1))


def schedules(t1: int, t2: int, pulse: int) -> tuple[InputSchedule, InputSchedule,
                                                      InputSchedule]:
    """The input schedules of the three phases (pulses of ``pulse`` cycles)."""
    s1 = ((t1, (1.0, 0.0)), (t1 + pulse, (0.0, 0.0)))
    s2 = ((t2, (0.0, 1.0)), (t2 + pulse, (0.0, 0.0)))
    return InputSchedule(()), InputSchedule(s1), InputSchedule(s1 + s2)


def _after(res: SimResult, t: int, dt: float) -> tuple[float, float, float]:
    """From cycle ``t`` on: stable time (s), path length (m), forward displacement (m)."""
    tr = res.trace
    com = tr.com[max(t - 1, 0):, :2]
    path = float(np.sum(np.hypot(*np.diff(com, axis=0).T))) if len(com) > 1 else 0.0
    fwd = float(com[-1, 0] - com[0, 0]) if len(com) else 0.0
    return float(tr.stable[t:].sum() * dt), path, fwd


def stop_score(f2: float, path: float, stable: float, p1: float, span: float,
               f: FitnessSpec) -> float:
    """Phase 2's score ``c2`` in [0, 1] from the stop reward ``f2``, the path walked after
    S1 (m), the stable time after S1 (s), the phase-1 path ``p1`` and the time after S1
    ``span`` (s); ``f.stop_score`` picks the rule (module docstring)."""
    if f.stop_score == "share":  # p1 > 0 unless walk_min = 0 and it never walked
        kept = path / p1 if p1 > 0 else float(path > 0)
        return float(np.clip(1.0 - kept, 0, 1) * np.clip(stable / span, 0, 1))
    return float(np.clip((f2 + p1) / (p1 + f.k * span), 0, 1))


def walked_before(res: SimResult, t: int, w: int) -> float:
    """Forward displacement (m) over the ``w`` cycles before cycle ``t`` (the trace's last
    cycle if it ended earlier)."""
    x = res.trace.com[:, 0]
    if not len(x):
        return 0.0
    tc = min(t, len(x) - 1)
    return float(x[tc] - x[max(tc - w, 0)])


def evaluate_switch(nets: Sequence[NetworkSpec], env: Environment, duration: int,
                    seeds: Sequence[int], config: SimConfig, f: FitnessSpec,
                    observer: Callable[[Any], None] | None = None) -> list[SimResult]:
    """The three-phase evaluation of each network; the trace returned is the last phase
    run. ``observer`` is not called (poses of three runs would not match one trace)."""
    walk = dataclasses.replace(f, name="locomotion", stability=0.0, epsilon=0.0)
    times = [stimulus_times(s, f) for s in seeds]
    out: list[SimResult | None] = [None] * len(nets)
    terms: list[dict] = [{"t_s1": t1 * config.control_dt, "t_s2": t2 * config.control_dt}
                         for t1, t2 in times]
    first, branches = evaluate_branched(nets, env, InputSchedule(()), duration, list(seeds),
                                        config, walk, [None] * len(nets),
                                        [t1 for t1, _ in times])
    at = dict(enumerate(branches))  # each network's state at the start of its next phase
    live, walked = [], {}
    dt, T = config.control_dt, duration
    for i, r in enumerate(first):
        f1 = float(r.terms.get("x", 0.0))
        _, walked[i], fwd1 = _after(r, times[i][0], dt)
        terms[i].update(walk=f1, stage=1.0, success=0.0)
        score, fail = f1 / f.walk_min, f1 < f.walk_min
        if f.walk_through:  # it must also walk on after the cycle S1 would come
            need = f.walk_min * (T - times[i][0]) / T
            terms[i]["walk_on"] = fwd1
            if need > 0:
                score, fail = min(score, fwd1 / need), fail or fwd1 < need
        if f.walk_at_s1:  # and be walking when S1 would come
            w = int(round(1.0 / dt))
            before, need = walked_before(r, times[i][0], w), f.walk_min * w / T
            terms[i]["walk_at_s1"] = before
            score, fail = min(score, before / need), fail or before < need
        if r.failed or fail:
            out[i] = _done(r, terms[i], score)
        else:
            live.append(i)
    for phase in (2, 3):
        if not live:
            break
        nxt = []
        scheds = [schedules(*times[i], f.pulse_cycles)[phase - 1] for i in live]
        rs, branches = evaluate_branched(  # one schedule each
            [nets[i] for i in live], env, scheds, duration, [seeds[i] for i in live], config,
            walk, [at[i] for i in live], [times[i][1] if phase == 2 else 0 for i in live])
        at = dict(zip(live, branches, strict=True))
        for i, r in zip(live, rs, strict=True):
            t1, t2 = times[i]
            terms[i]["stage"] = float(phase)
            if r.failed:
                out[i] = _done(r, terms[i], float("-inf"))
                continue
            if phase == 2:
                stable, path, _ = _after(r, t1, dt)
                f2 = f.k * stable - path
                p1 = max(walked[i], f.walk_min * (T - t1) / T)  # what it walked unstimulated
                c = stop_score(f2, path, stable, p1, (T - t1) * dt, f)
                terms[i].update(stop=f2, c2=c)
            else:
                _, _, f3 = _after(r, t2, dt)
                c = float(np.clip(f3 / (f.walk_min * (T - t2) / T), 0, 1))
                terms[i].update(resume=f3, c3=c)
            if phase == 3 or c < f.pass_score:
                if phase == 3 and c >= f.pass_score:
                    terms[i]["success"] = 1.0
                out[i] = _done(r, terms[i], phase - 1 + c)
            else:
                nxt.append(i)
        live = nxt
    return [r for r in out if r is not None]


def _done(r: SimResult, terms: dict, total: float) -> SimResult:
    if r.failed:
        return SimResult(dict(terms), float("-inf"), True, r.reason, r.trace)
    return SimResult(dict(terms), float(total), False, r.reason, r.trace)
