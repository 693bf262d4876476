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


def test_body_model_presets_and_their_overrides():
    from sgoce_dist.sim.profiles import BODY_MODELS

    assert plan_from_evaluator({}).config.body == plan_from_evaluator(
        {"body_model": "upright"}).config.body
    slung = plan_from_evaluator({"body_model": "slung", "profile": "reference"}).config
    assert slung.body.hip_z == BODY_MODELS["slung"]["hip_z"] > 0
    assert slung.body.timestep == 0.002  # the profile still applies
    own = plan_from_evaluator({"body_model": "slung", "body": {"foot_travel": 0.05}}).config
    assert own.body.foot_travel == 0.05 and own.body.hip_z == slung.body.hip_z
    assert profile_config("fast", "slung") == plan_from_evaluator({"body_model": "slung"}).config
    with pytest.raises(ExperimentError, match="unknown body model 'tall'"):
        plan_from_evaluator({"body_model": "tall"})
