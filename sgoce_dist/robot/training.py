"""Evolving for SECT: the ``sect`` evaluator, a trial in sim-sect's training world.

``[evaluator] kind = "sect"`` runs exactly the robot endpoint's trial (``robot/trial.py``:
the same mapping, limiter and network) on :data:`~sgoce_dist.robot.simsect.TRAINING`,
the clean model, in lockstep: no wall clock, no process, as fast as the CPU goes, and a
pure function of (genome, seed). Its keys are those of a ``robot`` evaluator. The
champion then goes to a robot endpoint (``sgoce robot``, whose default sim-sect world has
the robot's latency, noise, backlash, friction and mass) to measure the reality gap.
"""

from __future__ import annotations

from typing import Any

from ..core.tree import Genome
from .position import GroundTruth
from .safety import EStop, Limiter
from .simsect import TRAINING, lockstep
from .trial import Guard, InlineNet, TrialConfig, run_trial


def evaluate_genome(experiment: dict, genome: Genome, seed: int) -> dict[str, Any]:
    """One lockstep trial: fitness = forward distance (m), with the trial's terms."""
    cfg = TrialConfig.from_evaluator(experiment.get("evaluator") or {}, kind="sect")
    drv = lockstep(TRAINING, seed=seed, period_s=cfg.period_s)
    guard = Guard(Limiter(drv.calibration, cfg.period_s), EStop())
    r = run_trial(drv, InlineNet(), experiment, genome.to_wire(), seed, cfg, GroundTruth(drv),
                  guard, realtime=False)
    terms = {k: v for k, v in r["terms"].items()
             if k not in ("jitter_rms_ms", "jitter_max_ms", "missed_deadlines", "loop_ms_max",
                          "late_network")}
    if not r["failed"]:
        terms["tripod"] = float(r.get("gait") == "tripod")
    return {"fitness": r["fitness"], "terms": terms, "failed": r["failed"],
            "reason": r["reason"]}
