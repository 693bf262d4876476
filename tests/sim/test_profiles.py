"""Named physics profiles in the [evaluator] table."""

from __future__ import annotations

import pytest

from sgoce_dist.core.experiment import ExperimentError
from sgoce_dist.sim.evaluate import SimConfig
from sgoce_dist.sim.profiles import PROFILES, apply_profile, profile_config
from sgoce_dist.sim.runner import plan_from_evaluator


def test_default_is_fast_and_matches_the_dataclass_defaults():
    plan = plan_from_evaluator({"fitness": "locomotion"})
    assert plan.config == SimConfig()
    assert plan.config.body.timestep == 0.005 and plan.config.substeps == 2


def test_reference_profile_is_the_2ms_setting():
    cfg = plan_from_evaluator({"profile": "reference", "noise": 0.1}).config
    assert (cfg.body.timestep, cfg.substeps, cfg.body.contact_timeconst) == (0.002, 5, 0.005)
    assert cfg.body.refsafe
    assert cfg.noise == 0.1 and cfg == profile_config("reference", noise=0.1)


@pytest.mark.parametrize("name", sorted(PROFILES))
def test_every_profile_keeps_the_10ms_cycle(name):
    assert profile_config(name).control_dt == pytest.approx(0.01)


def test_explicit_keys_override_the_profile():
    ev = apply_profile({"profile": "reference", "substeps": 10, "body": {"timestep": 0.001}})
    assert ev["substeps"] == 10 and ev["body"]["timestep"] == 0.001
    assert ev["body"]["contact_timeconst"] == 0.005 and "profile" not in ev


def test_unknown_profile_is_one_clear_error():
    with pytest.raises(ExperimentError, match="unknown physics profile 'turbo'"):
        plan_from_evaluator({"profile": "turbo"})
    with pytest.raises(ExperimentError, match=r"\[evaluator\]"):
        plan_from_evaluator({"profile": "fast", "body": {"wings": 2}})


def test_time_constant_below_the_timestep_is_refused_without_refsafe():
    with pytest.raises(ExperimentError, match="contact_timeconst .* below the timestep"):
        plan_from_evaluator({"body": {"timestep": 0.01}})
    cfg = plan_from_evaluator({"body": {"timestep": 0.01, "refsafe": True}}).config
    assert cfg.body.timestep == 0.01  # MuJoCo raises the time constants itself
