"""Incremental pipelines: stages seeded with the previous champion, continued at any stage."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sgoce_dist.coordinator.log import read_log

from .helpers import REPO, env

pytest.importorskip("mujoco")

PY = sys.executable
CPG = """
[experiment]
name = "cpg"
[setup]
builder = "locomotion"
[evolution]
pop_size = 8
radius = 2
window = 4
[evaluator]
kind = "oscillation"
steps = 200
dt = 0.05
transient = 40
noise = 0.3
"""
WALK = """
[experiment]
name = "walk"
[setup]
builder = "locomotion"
[evolution]
pop_size = 6
radius = 2
window = 4
[evaluator]
kind = "sim"
fitness = "locomotion"
duration_cycles = 60
noise = 0.1
stability = 1.0
"""


def pipeline(d: Path, walk_budget: int) -> Path:
    (d / "cpg.toml").write_text(CPG)
    (d / "walk.toml").write_text(WALK)
    p = d / "pipe.toml"
    p.write_text(f"""[experiment]
name = "tiny-pipeline"
[[stage]]
name = "cpg"
experiment = "cpg.toml"
budget = 24
[[stage]]
name = "walk"
experiment = "walk.toml"
budget = {walk_budget}
init = "previous"
""")
    return p


def sgoce(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "sgoce_dist.cli", *args], capture_output=True, text=True,
                          timeout=timeout, env=env(), cwd=REPO)


def summary(d: Path) -> dict:
    return json.loads((d / "summary.json").read_text())


def test_stages_run_in_order_each_seeded_with_the_previous_champion(tmp_path):
    p, out = pipeline(tmp_path, 12), tmp_path / "out"
    r = sgoce("evolve", str(p), "--seed", "3", "--out", str(out), "--workers", "1",
              "--quiet", "--no-figures")
    assert r.returncode == 0, r.stderr
    plan = json.loads((out / "pipeline.json").read_text())
    assert [s["name"] for s in plan["stages"]] == ["cpg", "walk"] and plan["seed"] == 3
    assert summary(out / "1-cpg")["done"] and summary(out / "2-walk")["done"]
    champ = (out / "1-cpg" / "champion.genome").read_text()
    header = next(m for t, m, _ in read_log(out / "2-walk" / "run.mcap") if t == "/run")
    assert header["experiment"]["evolution"]["initial_genomes"] == [champ]
    assert header["seed"] == 3 and header["budget"] == 12
    first = next(m for t, m, _ in read_log(out / "2-walk" / "run.mcap")
                 if t == "/request" and m["eval_id"] == 0)
    from sgoce_dist.core.grammar import parse_genome
    from sgoce_dist.core.tree import Genome

    assert Genome.from_wire(first["genome"]).to_text() == parse_genome(champ).to_text()
    again = sgoce("evolve", str(p), "--seed", "3", "--out", str(out), "--workers", "1",
                  "--quiet", "--no-figures")
    assert again.returncode == 0 and again.stderr.count("done, skipped") == 2, again.stderr
    other = sgoce("evolve", str(p), "--seed", "4", "--out", str(out), "--quiet")
    assert other.returncode == 2 and "holds another pipeline" in other.stderr


def test_interrupted_second_stage_resumes_to_the_uninterrupted_state(tmp_path):
    p = pipeline(tmp_path, 160)
    clean = tmp_path / "clean"
    r = sgoce("evolve", str(p), "--seed", "5", "--out", str(clean), "--workers", "1",
              "--quiet", "--no-figures", timeout=300)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "cut"
    proc = subprocess.Popen([PY, "-m", "sgoce_dist.cli", "evolve", str(p), "--seed", "5",
                             "--out", str(out), "--workers", "1", "--quiet", "--no-figures",
                             "--flush-s", "0.05"], env=env(), cwd=REPO,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    log = out / "2-walk" / "run.mcap"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:  # wait for stage 2 to have logged some results
        if log.exists() and sum(t == "/result" for t, _, _ in read_log(log)) >= 20:
            break
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=60) == 130
    assert summary(out / "1-cpg")["done"] and not (out / "2-walk" / "summary.json").exists()
    r = sgoce("resume", str(out), "--workers", "1", "--quiet", "--no-figures", timeout=300)
    assert r.returncode == 0, r.stderr
    assert "stage 1/2 (cpg): done, skipped" in r.stderr and "resuming" in r.stderr
    assert summary(out / "2-walk")["digest"] == summary(clean / "2-walk")["digest"]


def test_per_run_options_and_bad_stages_are_one_clear_error(tmp_path):
    p = pipeline(tmp_path, 12)
    r = sgoce("evolve", str(p), "--budget", "5", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "--budget cannot be used with a pipeline" in r.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text('[[stage]]\nname = "a"\nexperiment = "cpg.toml"\ninit = "previous"\n')
    r = sgoce("evolve", str(bad), "--out", str(tmp_path / "o2"))
    assert r.returncode == 2 and "init must be" in r.stderr and "Traceback" not in r.stderr
    r = sgoce("resume", str(tmp_path))
    assert r.returncode == 2 and "without pipeline.json" in r.stderr


def test_init_count_seeds_the_best_distinct_genomes_and_set_overrides_a_stage(tmp_path):
    p = pipeline(tmp_path, 6)
    p.write_text(p.read_text() + 'init_count = 3\n[stage.set.evaluator]\nbody_model = "slung"\n'
                 "[stage.set.evolution]\npop_size = 5\n")
    out = tmp_path / "out"
    r = sgoce("evolve", str(p), "--seed", "2", "--out", str(out), "--workers", "1",
              "--quiet", "--no-figures")
    assert r.returncode == 0, r.stderr
    pop = json.loads((out / "1-cpg" / "population.json").read_text())["individuals"]
    assert len(pop) == 8  # the cpg stage's pop_size
    fits = [row["fitness"] for row in pop]
    assert fits == sorted(fits, reverse=True)
    champ = (out / "1-cpg" / "champion.genome").read_text()
    distinct = [champ]
    for row in pop:
        if row["genome"].strip() not in {t.strip() for t in distinct}:
            distinct.append(row["genome"] + "\n")
    header = next(m for t, m, _ in read_log(out / "2-walk" / "run.mcap") if t == "/run")
    assert header["experiment"]["evolution"]["initial_genomes"] == distinct[:3]
    assert header["experiment"]["evaluator"]["body_model"] == "slung"
    assert header["experiment"]["evolution"]["pop_size"] == 5
    bad = tmp_path / "bad.toml"
    bad.write_text('[[stage]]\nname = "a"\nexperiment = "cpg.toml"\ninit_count = 2\n')
    r = sgoce("evolve", str(bad), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "init_count needs init" in r.stderr


def test_a_stage_of_budget_zero_only_selects_among_its_initial_population(tmp_path):
    p, out = pipeline(tmp_path, 0), tmp_path / "out"
    r = sgoce("evolve", str(p), "--seed", "2", "--out", str(out), "--workers", "1",
              "--quiet", "--no-figures")
    assert r.returncode == 0, r.stderr
    s = summary(out / "2-walk")
    pop = json.loads((out / "pipeline.json").read_text())["stages"][1]["experiment"]
    n0 = pop["evolution"]["pop_size"]
    assert s["done"] and s["budget"] == 0 and s["integrated"] == n0
    bad = tmp_path / "neg.toml"
    bad.write_text(p.read_text().replace("budget = 0", "budget = -1"))
    r = sgoce("evolve", str(bad), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "budget must be an integer >= 0, got -1" in r.stderr
