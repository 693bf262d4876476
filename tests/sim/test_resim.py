"""Re-simulation with pose recording: bit-identical to the worker's evaluation."""

from __future__ import annotations

import math
import struct
import subprocess
import sys

import msgpack
import numpy as np
import pytest

from sgoce_dist.core.experiment import build_experiment, validate_experiment
from sgoce_dist.core.tree import Genome

pytest.importorskip("mujoco")

from sgoce_dist.sim import resim  # noqa: E402
from sgoce_dist.sim.runner import evaluate_genome, simulate_genomes  # noqa: E402
from sgoce_dist.worker.evaluators import make_evaluator  # noqa: E402

EXP = validate_experiment({
    "experiment": {"name": "resim"},
    "setup": {"builder": "locomotion"},
    "evolution": {"pop_size": 4},
    "evaluator": {"kind": "sim", "fitness": "locomotion", "duration_cycles": 80,
                  "noise": 0.1},
})


def bits(x: float) -> bytes:
    return struct.pack("<d", x)


def genomes(n: int, seed: int = 0) -> list[Genome]:
    spec = build_experiment(EXP)
    rng = np.random.default_rng(seed)
    return [spec.template.genome({i: g.generate(rng) for i, g in spec.template.evolved})
            for _ in range(n)]


def test_fitness_is_bit_identical_to_the_worker_and_poses_are_recorded():
    worker = make_evaluator(EXP)
    for k, g in enumerate(genomes(3)):
        r = resim.resimulate(EXP, g.to_wire(), 100 + k)
        w = worker(g.to_wire(), 100 + k)
        assert bits(r["fitness"]) == bits(w["fitness"])
        assert r["terms"] == w["terms"] and r["failed"] == w["failed"]
        e = r["envs"][0]
        assert e["trace"]["T"] == 80 and e["poses"]["n"] == 81  # start + one per cycle
        pos = np.frombuffer(e["poses"]["torso_pos"], "<f8").reshape(-1, 3)
        assert np.all(np.isfinite(pos)) and abs(pos[0, 2] - 0.115) < 1e-9
        com = np.frombuffer(e["trace"]["com"], "<f8").reshape(-1, 3)
        plain = simulate_genomes(EXP, [g], [100 + k])[0][0].trace
        assert np.array_equal(com, plain.com)  # recording changed nothing
        assert e["poses"]["n"] - 1 == plain.cycles
        msgpack.packb(r, use_bin_type=True)  # msgpack-able as it is


def test_without_poses_same_numbers():
    g = genomes(1, seed=5)[0]
    a = resim.resimulate(EXP, g, 7, poses=True)
    b = resim.resimulate(EXP, g, 7, poses=False)
    assert bits(a["fitness"]) == bits(b["fitness"]) == bits(evaluate_genome(EXP, g, 7).fitness)
    assert "poses" not in b["envs"][0]


def test_repeats_match_the_worker_and_trace_each_noise_seed():
    """With ``repeats``, the re-simulation scores as the worker does and has one trace per
    repeat; the first is the plain simulation on the seed itself."""
    exp = validate_experiment({**EXP, "evaluator": {**EXP["evaluator"], "repeats": 2,
                                                    "repeat_score": "min"}})
    g = genomes(1, seed=3)[0]
    r = resim.resimulate(exp, g.to_wire(), 21, poses=True)
    w = make_evaluator(exp)(g.to_wire(), 21)
    assert bits(r["fitness"]) == bits(w["fitness"]) and r["terms"] == w["terms"]
    assert len(r["envs"]) == 2 and all(e["poses"]["n"] == 81 for e in r["envs"])
    plain = resim.resimulate(EXP, g.to_wire(), 21, poses=False)
    assert r["envs"][0]["trace"] == plain["envs"][0]["trace"]
    assert r["fitness"] == min(e["total"] for e in r["envs"])


def test_failed_evaluation_matches_the_worker():
    bad = Genome(genomes(1)[0].subprograms[:1])  # one subprogram: development refuses it
    r = resim.resimulate(EXP, bad.to_wire(), 1)
    w = make_evaluator(EXP)(bad.to_wire(), 1)
    assert r["failed"] and r["fitness"] == -math.inf
    assert (r["fitness"], r["failed"], r["reason"]) == (w["fitness"], w["failed"], w["reason"])


def test_child_process_protocol():
    g = genomes(1, seed=2)[0]
    req = msgpack.packb({"key": 9, "experiment": EXP, "genome": g.to_wire(), "seed": 3},
                        use_bin_type=True) + msgpack.packb(None)
    out = subprocess.run([sys.executable, "-m", "sgoce_dist.tools.viz_child"],
                         input=req, capture_output=True, timeout=60, check=True).stdout
    replies = list(msgpack.Unpacker(__import__("io").BytesIO(out), raw=False,
                                    strict_map_key=False))
    assert len(replies) == 1 and replies[0]["key"] == 9
    assert bits(replies[0]["result"]["fitness"]) == bits(evaluate_genome(EXP, g, 3).fitness)
