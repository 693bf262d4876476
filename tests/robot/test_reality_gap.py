"""A run with a ``[robot]`` plan: chosen evaluations also go to a robot endpoint, their
robot results are logged beside the simulated ones, and the run itself is unchanged
(the same results as without a robot, evaluation for evaluation)."""

from __future__ import annotations

import pytest

from tests.coordinator.helpers import free_port, records, wait_for

pytestmark = pytest.mark.timeout(150)

EXP = """
[experiment]
name = "gap"
[setup]
builder = "locomotion"
[evolution]
pop_size = 8
budget = 10
window = 4
[evaluator]
kind = "sim"
duration_cycles = 200
noise = 0.1
"""
ROBOT = """
[robot]
send = "every"
every = 6
deadline_s = 60
[robot.evaluator]
duration_cycles = 100
noise = 0.1
"""


def evolve(procs, tmp_path, name, text, port=None):
    exp = tmp_path / f"{name}.toml"
    exp.write_text(text)
    out = tmp_path / name
    args = ["evolve", str(exp), "--workers", "1", "--out", str(out), "--quiet", "--run", name,
            "--flush-s", "0.1"]
    if port:
        args += ["--connect", f"tcp/127.0.0.1:{port}"]
    p = procs.start(args, tmp_path / f"{name}.log")
    assert p.wait(timeout=120) == 0, (tmp_path / f"{name}.log").read_text()
    return records(out / "run.mcap")


def test_robot_results_sit_beside_the_simulated_ones(procs, tmp_path):
    port = free_port()
    # lockstep: the bookkeeping is tested here, the real-time loop in test_endpoint.py
    procs.start(["robot", "--listen", f"tcp/127.0.0.1:{port}", "--run", "gap", "--id", "sect",
                 "--lockstep"], tmp_path / "robot.log")
    wait_for(lambda: "ready" in (tmp_path / "robot.log").read_text(), 30, "the robot")
    recs = evolve(procs, tmp_path, "gap", EXP + ROBOT, port)
    sims = {m["eval_id"]: m for t, m in recs if t == "/result"}
    gap = {m["eval_id"]: m for t, m in recs if t == "/robot_result"}
    assert sorted(gap) == [0, 6, 12], sorted(gap)  # of ids 0..17 (8 + 10)
    for eid, m in gap.items():
        assert m["robot"].startswith("sect.") and not m["failed"], m["reason"]
        assert m["sim"]["fitness"] == sims[eid]["fitness"]
        assert m["gap"] == pytest.approx(m["fitness"] - sims[eid]["fitness"])
        assert m["terms"]["ticks"] == 100 and "gait" in m["info"] and m["trace"]["T"] == 100
    # sgoce inspect shows them side by side
    from sgoce_dist.coordinator.cli_inspect import as_dict
    from sgoce_dist.coordinator.viz_records import scan

    rows = as_dict(scan(tmp_path / "gap" / "run.mcap"))["robot"]
    assert [(r["eval_id"], r["sim_fitness"]) for r in rows] == [
        (e, sims[e]["fitness"]) for e in (0, 6, 12)]
    # the population never saw a robot result: the same run without a robot is identical
    plain = evolve(procs, tmp_path, "plain", EXP.replace('"gap"', '"plain"'))
    assert sorted((m["eval_id"], m["fitness"]) for t, m in plain if t == "/result") == \
        sorted((e, m["fitness"]) for e, m in sims.items())
