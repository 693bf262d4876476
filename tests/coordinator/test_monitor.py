"""The Rerun monitor: driven by a real Evolver in-process, saved recordings verify, and the
coordinator side never imports the simulator."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from sgoce_dist.coordinator.log import RunLog, read_log
from sgoce_dist.coordinator.monitor import Monitor
from sgoce_dist.coordinator.teelog import TeeLog, feed_log
from sgoce_dist.coordinator.viz_rerun import SinkError, parse_sink
from sgoce_dist.core.evolve import EvalResult
from sgoce_dist.core.experiment import validate_experiment
from sgoce_dist.worker.evaluators import make_evaluator

REPO = Path(__file__).resolve().parents[2]
RERUN = Path(sys.executable).parent / "rerun"

NULL_EXP = validate_experiment({
    "experiment": {"name": "mon-null"}, "setup": {"builder": "locomotion"},
    "evolution": {"pop_size": 10, "n_islands": 2, "migration_interval": 5, "n_migrants": 1},
    "evaluator": {"kind": "null", "nan_fraction": 0.1},
})
SIM_EXP = validate_experiment({
    "experiment": {"name": "mon-sim"}, "setup": {"builder": "locomotion"},
    "evolution": {"pop_size": 5, "radius": 2},
    "evaluator": {"kind": "sim", "fitness": "locomotion", "duration_cycles": 60},
})


def verify(path: Path) -> None:
    r = subprocess.run([str(RERUN), "rrd", "verify", str(path)], capture_output=True,
                       text=True, timeout=60, env={**os.environ, "RERUN_ANALYTICS": "0"})
    assert r.returncode == 0, r.stdout + r.stderr
    assert "trailing bytes" not in r.stderr, r.stderr


def evolver_for(exp: dict, budget: int, window: int = 3):
    from sgoce_dist.coordinator.evolver import make_evolver  # the coordinator's factory

    return make_evolver(exp, seed=3, budget=budget, window=window)[0]


def drive(out, exp: dict, budget: int, worker: str = "w0") -> object:
    """Run an Evolver in-process, writing the records the coordinator writes to ``out``."""
    ev = evolver_for(exp, budget)
    evaluate = make_evaluator(exp)
    out.write("/run", {"run": exp["experiment"]["name"], "coordinator": "c0",
                       "experiment": exp, "config_hash": "h", "seed": 3, "budget": budget,
                       "mode": "ordered", "window": 3})
    out.write("/worker", {"worker": worker, "event": "joined", "kind": "sim", "slots": 1})
    while not ev.done:
        batch = []
        while (t := ev.ask()) is not None:
            out.write("/request", {"eval_id": t.eval_id, "attempt": 0, "island": t.island,
                                   "seed": t.seed, "worker": "", "genome": t.genome.to_wire(),
                                   "new": True})
            batch.append(t)
        events = []
        for t in batch:
            r = evaluate(t.genome, t.seed)
            out.write("/result", {"eval_id": t.eval_id, "attempt": 1, "worker": worker,
                                  "island": t.island, **r})
            events += ev.tell(t.eval_id, EvalResult(r["fitness"], r["terms"], r["failed"],
                                                    r["reason"]))
        if events:
            out.write("/event", {"events": events})
    out.write("/summary", {"integrated": ev.integrated, "failures": 0, "rejections": {},
                           "dropped": 0, "champion_fitness": ev.champion()[1], "done": True})
    return ev


def test_sink_specs():
    assert parse_sink("save:x.rrd") == ("save", "x.rrd")
    assert parse_sink("grpc")[1].startswith("rerun+http://127.0.0.1:")
    assert parse_sink("serve") == ("serve", ("127.0.0.1", 9876))  # loopback by default
    assert parse_sink("serve:9001") == ("serve", ("127.0.0.1", 9001))
    assert parse_sink("serve:0.0.0.0:9002") == ("serve", ("0.0.0.0", 9002))
    for bad in ("save:", "nonsense", "serve:host:port"):
        with pytest.raises(SinkError):
            parse_sink(bad)


def test_monitor_mirrors_the_evolver_and_saves_a_valid_recording(tmp_path):
    rrd = tmp_path / "null.rrd"
    mon = Monitor(f"save:{rrd}", interval_s=0.0)
    ev = drive(mon, NULL_EXP, budget=60)
    mon.close()
    assert mon.integrated == ev.integrated == 80
    for ring, mirror in zip(ev.rings, mon.rings, strict=True):
        assert np.array_equal(np.asarray(ring.fitness, float), mirror)
    assert mon.champion["eval_id"] == ev.snapshot()["champion"]["eval_id"]
    assert mon.workers["w0"].results == 80 and mon.workers["w0"].failed > 0  # NaN -> failed
    assert mon.resim_results == []  # null evaluator: nothing to re-simulate
    verify(rrd)


def test_monitor_resimulates_champions_bit_identically(tmp_path):
    pytest.importorskip("mujoco")
    rrd = tmp_path / "sim.rrd"
    log = RunLog(tmp_path / "run.mcap")
    mon = Monitor(f"save:{rrd}", interval_s=0.0)
    tee = TeeLog(log, mon)
    ev = drive(tee, SIM_EXP, budget=6)
    tee.close()  # closes the log and the monitor (waits for the last re-simulation)
    assert mon.resim_results, "no champion was re-simulated"
    assert all(r["identical"] for r in mon.resim_results), mon.resim_results
    assert mon.resim_results[-1]["eval_id"] == ev.snapshot()["champion"]["eval_id"]
    assert sum(1 for t, _m, _ in read_log(tmp_path / "run.mcap") if t == "/result") == 11
    verify(rrd)


def _run_blocked(tmp_path: Path, script: str, fake_mujoco: bool = False) -> dict:
    """Run ``script`` in a fresh interpreter whose ``mujoco`` import is blocked."""
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    path = [str(REPO)]
    if fake_mujoco:  # no MuJoCo for any process, the re-simulation child included
        fake = tmp_path / "nomujoco"
        fake.mkdir()
        (fake / "mujoco.py").write_text("raise ImportError('no MuJoCo on this machine (test)')")
        path.insert(0, str(fake))
    env["PYTHONPATH"] = os.pathsep.join(path)
    pre = "import sys\nsys.modules['mujoco'] = None  # any import of mujoco fails\n"
    post = textwrap.dedent("""
        assert 'sgoce_dist.sim' not in sys.modules, 'the coordinator side imported sim'
        assert sys.modules.get('mujoco') is None
        """)
    r = subprocess.run([sys.executable, "-c", pre + textwrap.dedent(script) + post],
                       capture_output=True, text=True, timeout=120, env=env, cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_monitor_path_without_mujoco(tmp_path):
    pytest.importorskip("mujoco")
    log = RunLog(tmp_path / "run.mcap")
    drive(log, SIM_EXP, budget=4)  # a real sim run's records (this process has MuJoCo)
    log.close()
    script = f"""
        import json
        from sgoce_dist.coordinator.monitor import Monitor
        from sgoce_dist.coordinator.teelog import feed_log
        mon = Monitor("save:{tmp_path / 'blocked.rrd'}", interval_s=0.0)
        feed_log(mon, "{tmp_path / 'run.mcap'}")
        mon.close()
        print(json.dumps({{"checks": mon.resim_results, "enabled": mon.resim_enabled}}))
        """
    # the coordinator process cannot import mujoco; its re-simulation child can
    out = _run_blocked(tmp_path, script)
    assert out["checks"] and all(c["identical"] for c in out["checks"])
    verify(tmp_path / "blocked.rrd")
    # no MuJoCo anywhere: the champion body/raster are skipped, the rest still works
    script2 = script.replace("blocked.rrd", "nomujoco.rrd")
    out = _run_blocked(tmp_path, script2, fake_mujoco=True)
    assert out == {"checks": [], "enabled": False}
    verify(tmp_path / "nomujoco.rrd")


def test_post_hoc_view_equals_live_mirror(tmp_path):
    log = RunLog(tmp_path / "run.mcap")
    live = Monitor("memory", interval_s=0.0)
    drive(TeeLog(log, live), NULL_EXP, budget=30)
    log.close()
    live.close()
    later = Monitor("memory", interval_s=0.0)
    feed_log(later, str(tmp_path / "run.mcap"))
    later.close()
    assert later.integrated == live.integrated
    assert all(np.array_equal(a, b) for a, b in zip(later.rings, live.rings, strict=True))
    assert later.champion["eval_id"] == live.champion["eval_id"]


def test_a_copied_prefix_reaches_the_monitor_decoded_and_the_log_as_is(tmp_path):
    """A resumed run copies its old log's records (some still msgpack bytes) through the
    tee: the monitor ends as one fed the old log, the new log holds the same records."""
    log = RunLog(tmp_path / "run.mcap")
    live = Monitor("memory", interval_s=0.0)
    drive(TeeLog(log, live), NULL_EXP, budget=30)
    log.close()
    live.close()
    records = list(read_log(tmp_path / "run.mcap", raw=("/request", "/event")))
    assert any(isinstance(m, bytes) for _t, m, _ in records)
    copied = Monitor("memory", interval_s=0.0)
    tee = TeeLog(RunLog(tmp_path / "copy.mcap"), copied)
    tee.copy(records)
    tee.publish()
    tee.close()
    assert copied.integrated == live.integrated
    assert all(np.array_equal(a, b) for a, b in zip(copied.rings, live.rings, strict=True))
    assert copied.champion["eval_id"] == live.champion["eval_id"]
    assert list(read_log(tmp_path / "copy.mcap")) == list(read_log(tmp_path / "run.mcap"))


def test_monitor_errors_never_reach_the_coordinator(tmp_path):
    log = RunLog(tmp_path / "run.mcap")
    mon = Monitor("memory", interval_s=0.0)
    tee = TeeLog(log, mon)
    tee.write("/run", {"run": "x", "experiment": NULL_EXP, "config_hash": "h", "seed": 0,
                       "budget": 1})
    tee.write("/event", {"events": [{"type": "init"}]})  # malformed: no eval_id
    assert mon.failed
    tee.write("/result", {"eval_id": 0, "attempt": 1, "fitness": 0.5, "failed": False})
    tee.close()
    assert [t for t, _m, _ in read_log(tmp_path / "run.mcap")] == ["/run", "/event",
                                                                   "/result"]


def test_serve_binds_loopback(tmp_path):
    import socket

    from sgoce_dist.coordinator.viz_rerun import Sink

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    sink = Sink(f"serve:{port}", recording_id="t")
    try:
        assert sink.url == f"rerun+http://127.0.0.1:{port}/proxy"
        ss = subprocess.run(["ss", "-ltnH", f"sport = :{port}"], capture_output=True,
                            text=True)
        if ss.returncode == 0 and ss.stdout.strip():
            assert all("127.0.0.1:" in line for line in ss.stdout.strip().splitlines()), \
                ss.stdout
        import rerun as rr

        sink.rec.log("x", rr.Scalars([1.0]))
    finally:
        sink.close()
    assert sink.server.poll() is not None
    # the rerun binary the wrapper started is gone too (nothing left in its group)
    left = subprocess.run(["pgrep", "-g", str(sink.server.pid)], capture_output=True,
                          text=True).stdout.split()
    assert not left, left


def test_evolve_with_rerun_and_mujoco_blocked_in_the_coordinator(tmp_path):
    """The real coordinator (``sgoce evolve --rerun save:``) with ``import mujoco`` failing
    in its process; its local sim workers and the re-simulation child have MuJoCo."""
    pytest.importorskip("mujoco")
    exp = tmp_path / "tiny.toml"
    exp.write_text(textwrap.dedent("""
        [experiment]
        name = "tiny-live"
        [setup]
        builder = "locomotion"
        [evolution]
        pop_size = 5
        radius = 2
        budget = 6
        window = 3
        [evaluator]
        kind = "sim"
        duration_cycles = 60
        """))
    out, rrd = tmp_path / "out", tmp_path / "live.rrd"
    script = f"""
        import json
        from sgoce_dist.cli import main
        rc = main(["evolve", "{exp}", "--workers", "1", "--out", "{out}", "--quiet",
                   "--rerun", "save:{rrd}"])
        print(json.dumps({{"rc": rc}}))
        """
    assert _run_blocked(tmp_path, script) == {"rc": 0}
    verify(rrd)
    assert sum(1 for t, _m, _ in read_log(out / "run.mcap") if t == "/result") == 11
