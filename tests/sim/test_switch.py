"""The conditional three-phase evaluation of the transient-stimuli stage."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sgoce_dist.core.network import NetworkSpec
from sgoce_dist.sim.environment import Environment
from sgoce_dist.sim.evaluate import SimConfig
from sgoce_dist.sim.fitness import FitnessSpec
from sgoce_dist.sim.model import LEGS, MUSCLES
from sgoce_dist.sim.reference import tripod_cpg
from sgoce_dist.sim.switch import evaluate_switch, schedules, stimulus_times

F = FitnessSpec("switch")


def test_stimulus_times_are_drawn_per_seed_inside_their_windows():
    times = [stimulus_times(s, F) for s in range(200)]
    assert times == [stimulus_times(s, F) for s in range(200)]          # deterministic
    t1 = np.array([a for a, _ in times])
    gap = np.array([b - a for a, b in times])
    assert t1.min() >= 200 and t1.max() <= 400 and len(set(t1)) > 50   # unpredictable
    assert gap.min() >= 150 and gap.max() <= 300


def test_schedules_pulse_s1_then_s2():
    a, b, c = schedules(250, 450, 20)
    assert a.changes == ()
    assert b.changes == ((250, (1.0, 0.0)), (270, (0.0, 0.0)))
    assert c.changes == b.changes + ((450, (0.0, 1.0)), (470, (0.0, 0.0)))


def _silent() -> NetworkSpec:
    names = tuple(f"{m}.{leg}" for leg in LEGS for m in MUSCLES)
    return NetworkSpec(tau=np.ones(18), bias=np.full(18, -4.0), pre=np.zeros(0, np.int64),
                       post=np.zeros(0, np.int64), weight=np.zeros(0), input_names=(),
                       motor_names=names, motor_index=np.arange(18))


def test_a_walker_that_ignores_s1_stops_at_phase_two_and_a_stander_at_phase_one():
    cfg = SimConfig(noise=0.1)
    walker, stander = evaluate_switch([tripod_cpg(), _silent()], Environment(), 1000,
                                      [11, 12], cfg, F)
    t1, _ = stimulus_times(11, F)
    assert walker.terms["walk"] > F.walk_min and walker.terms["stage"] == 2.0
    assert walker.terms["t_s1"] == pytest.approx(t1 * cfg.control_dt)
    # it walks on after S1 exactly as in phase 1 (same noise seed, S1 unseen): c2 is
    # only its stability's share, and the total 1 + c2
    assert walker.terms["stop"] < -F.walk_min and 0.0 < walker.terms["c2"] < 0.1
    assert walker.total == 1.0 + walker.terms["c2"] and walker.terms["success"] == 0.0
    assert stander.terms["stage"] == 1.0 and stander.total < 1.0
    assert stander.total == pytest.approx(stander.terms["walk"] / F.walk_min)
    again = evaluate_switch([tripod_cpg()], Environment(), 1000, [11], cfg, F)[0]
    assert again.total == walker.total and again.terms == walker.terms


def test_an_ideal_switcher_passes_all_three_phases(monkeypatch):
    """Fake physics: the animat walks at 0.15 m/s, stops from S1 on and, given S2, walks
    again from S2 on (always stable): every phase passes, total 2 + c3 = 3."""
    import sgoce_dist.sim.switch as sw
    from sgoce_dist.sim.trace import SimResult, Trace

    T, dt = 1000, 0.01

    def fake(nets, env, sched, duration, seeds, config, fit, resume, snap_at):
        sched = sched if isinstance(sched, sw.InputSchedule) else sched[0]  # one network
        ch = dict(sched.changes)
        t1 = next((c for c, v in ch.items() if v == (1.0, 0.0)), None)
        t2 = next((c for c, v in ch.items() if v == (0.0, 1.0)), None)
        v = np.full(T, 0.15 * dt)
        if t1 is not None:
            v[t1:] = 0.0
        if t2 is not None:
            v[t2:] = 0.15 * dt
        x = np.cumsum(v)
        com = np.stack([x, np.zeros(T), np.full(T, 0.06)], axis=1)
        tr = Trace(dt, np.zeros((6, T), bool), com, np.ones(T, bool), 0.15, float(x[-1]))
        return [SimResult({"x": float(x[-1])}, float(x[-1]), False, "", tr)], [None]

    monkeypatch.setattr(sw, "evaluate_branched", fake)
    r = evaluate_switch([None], Environment(), T, [5], SimConfig(), F)[0]
    t1, t2 = stimulus_times(5, F)
    assert r.terms["stage"] == 3.0 and r.terms["success"] == 1.0
    assert r.terms["c2"] == 1.0  # stood still and stable from S1 on
    assert r.terms["resume"] == pytest.approx(0.15 * dt * (T - t2), rel=0.02)
    assert r.terms["c3"] == 1.0 and r.total == 3.0


def _speed_profiles(monkeypatch, T: int, dt: float) -> None:
    """Fake physics for every phase: each "network" is its (T,) forward speed profile
    (m/s), whatever the stimuli; always stable."""
    import sgoce_dist.sim.switch as sw
    from sgoce_dist.sim.trace import SimResult, Trace

    def fake(nets, env, sched, duration, seeds, config, fit, resume, snap_at):
        out = []
        for speed in nets:
            x = np.cumsum(speed * dt)
            com = np.stack([x, np.zeros(T), np.full(T, 0.06)], axis=1)
            tr = Trace(dt, np.zeros((6, T), bool), com, np.ones(T, bool), 0.1, float(x[-1]))
            out.append(SimResult({"x": float(x[-1])}, float(x[-1]), False, "", tr))
        return out, [None] * len(nets)

    monkeypatch.setattr(sw, "evaluate_branched", fake)


def test_walk_through_fails_phase_one_for_a_walker_that_stands_before_s1(monkeypatch):
    """Fake physics: 0.35 m in the first 2 s, then standing (stimulus or not). It passes
    the plain first phase (0.35 >= walk_min) and even the stop (it stands, stable, after
    S1): phase 3 is the first it fails. With ``walk_through`` it
    must also walk walk_min (T - t1) / T after t1, so phase 1 fails, scored 0 (it walked
    nothing after t1). A steady walker passes either way."""
    import dataclasses as dc

    T, dt = 1000, 0.01
    _speed_profiles(monkeypatch, T, dt)
    stands = np.where(np.arange(T) < 200, 0.175, 0.0)
    steady = np.full(T, 0.15)
    plain = evaluate_switch([stands, steady], Environment(), T, [5, 6], SimConfig(), F)
    assert plain[0].terms["stage"] == 3.0 and plain[0].terms["c2"] == 1.0
    assert plain[1].terms["stage"] == 2.0
    through = dc.replace(F, walk_through=True)
    a, b = evaluate_switch([stands, steady], Environment(), T, [5, 6], SimConfig(), through)
    assert a.terms["stage"] == 1.0 and a.terms["walk_on"] == 0.0 and a.total == 0.0
    assert a.terms["walk"] == pytest.approx(0.35)
    t1, _ = stimulus_times(6, F)
    assert b.terms["stage"] == 2.0
    assert b.terms["walk_on"] == pytest.approx(0.15 * dt * (T - t1), abs=0.002)
    with pytest.raises(ValueError, match="walk_through must be true or false"):
        FitnessSpec("switch", walk_through=1)


def test_walk_at_s1_fails_phase_one_for_a_late_starter(monkeypatch):
    """Fake physics: standing until 1 s after S1 would come, then 0.15 m/s to the end.
    With ``walk_through`` alone it passes phase 1 (it walks on after t1) and the stop
    (S1 finds it standing). With ``walk_at_s1`` it must also cover walk_min / T per
    second over the second before t1: it covered 0, so phase 1 fails, scored 0. A walker
    that starts 1.5 s before t1 covers 0.15 m there and passes (need 0.03 m)."""
    import dataclasses as dc

    T, dt = 1000, 0.01
    t1, _ = stimulus_times(5, F)
    _speed_profiles(monkeypatch, T, dt)
    late = np.where(np.arange(T) >= t1 + 100, 0.15, 0.0)
    early = np.where(np.arange(T) >= t1 - 150, 0.15, 0.0)
    through = dc.replace(F, walk_through=True)
    a = evaluate_switch([late], Environment(), T, [5], SimConfig(), through)[0]
    assert a.terms["stage"] >= 2.0 and "walk_at_s1" not in a.terms
    both = dc.replace(through, walk_at_s1=True)
    a, b = evaluate_switch([late, early], Environment(), T, [5, 5], SimConfig(), both)
    assert a.terms["stage"] == 1.0 and a.terms["walk_at_s1"] == 0.0 and a.total == 0.0
    assert b.terms["stage"] >= 2.0
    assert b.terms["walk_at_s1"] == pytest.approx(0.15 * dt * 100, abs=1e-9)
    with pytest.raises(ValueError, match="walk_at_s1 must be true or false"):
        FitnessSpec("switch", walk_at_s1="yes")


def _slowing(monkeypatch, T: int, dt: float) -> None:
    """Fake physics: each "network" is ``(speed, factor, stable)``: it walks at ``speed``
    m/s, at ``factor`` times that from S1 on when S1 comes, stable from S1 on in the
    cycles ``stable`` marks (stable before)."""
    import sgoce_dist.sim.switch as sw
    from sgoce_dist.sim.trace import SimResult, Trace

    def fake(nets, env, sched, duration, seeds, config, fit, resume, snap_at):
        scheds = [sched] * len(nets) if isinstance(sched, sw.InputSchedule) else sched
        out = []
        for (speed, factor, stable), sc in zip(nets, scheds, strict=True):
            t1 = next((c for c, v in sc.changes if v == (1.0, 0.0)), T)
            v = np.full(T, speed * dt)
            v[t1:] *= factor
            s = np.ones(T, bool)
            s[t1:] = stable[t1:]
            x = np.cumsum(v)
            com = np.stack([x, np.zeros(T), np.full(T, 0.06)], axis=1)
            tr = Trace(dt, np.zeros((6, T), bool), com, s, speed, float(x[-1]))
            out.append(SimResult({"x": float(x[-1])}, float(x[-1]), False, "", tr))
        return out, [None] * len(nets)

    monkeypatch.setattr(sw, "evaluate_branched", fake)


def test_share_stop_score_pays_nothing_for_ignoring_s1_at_any_pace(monkeypatch):
    """Ignoring S1, the default stop score is k * stable / (P1 + k * stable): a crawl at
    0.035 m/s earns more than a brisk 0.15 m/s walk. The share score is 1 - path / P1
    times the stable fraction after S1: 0 for both, 0.5 for halving the pace, 0.6 for a
    full stop stable 60 % of the time."""
    import dataclasses as dc

    T, dt = 1000, 0.01
    _slowing(monkeypatch, T, dt)
    t1, _ = stimulus_times(5, F)
    span = (T - t1) * dt
    ok = np.ones(T, bool)
    shaky = np.arange(T) % 5 < 3  # stable 3 cycles in 5
    nets = [(0.035, 1.0, ok), (0.15, 1.0, ok), (0.15, 0.5, ok), (0.15, 0.0, shaky)]
    through = dc.replace(F, walk_through=True)
    crawl, brisk, half, _ = evaluate_switch(nets, Environment(), T, [5] * 4, SimConfig(),
                                            through)
    for r, speed in ((crawl, 0.035), (brisk, 0.15)):
        p1 = max(speed * span, F.walk_min * (T - t1) / T)
        assert r.terms["c2"] == pytest.approx(F.k * span / (p1 + F.k * span))
    assert crawl.terms["c2"] > 3 * brisk.terms["c2"]
    share = dc.replace(through, stop_score="share")
    crawl, brisk, half, stop = evaluate_switch(nets, Environment(), T, [5] * 4,
                                               SimConfig(), share)
    assert crawl.terms["c2"] == brisk.terms["c2"] == 0.0 and crawl.total == 1.0
    assert half.terms["c2"] == pytest.approx(0.5)
    assert stop.terms["c2"] == pytest.approx(shaky[t1:].mean()) and stop.terms["stage"] == 2
    with pytest.raises(ValueError, match="stop_score must be one of"):
        FitnessSpec("switch", stop_score="ratio")


def test_walked_before_is_the_displacement_over_the_last_w_cycles():
    from sgoce_dist.sim.switch import walked_before
    from sgoce_dist.sim.trace import SimResult, Trace

    x = np.arange(10.0)
    com = np.stack([x, np.zeros(10), np.zeros(10)], axis=1)
    r = SimResult({}, 0.0, False, "", Trace(0.01, np.zeros((6, 10), bool), com,
                                             np.ones(10, bool), 0.0, 9.0))
    assert walked_before(r, 6, 2) == 2.0      # x[6] - x[4]
    assert walked_before(r, 3, 5) == 3.0      # from the start
    assert walked_before(r, 50, 4) == 4.0     # past the end: the last cycle


def test_one_schedule_per_network_in_a_batch_equals_each_alone():
    """Phases 2 and 3 batch their networks although each has its own stimulus times."""
    from sgoce_dist.sim.evaluate import evaluate_batch

    nets, cfg = [tripod_cpg()] * 3, SimConfig(noise=0.1)
    scheds = [schedules(t1, t1 + 150, 20)[2] for t1 in (30, 60, 90)]
    together = evaluate_batch(nets, Environment(), scheds, 300, [1, 2, 3], cfg)
    for net, sched, seed, r in zip(nets, scheds, (1, 2, 3), together, strict=True):
        alone = evaluate_batch([net], Environment(), sched, 300, [seed], cfg)[0]
        assert alone.total == r.total and alone.terms == r.terms
        np.testing.assert_array_equal(alone.trace.com, r.trace.com)


@pytest.fixture(scope="module")
def switcher():
    """The committed switch champion's network (it reads both stimulus channels)."""
    from pathlib import Path

    from sgoce_dist.config import load_experiment
    from sgoce_dist.core.grammar import parse_genome
    from sgoce_dist.sim.runner import experiment_spec, sim_plan

    exp = load_experiment("experiments/switch_stimuli.toml", {})
    g = parse_genome(Path("experiments/champions/switch_seed11.genome").read_text())
    return experiment_spec(exp).develop(g).network, sim_plan(exp).config


def test_a_phase_continued_from_its_branch_equals_the_phase_run_from_cycle_0(switcher):
    """Each phase continues the previous one's state at its stimulus: every result and
    trace equals the phase simulated whole (branches taken on either side of a noise
    block, and at different cycles in one batch)."""
    from sgoce_dist.sim.evaluate import evaluate_batch, evaluate_branched

    net, cfg = switcher
    times, seeds, T = [(37, 120), (200, 300), (255, 390)], [5, 6, 7], 420
    walk = dataclasses.replace(F, name="locomotion", stability=0.0, epsilon=0.0)
    prev, coms = [None] * 3, []
    for phase in range(3):
        scheds = [schedules(t1, t2, 20)[phase] for t1, t2 in times]
        cut = [t[phase] if phase < 2 else 0 for t in times]
        got, prev = evaluate_branched([net] * 3, Environment(), scheds, T, seeds, cfg, walk,
                                      prev, cut)
        whole = evaluate_batch([net] * 3, Environment(), scheds, T, seeds, cfg, walk)
        for a, b in zip(got, whole, strict=True):
            assert a.total == b.total and a.terms == b.terms and a.failed == b.failed
            for name in ("com", "leg_up", "stable"):
                np.testing.assert_array_equal(getattr(a.trace, name), getattr(b.trace, name))
        assert [b.cycle for b in prev if b is not None] == ([] if phase == 2 else cut)
        coms.append(got[0].trace.com)
    t1, t2 = times[0]   # the stimuli matter: the phases part at them, and not before
    np.testing.assert_array_equal(coms[0][:t1], coms[1][:t1])
    np.testing.assert_array_equal(coms[1][:t2], coms[2][:t2])
    assert not np.array_equal(coms[0], coms[1]) and not np.array_equal(coms[1], coms[2])
