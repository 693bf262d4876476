"""replay / inspect / export on the log of a small real simulation run."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from sgoce_dist.coordinator.log import RunLog, read_log
from sgoce_dist.core.network import NetworkSpec

from .helpers import REPO, env

pytest.importorskip("mujoco")

PY = sys.executable
RERUN = Path(PY).parent / "rerun"
TINY = """
[experiment]
name = "tiny"
[setup]
builder = "locomotion"
[evolution]
pop_size = 6
radius = 2
budget = 12
seed = 1
window = 4
[evaluator]
kind = "sim"
fitness = "locomotion"
duration_cycles = 100
noise = 0.1
"""


def sgoce(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "sgoce_dist.cli", *args], capture_output=True, text=True,
                          timeout=timeout, env=env(), cwd=REPO)


@pytest.fixture(scope="module")
def run_log(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("tinyrun")
    (d / "tiny.toml").write_text(TINY)
    r = sgoce("evolve", str(d / "tiny.toml"), "--workers", "1", "--out", str(d / "out"),
              "--flush-s", "0.01", "--quiet")
    assert r.returncode == 0, r.stderr
    log = d / "out" / "run.mcap"
    results = [m for t, m, _ in read_log(log) if t == "/result"]
    assert len(results) == 18 and not all(m["failed"] for m in results), results[:2]
    return log


def verify(path: Path) -> None:
    r = subprocess.run([str(RERUN), "rrd", "verify", str(path)], capture_output=True,
                       text=True, timeout=60, env={**os.environ, "RERUN_ANALYTICS": "0"})
    assert r.returncode == 0, r.stdout + r.stderr


def png_size(path: Path) -> tuple[int, int]:
    from PIL import Image

    with Image.open(path) as im:
        im.verify()
    with Image.open(path) as im:
        return im.size


def test_replay_reproduces_every_logged_fitness(run_log, tmp_path):
    r = sgoce("replay", str(run_log), "--eval", "champion", "--png", str(tmp_path / "png"),
              "--rerun", f"save:{tmp_path / 'champ.rrd'}")
    assert r.returncode == 0, r.stderr
    assert "reproduced bit for bit" in r.stdout
    champ = int(re.search(r"eval (\d+):", r.stdout).group(1))
    best = max((m for t, m, _ in read_log(run_log) if t == "/result" and not m["failed"]),
               key=lambda m: m["fitness"])
    assert champ == best["eval_id"]
    for name in ("raster", "distance", "trajectory"):
        w, h = png_size(tmp_path / "png" / f"eval{champ}_{name}.png")
        assert 200 < w < 2000 and 100 < h < 1500
    verify(tmp_path / "champ.rrd")
    for eid in (0, 7, 17):
        r = sgoce("replay", str(run_log), "--eval", str(eid))
        assert r.returncode == 0 and "bit for bit" in r.stdout, r.stdout + r.stderr


def test_replay_reports_a_different_fitness(run_log, tmp_path):
    bad = tmp_path / "tampered.mcap"
    out = RunLog(bad)
    for t, m, ns in read_log(run_log):
        if t == "/result" and m["eval_id"] == 5:
            m = {**m, "fitness": m["fitness"] + 1e-12}
        out.write(t, m, t_ns=ns)
    out.close()
    r = sgoce("replay", str(bad), "--eval", "5")
    assert r.returncode == 3
    assert "logged:" in r.stderr and "re-simulated:" in r.stderr
    assert "library versions here" in r.stderr and "mujoco" in r.stderr
    r = sgoce("replay", str(bad), "--eval", "999")
    assert r.returncode == 2 and "no /request" in r.stderr


def cut_inside_last_results(log: Path) -> int:
    """A byte in the middle of the last chunk holding results: a log cut there keeps the
    results of the chunks before and loses the rest, the /summary with them."""
    from mcap.reader import make_reader

    with open(log, "rb") as f:
        summary = make_reader(f).get_summary()
    res = next(c.id for c in summary.channels.values() if c.topic == "/result")
    chunks = sorted((c for c in summary.chunk_indexes if res in c.message_index_offsets),
                    key=lambda c: c.chunk_start_offset)
    assert len(chunks) >= 2, "the tiny run's results fit in one chunk"
    return chunks[-1].chunk_start_offset + chunks[-1].chunk_length // 2


def test_inspect_full_and_truncated(run_log, tmp_path):
    r = sgoce("inspect", str(run_log))
    assert r.returncode == 0, r.stderr
    assert "evaluations: 18/18 done" in r.stdout and "NOTE" not in r.stdout
    assert "champions over time" in r.stdout and "workers (1)" in r.stdout
    full = json.loads(sgoce("inspect", str(run_log), "--json").stdout)
    assert full["evaluations"]["results"] == 18 and not full["truncated"]
    assert full["islands"]["0"]["results"] == 18
    data = run_log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:cut_inside_last_results(run_log)])
    r = sgoce("inspect", str(cut))
    assert r.returncode == 0, r.stderr
    assert "NOTE: no /summary" in r.stdout
    part = json.loads(sgoce("inspect", str(cut), "--json").stdout)
    assert part["truncated"] and 0 < part["evaluations"]["results"] < 18
    r = sgoce("inspect", str(run_log), "--rerun", f"save:{tmp_path / 'run.rrd'}")
    assert r.returncode == 0, r.stderr
    verify(tmp_path / "run.rrd")


def test_export_files_parse_back(run_log, tmp_path):
    out = tmp_path / "exp"
    r = sgoce("export", str(run_log), "--eval", "champion", "--out", str(out))
    assert r.returncode == 0, r.stderr
    net = NetworkSpec.from_wire(json.loads((out / "network.json").read_text()))
    dot = (out / "network.dot").read_text()
    assert dot.startswith("digraph") and dot.rstrip().endswith("}")
    nodes = re.findall(r"^\s+([ns]\d+) \[", dot, re.M)
    edges = re.findall(r"^\s+[ns]\d+ -> [ns]\d+ ", dot, re.M)
    assert len(nodes) == net.n_neurons + net.n_inputs
    assert len(edges) == net.n_connections
    text = (out / "genome.txt").read_text()
    from sgoce_dist.core.grammar import parse_genome
    from sgoce_dist.core.tree import Genome

    wire = json.loads((out / "genome.json").read_text())
    assert parse_genome(text.strip()).to_text() == Genome.from_wire(wire).to_text()
    meta = json.loads((out / "eval.json").read_text())
    assert meta["identical"] is True and meta["resim_fitness"] == meta["logged_fitness"]
    from sgoce_dist.sim.gait import GAIT_CLASSES

    g = meta["gait"]
    assert g["class"] in GAIT_CLASSES and sorted(g["steps"]) == sorted(g["phases"])
    assert len(g["steps"]) == 6 and 0.0 <= g["stable_fraction"] <= 1.0
    for name in ("raster", "distance", "trajectory"):
        w, h = png_size(out / f"{name}.png")
        assert 200 < w < 2000 and 100 < h < 1500
