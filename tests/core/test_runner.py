"""The physics-free oscillation evaluator and the demo command."""

from __future__ import annotations

import json

import numpy as np

from sgoce_dist.core.experiment import parse_experiment
from sgoce_dist.core.runner import evaluate_genome, experiment_spec
from sgoce_dist.demo import main as demo_main

EXP = parse_experiment("""
[experiment]
name = "osc"
[setup]
builder = "locomotion"
[evolution]
pop_size = 10
[evaluator]
kind = "oscillation"
steps = 300
transient = 100
""")


def test_oscillation_evaluator_is_deterministic_and_named() -> None:
    spec = experiment_spec(EXP)
    assert experiment_spec(EXP) is spec  # built once per experiment
    g = spec.genome_spec.random_genome(np.random.default_rng(2))
    a, b = evaluate_genome(EXP, g, 5), evaluate_genome(EXP, g, 5)
    assert a == b and not a.failed
    assert 0.0 <= a.fitness <= 1.0
    assert {"hopf", "oscillation", "rhythm", "tripod", "ps_rs"} <= set(a.terms)
    assert all(np.isfinite(v) for v in a.terms.values())  # terms must be finite on the wire


def test_demo_runs_and_is_reproducible(tmp_path, capsys) -> None:
    args = ["--budget", "30", "--pop", "10", "--seed", "1"]
    assert demo_main([*args, "--out", str(tmp_path / "a")]) == 0
    assert demo_main([*args, "--out", str(tmp_path / "b")]) == 0
    sa = json.loads((tmp_path / "a" / "summary.json").read_text())
    sb = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert sa["digest"] == sb["digest"] and sa["evaluations"] == 40
    assert sa["first_success_event"] is None  # 30 events are far too few for a tripod
    assert set(sa["terms"]) >= {"hopf", "tripod", "success", "mu"}
    assert (tmp_path / "a" / "champion.genome").read_text().startswith("0: JP(k=6)")
    assert (tmp_path / "a" / "champion" / "motor_traces.png").stat().st_size > 1000
    out = capsys.readouterr().out
    assert "champion fitness" in out and f"history: {tmp_path / 'a' / 'history.csv'}" in out
    # the demo logs like a coordinator: every evaluation requested, told and integrated
    from sgoce_dist.coordinator.viz_records import scan

    s = scan(tmp_path / "a" / "run.mcap", want="champion")
    assert (s.requested, s.results, s.integrated) == (40, 40, 40) and not s.truncated
    assert s.wanted.result["fitness"] == sa["fitness"]
    assert demo_main([*args, "--out", str(tmp_path / "a")]) == 2   # refused: holds a run
    assert demo_main([*args, "--out", str(tmp_path / "a"), "--force"]) == 0
