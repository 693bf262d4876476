"""``docs/experiments.md`` is generated from the code and must be up to date."""

from __future__ import annotations

from pathlib import Path

from sgoce_dist.tools.experiment_keys import generate

REPO = Path(__file__).resolve().parents[2]


def test_the_committed_reference_is_what_the_code_says():
    committed = (REPO / "docs" / "experiments.md").read_text()
    assert committed == generate(), (
        "docs/experiments.md is out of date: run "
        "`python -m sgoce_dist.tools.experiment_keys > docs/experiments.md`")


def test_every_key_the_evaluators_and_the_ea_accept_is_documented():
    from sgoce_dist.core.eatypes import EAConfig
    from sgoce_dist.core.runner import _OSC_KEYS
    from sgoce_dist.sim.evaluate import SimConfig
    from sgoce_dist.sim.fitness import FitnessSpec
    from sgoce_dist.sim.model import BodyConfig
    from sgoce_dist.sim.runner import _OWN

    text = generate()
    keys = (set(EAConfig.__dataclass_fields__) | set(_OSC_KEYS) | set(_OWN) - {"kind"}
            | set(SimConfig.__dataclass_fields__) - {"body"}
            | set(FitnessSpec.__dataclass_fields__) - {"name"}
            | set(BodyConfig.__dataclass_fields__))
    missing = sorted(k for k in keys if f"| `{k}` |" not in text)
    assert not missing, missing
