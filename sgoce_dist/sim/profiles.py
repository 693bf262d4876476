"""Named physics profiles: how finely the SWAN body is simulated.

An experiment picks one with ``[evaluator] profile = "<name>"`` (default ``fast``); an
explicit ``substeps`` or ``body.<field>`` key in the same table still overrides it.

* ``fast`` (the default of :class:`~sgoce_dist.sim.model.BodyConfig` and
  :class:`~sgoce_dist.sim.evaluate.SimConfig`): 5 ms physics steps, 2 per 10 ms cycle,
  with the reference's 5 ms contact and joint-limit ``solref`` time constants (MuJoCo's
  ``refsafe`` floor of two timesteps, which would soften them to 10 ms, is off), and the
  constraint solver started cold (no warmstart: same converged forces, ~5-10 % faster).
* ``fine``: 3.33 ms steps, 3 per cycle, 5 ms time constants (closer to the reference,
  1.5x its speed instead of 2.2x).
* ``reference``: 2 ms steps, 5 per cycle, 5 ms time constants: the settings every
  figure before the throughput work was measured with, kept so that any figure can be
  re-measured against them (``bench/bench_fidelity.py`` compares profiles on a panel).

``docs/results.md`` (throughput) has the profile of an evaluation and the measured
effect of each setting on speed and on selection.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

PROFILES: dict[str, dict[str, Any]] = {
    "fast": {"substeps": 2, "body": {"timestep": 0.005, "contact_timeconst": 0.005,
                                     "limit_timeconst": 0.005, "refsafe": False,
                                     "warmstart": False}},
    "fine": {"substeps": 3, "body": {"timestep": 0.01 / 3, "contact_timeconst": 0.005,
                                     "limit_timeconst": 0.005, "refsafe": False,
                                     "warmstart": False}},
    "reference": {"substeps": 5, "body": {"timestep": 0.002, "contact_timeconst": 0.005,
                                          "limit_timeconst": 0.005, "refsafe": True,
                                          "warmstart": True}},
}
DEFAULT_PROFILE = "fast"

# Body models: which animat is simulated (``[evaluator] body_model``), independent of how
# finely (the profile). ``upright`` is :class:`~sgoce_dist.sim.model.BodyConfig`'s
# defaults: hips at the torso's centre, torso 8.7 cm above the ground, feet raised at
# most 3.3 cm, so with every foot raised the torso still stands on them. ``slung``: the
# hips 5.7 cm above the torso's centre, the torso hanging 3.0 cm above the ground, and a
# fully raised foot (u = 1) 4.0 cm up: a raised foot bears no weight, and a torso left
# without support drops onto the ground and must be pushed back up by the DOWN muscles
# (the walking it allows is unchanged: docs/sim.md, body models).
_SLUNG_HIP = 0.112 - 0.025 - 0.030   # leg + foot radius - half torso height - clearance
BODY_MODELS: dict[str, dict[str, Any]] = {
    "upright": {},
    "slung": {"hip_z": _SLUNG_HIP, "start_height": 0.115 - _SLUNG_HIP,
              "foot_travel": 0.045, "up_reach": 0.07},
}
DEFAULT_BODY_MODEL = "upright"


def apply_profile(evaluator: Mapping[str, Any]) -> dict[str, Any]:
    """The ``[evaluator]`` table with its profile's and body model's settings filled in
    (explicit keys win).

    Raises ValueError on an unknown profile or body model name.
    """
    name = evaluator.get("profile", DEFAULT_PROFILE)
    if name not in PROFILES:
        raise ValueError(f"unknown physics profile {name!r}; known: {sorted(PROFILES)}")
    model = evaluator.get("body_model", DEFAULT_BODY_MODEL)
    if model not in BODY_MODELS:
        raise ValueError(f"unknown body model {model!r}; known: {sorted(BODY_MODELS)}")
    prof = PROFILES[name]
    out = {k: v for k, v in evaluator.items() if k not in ("profile", "body_model")}
    out.setdefault("substeps", prof["substeps"])
    body = {**prof["body"], **BODY_MODELS[model]}
    body.update(out.get("body", {}))
    out["body"] = body
    return out


def profile_config(name: str, body_model: str = DEFAULT_BODY_MODEL, **sim: Any):
    """The :class:`~sgoce_dist.sim.evaluate.SimConfig` of a profile and body model
    (``sim`` overrides)."""
    from sgoce_dist.sim.evaluate import SimConfig
    from sgoce_dist.sim.model import BodyConfig

    ev = apply_profile({"profile": name, "body_model": body_model})
    body = dataclasses.replace(BodyConfig(), **ev["body"])
    return SimConfig(body=body, **{"substeps": ev["substeps"], **sim})
