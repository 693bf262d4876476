"""Ordered mode: the distributed run equals the in-process run bit for bit.

The same experiment, seed and window W, evaluated (a) by ``sgoce evolve`` with two
MuJoCo workers over Zenoh, requests batched per slot, and (b) in this process by the
Evolver with the simulator's batched evaluator, end in the same population digest.
"""

from __future__ import annotations

import json
import subprocess

import pytest

from sgoce_dist.config import load_experiment
from sgoce_dist.core.experiment import evolver_from_experiment
from sgoce_dist.sim.runner import evaluate_genomes

from .helpers import PY, env

pytestmark = pytest.mark.timeout(120)

EXPERIMENT = """
[experiment]
name = "equivalence"
[setup]
builder = "locomotion"
[evolution]
pop_size = 10
window = 4
[evaluator]
kind = "sim"
fitness = "locomotion"
duration_cycles = 25
noise = 0.1
"""


def in_process_digest(d: dict, seed: int, budget: int, batch: int) -> tuple[str, float]:
    ev = evolver_from_experiment(d, seed=seed, budget=budget)
    while not ev.done:
        tasks = []
        while len(tasks) < batch and (t := ev.ask()) is not None:
            tasks.append(t)
        rs = evaluate_genomes(d, [t.genome for t in tasks], [t.seed for t in tasks])
        for t, r in reversed(list(zip(tasks, rs, strict=True))):  # out of order on purpose
            ev.tell(t.eval_id, r)
    return ev.state_digest(), ev.champion()[1]


def test_distributed_ordered_run_equals_in_process(tmp_path) -> None:
    exp = tmp_path / "e.toml"
    exp.write_text(EXPERIMENT)
    out = tmp_path / "out"
    r = subprocess.run([PY, "-m", "sgoce_dist.cli", "evolve", str(exp), "--budget", "16",
                        "--seed", "5", "--workers", "2", "--depth", "3", "--quiet",
                        "--out", str(out)], env=env(), capture_output=True, timeout=110)
    assert r.returncode == 0, r.stderr.decode()[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    digest, best = in_process_digest(load_experiment(exp), seed=5, budget=16, batch=7)
    assert summary["digest"] == digest
    assert summary["best"] == best
    assert (out / "champion.genome").read_text().startswith("0: JP(k=6)")
    assert json.loads((out / "champion.network.json").read_text())["network"]["motor_names"]
    assert (out / "champion" / "raster.png").stat().st_size > 1000
    eval_json = json.loads((out / "champion" / "eval.json").read_text())
    assert summary["champion_gait"] == eval_json["gait"]  # class by relative phase
