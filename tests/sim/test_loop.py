"""The restructured closed loop: block failure checks, observer."""

from __future__ import annotations

import numpy as np
import pytest

from sgoce_dist.sim.environment import Environment
from sgoce_dist.sim.evaluate import SimConfig, evaluate, evaluate_batch
from sgoce_dist.sim.model import BodyConfig
from sgoce_dist.sim.reference import tripod_cpg
from sgoce_dist.sim.schedule import InputSchedule
from tests.sim.helpers import constant_net

FLAT, NONE = Environment(), InputSchedule()


@pytest.mark.parametrize("bad_cycle", [0, 9, 10, 23, 39])
def test_block_checks_find_the_first_failing_cycle(bad_cycle):
    """A NaN command from cycle k makes the motor output non-finite at k: checking every
    10 cycles must report the same cycle and reason as checking every cycle."""
    net = constant_net({"PS.L1": 0.0}, ("command.0",), (("command.0", "PS.L1", 1.0),))
    nan = ((bad_cycle, (float("nan"), 0.0)),)
    sched = InputSchedule(nan if bad_cycle == 0 else ((0, (0.0, 0.0)), *nan))
    every = evaluate(net, FLAT, sched, 40, 0, SimConfig(check_every=1))
    block = evaluate(net, FLAT, sched, 40, 0, SimConfig(check_every=10))
    for r in (every, block):
        assert r.failed and r.reason == "diverged: non-finite motor output"
        assert r.trace.cycles == bad_cycle
    np.testing.assert_array_equal(every.trace.com, block.trace.com)


def test_divergent_state_found_at_the_same_cycle_in_blocks():
    stiff = SimConfig(body=BodyConfig(muscle_k=1e9, swing_damping=0.0), check_every=1)
    a = evaluate(tripod_cpg(), FLAT, NONE, 100, 0, stiff)
    b = evaluate(tripod_cpg(), FLAT, NONE, 100, 0, SimConfig(body=stiff.body, check_every=7))
    assert a.failed and b.failed and a.reason == b.reason
    if "warning" in a.reason:  # warning counters are read at block ends only
        assert b.trace.cycles == (a.trace.cycles // 7 + 1) * 7 - 1
    else:                      # a bad state is found at its own cycle
        assert b.trace.cycles == a.trace.cycles


def test_observer_sees_start_and_every_cycle():
    seen: list[float] = []
    r = evaluate_batch([tripod_cpg()], FLAT, NONE, 25, [0], observer=lambda d: seen.append(d.time))
    assert len(seen) == 26 and r[0].trace.cycles == 25
    np.testing.assert_allclose(np.diff(seen), 0.01)
