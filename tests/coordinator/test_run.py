"""End-to-end runs: the embedded default, the log format, injected garbage."""

from __future__ import annotations

import csv
import json
import math
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import msgpack
import pytest
import zenoh

from sgoce_dist import protocol as P
from sgoce_dist.coordinator.log import read_log

from .helpers import (
    PY,
    check_complete,
    count_results,
    env,
    free_port,
    label,
    records,
    wait_for,
    write_experiment,
)

pytestmark = pytest.mark.timeout(60)


def test_a_run_with_reevaluation_logs_means_and_names_its_champion(tmp_path):
    """Through the runtime: re-evaluations are logged, the champion is a re-evaluated
    individual, and the log's reader (``--eval champion``) names the evaluation that made
    it champion, with the fitness champion.json has."""
    from sgoce_dist.coordinator.viz_records import scan

    exp = write_experiment(tmp_path / "e.toml", kind="null", pop=8)
    out = tmp_path / "out"
    r = subprocess.run([PY, "-m", "sgoce_dist.cli", "evolve", str(exp), "--budget", "120",
                        "--workers", "1", "--out", str(out), "--seed", "2", "--run",
                        f"t-re-{os.getpid()}", "--set", "evolution.reevaluate=0.3",
                        "--set", "evolution.window=4",   # few slots replaced meanwhile
                        "--no-figures"], env=env(), capture_output=True, timeout=60)
    assert r.returncode == 0, r.stderr.decode()
    assert "champion fitness" in r.stderr.decode() and "mean of" in r.stderr.decode()
    check_complete(out / "run.mcap", 128)
    champ = json.loads((out / "champion.json").read_text())
    assert champ["evaluations"] >= 2
    evs = [e for t, m in records(out / "run.mcap") if t == "/event" for e in m["events"]]
    reevals = {e["eval_id"]: e for e in evs if e["type"] == "reeval" and not e["stale"]}
    stale = [e for e in evs if e["type"] == "reeval" and e["stale"]]
    assert 15 < len(reevals) + len(stale) < 60 and len(stale) < len(reevals)  # ~0.3 of 120
    results = {m["eval_id"]: m["fitness"] for t, m in records(out / "run.mcap")
               if t == "/result"}
    for k, e in reevals.items():   # each folds its logged result into a mean of >= 2
        assert e["sample"] == results[k] and e["evaluations"] >= 2
    s = scan(out / "run.mcap", want="champion")
    assert s.wanted.eval_id in reevals and s.wanted.result is not None
    assert s.champion["fitness"] == champ["fitness"]
    pop = json.loads((out / "population.json").read_text())["individuals"]
    assert max(i["evaluations"] for i in pop) >= 2


def test_embedded_evolve_writes_log_and_champion(tmp_path):
    exp = write_experiment(tmp_path / "e.toml", kind="null", islands=2)
    out = tmp_path / "out"
    run = f"t-s3-{os.getpid()}"  # unique: another test run may share the machine
    r = subprocess.run([PY, "-m", "sgoce_dist.cli", "evolve", str(exp), "--budget", "300",
                        "--workers", "2", "--out", str(out), "--seed", "3", "--run", run],
                       env=env(), capture_output=True, timeout=60)
    assert r.returncode == 0, r.stderr.decode()
    err = r.stderr.decode()
    assert "evals/s" in err and "best" in err and "ETA" in err and "done:" in err
    f = check_complete(out / "run.mcap", 316)
    h = f["header"]
    assert h["seed"] == 3 and h["budget"] == 300 and h["mode"] == "ordered"
    assert h["config_hash"] == P.config_hash(h["experiment"])
    assert {"/request", "/dispatch", "/result", "/snapshot", "/summary", "/worker",
            "/event"} <= set(f["topics"])
    res = next(m for t, m in f["records"] if t == "/result")
    assert {"worker", "attempt", "terms", "t_start", "t_end", "latency"} <= set(res)
    # every record validates against its channel's fields (the specs its schema comes
    # from), and has the schema's required fields with the declared types
    from sgoce_dist.coordinator.log import SCHEMAS, check_record
    types = {"integer": int, "number": (int, float), "string": str, "object": dict,
             "array": list, "boolean": bool, "null": type(None)}
    for topic, m in f["records"]:
        check_record(topic, m)
        sch = SCHEMAS[topic]
        assert set(sch["required"]) <= set(m), (topic, m)
        for k, prop in sch["properties"].items():
            if k in m and "type" in prop:
                want = prop["type"] if isinstance(prop["type"], list) else [prop["type"]]
                assert isinstance(m[k], tuple(t for w in want for t in
                                              (types[w] if isinstance(types[w], tuple)
                                               else (types[w],)))), (topic, k, m[k])
    champ = json.loads((out / "champion.json").read_text())
    assert math.isfinite(champ["fitness"]) and champ["genome"]["subprograms"]
    migr = [e for t, m in f["records"] if t == "/event" for e in m["events"]
            if e["type"] == "migrate"]
    assert migr  # islands inside one coordinator migrate (Evolver events are logged)
    # no leaked workers: they were stopped by the coordinator
    ps = subprocess.run(["pgrep", "-f", f"connect.*run {run} "], capture_output=True)
    assert ps.stdout.strip() == b""


def test_rerun_mcap_info_reads_our_logs(tmp_path):
    exp = write_experiment(tmp_path / "e.toml", kind="null")
    out = tmp_path / "out"
    subprocess.run([PY, "-m", "sgoce_dist.cli", "evolve", str(exp), "--budget", "50",
                    "--workers", "1", "--out", str(out), "--quiet"], env=env(), check=True,
                   timeout=60)
    rerun = os.path.join(os.path.dirname(PY), "rerun")
    r = subprocess.run([rerun, "mcap", "info", str(out / "run.mcap")], env=env(),
                       capture_output=True, timeout=60)
    assert r.returncode == 0, r.stderr.decode()
    text = r.stdout.decode() + r.stderr.decode()
    assert "/result" in text and "msgpack" in text
    # a truncated log (killed coordinator: no footer) is still readable by our reader
    data = (out / "run.mcap").read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) * 2 // 3])
    assert records(tmp_path / "cut.mcap")[0][0] == "/run"


def test_garbage_to_coordinator_and_workers(procs, tmp_path):
    """Malformed, oversized, wrong-version, wrong-type, NaN, unknown-id and unassigned
    results to the coordinator, and garbage to a worker, during a run."""
    exp = write_experiment(tmp_path / "e.toml", kind="sleep", seconds=0.02)
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    coord = procs.start(["evolve", str(exp), "--budget", "600", "--workers", "0", "--listen",
                         ep, "--out", str(tmp_path / "out"), "--run", "inj", "--quiet",
                         "--flush-s", "0.1", "--log-level", "INFO"], tmp_path / "coord.log")
    # peers do not route between other peers: to reach worker wa the injector connects
    # to it directly, so wa also listens (on loopback)
    wa_ep = f"tcp/127.0.0.1:{free_port()}"
    procs.worker(ep, "inj", "wa", tmp_path / "wa.log", "--listen", wa_ep)
    procs.worker(ep, "inj", "wb", tmp_path / "wb.log")
    mcap = tmp_path / "out" / "run.mcap"
    wait_for(lambda: mcap.exists() and count_results(mcap) > 20, 20, "first results")
    item = {"eval_id": 0, "attempt": 1, "fitness": 0.5, "terms": {}, "failed": False,
            "reason": "", "t_recv": 0.0, "t_start": 0.0, "t_end": 0.0}

    wa_wid = next(m["worker"] for t, m in records(mcap)            # its process address
                  if t == "/worker" and label(m["worker"]) == "wa")

    def res(items, **over):
        m = P.make_eval_result("inj", "c0", wa_wid, items)
        m.update(over)
        return P.pack(m)

    open_id = max(m["eval_id"] for t, m in records(mcap) if t == "/request") + 1
    garbage = [
        b"\xc1 not msgpack", msgpack.packb([1, 2]), b"\x00" * (P.MAX_RESULT_BYTES + 1),
        res([item], v=[9, 0]), res([item], t="eval_req"),
        res([{**item, "eval_id": open_id, "fitness": math.nan}]),  # NaN (and unassigned)
        res([{**item, "eval_id": 10**9}]),                           # unknown id
        res([item]),                                                 # duplicate (0 is done)
        res([{**item, "eval_id": open_id}], worker="intruder"),      # not assigned to it
        res([item], coord="c9"),
    ]
    with zenoh.open(P.zenoh_config(connect=[ep, wa_ep])) as s:
        # connected to both before injecting (a loaded machine connects slowly): the
        # coordinator's and wa's liveliness tokens are visible through this session
        def sees(key: str) -> bool:
            return any(r.ok is not None for r in s.liveliness().get(key, timeout=1.0))

        wait_for(lambda: sees(P.key_alive_coordinator("inj", "c0"))
                 and sees(f"sgoce/inj/alive/worker/{wa_wid}/**"), 20, "injector connected")
        # blocking puts: the default drops a message a busy transport cannot queue (on a
        # loaded machine the 4 MB one was lost that way)
        block = zenoh.CongestionControl.BLOCK
        for g in garbage:
            s.put(P.key_results("inj", "c0"), g, congestion_control=block)
        for g in (b"\xc1", P.pack({"v": [1, 0], "t": "eval_req"}), b"\x00" * 100):
            s.put(P.key_worker_eval("inj", wa_wid), g, congestion_control=block)
        s.put(P.key_migrants("inj", 0), b"\xc1 junk migrants", congestion_control=block)
        time.sleep(1.0)  # let the session deliver everything before it closes (slow CI)
        assert coord.poll() is None, "the run ended before the injection: make it longer"
    assert coord.wait(timeout=40) == 0
    f = check_complete(mcap, 608)
    rej = f["summary"]["rejections"]
    for reason in ("malformed", "oversized", "version", "wrong_type", "unknown_id",
                   "non_finite", "wrong_coordinator"):
        assert rej.get(reason, 0) >= 1, (reason, rej)
    # the intruder's claim on a recent id: not assigned to it, not issued yet, or done
    assert (rej.get("unassigned", 0) + rej["unknown_id"] - 1 + f["summary"]["duplicates"]
            - 1) >= 1
    assert f["summary"]["duplicates"] >= 1
    logged = [m for t, m in f["records"] if t == "/rejection"]
    assert len(logged) == sum(rej.values())
    assert any("speaks protocol 9.0" in m["detail"] for m in logged)
    assert "rejected message (malformed" in (tmp_path / "wa.log").read_text()


@pytest.mark.parametrize("sig", [
    signal.SIGINT,   # SIGTERM takes the same path (slow: keeps the default run under 10 min)
    pytest.param(signal.SIGTERM, marks=pytest.mark.slow)], ids=["SIGINT", "SIGTERM"])
def test_ctrl_c_or_sigterm_cleans_up_and_the_run_resumes(procs, tmp_path, sig):
    """SIGTERM (what batch schedulers send) stops a run exactly as Ctrl-C does."""
    exp = write_experiment(tmp_path / "e.toml", kind="sleep", seconds=0.05)
    out = tmp_path / "out"
    run = f"sig{int(sig)}-{os.getpid()}"  # unique: another test run may share the machine
    # --depth 2: shallow pipelines keep the run long enough for the signal to land mid-run
    p = procs.start(["evolve", str(exp), "--budget", "200", "--workers", "2", "--out", str(out),
                     "--run", run, "--quiet", "--flush-s", "0.1", "--depth", "2"],
                    tmp_path / "c.log")
    mcap = out / "run.mcap"
    wait_for(lambda: mcap.exists() and count_results(mcap) > 20, 20, "first results")
    workers = subprocess.run(["pgrep", "-f", f"run {run} --slots"], capture_output=True,
                             text=True).stdout.split()
    assert len(workers) == 2
    os.kill(p.pid, sig)
    assert p.wait(timeout=20) == 130
    assert "sgoce resume" in (tmp_path / "c.log").read_text()
    for pid in workers:        # the coordinator stopped its workers
        stat = Path(f"/proc/{pid}/stat")
        assert not stat.exists() or stat.read_text().split()[2] == "Z"
    recs = records(mcap)
    assert recs[-1][0] == "/summary" and recs[-1][1]["interrupted"]
    r = subprocess.run([PY, "-m", "sgoce_dist.cli", "resume", str(mcap), "--workers", "2",
                        "--quiet"], env=env(), capture_output=True, timeout=60)
    assert r.returncode == 0, r.stderr.decode()
    check_complete(out / "run.r1.mcap", 208)
    # the copied prefix keeps its own clock: one continuous timeline for a live view
    before = {m["eval_id"]: t for topic, m, t in read_log(mcap) if topic == "/result"}
    after = {m["eval_id"]: t for topic, m, t in read_log(out / "run.r1.mcap")
             if topic == "/result" and m["eval_id"] in before}
    assert after and all(after[e] == before[e] for e in after)


def test_a_finished_run_extended_with_budget_equals_a_run_of_that_budget(tmp_path):
    """``resume --budget`` continues a finished ordered run from a snapshot taken before it
    generated its last offspring: the same final state and events as a run started with
    the larger budget. A smaller budget is refused in one line."""
    exp = write_experiment(tmp_path / "e.toml", kind="null")
    common = ["--window", "4", "--quiet", "--workers", "1", "--seed", "3",
              "--snapshot-every", "40"]

    def cli(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([PY, "-m", "sgoce_dist.cli", *args], env=env(),
                              capture_output=True, timeout=60)

    for name, budget in (("ref", "400"), ("cut", "200")):
        r = cli("evolve", str(exp), *common, "--budget", budget, "--out", str(tmp_path / name))
        assert r.returncode == 0, r.stderr.decode()
    short = tmp_path / "cut" / "run.mcap"
    low = cli("resume", str(short), "--budget", "150", "--workers", "0")
    assert low.returncode != 0
    assert low.stderr.decode().strip().splitlines()[-1] == (
        "sgoce resume: --budget 150 is below the run's logged budget of 200 offspring events")
    r = cli("resume", str(short), "--budget", "400", "--workers", "1", "--quiet",
            "--log-level", "INFO")
    said = r.stderr.decode()
    assert r.returncode == 0, said
    assert "of 400 budget (extended from 200)" in said
    restored = re.search(r"(\d+) results from the log's snapshot, (\d+) replayed", said)
    assert restored and 0 < int(restored[1]) < 208 and int(restored[2]) > 0, said
    longer = tmp_path / "cut" / "run.r1.mcap"
    f = check_complete(longer, 408)
    assert f["header"]["budget"] == 400

    def final_state(p):
        return [m for t, m in records(p) if t == "/snapshot"][-1]["state"]

    def events(p):
        return [e for t, m in records(p) if t == "/event" for e in m["events"]]

    ref = tmp_path / "ref" / "run.mcap"
    assert final_state(longer) == final_state(ref)
    assert events(longer) == events(ref)


def test_unordered_mode_completes_and_refuses_other_major_and_robot_workers(procs, tmp_path):
    exp = write_experiment(tmp_path / "e.toml", kind="null")
    ep = f"tcp/127.0.0.1:{free_port()}"
    out = tmp_path / "out"
    coord = procs.start(["evolve", str(exp), "--budget", "3000", "--workers", "0", "--listen",
                         ep, "--out", str(out), "--run", "un", "--unordered", "--quiet",
                         "--log-level", "INFO"], tmp_path / "c.log")
    with zenoh.open(P.zenoh_config(connect=[ep])) as s:
        tok = s.liveliness().declare_token(P.key_alive_worker("un", "future", "sim", 8, (2, 0)))
        robot = s.liveliness().declare_token(P.key_alive_worker("un", "sect", "robot", 1))
        time.sleep(0.5)
        procs.worker(ep, "un", "wa", tmp_path / "wa.log")
        assert coord.wait(timeout=40) == 0
        tok.undeclare()
        robot.undeclare()
    f = check_complete(out / "run.mcap", 3008)
    assert f["header"]["mode"] == "unordered"
    assert f["summary"]["rejections"].get("version") == 1
    # a robot endpoint never joins a simulation run (sgoce evolve accepts sim workers only)
    assert f["summary"]["rejections"].get("kind") == 1
    assert {label(m["worker"]) for t, m in f["records"] if t == "/worker"} == {"wa"}
    text = (tmp_path / "c.log").read_text()
    assert (f"worker future speaks protocol 2.0, we speak {P.PROTOCOL_MAJOR}."
            f"{P.PROTOCOL_MINOR}: refused") in text


def test_sim_evaluator_end_to_end(tmp_path):
    """The MuJoCo evaluator behind the wire: genomes travel in wire form, develop and walk."""
    exp = tmp_path / "sim.toml"
    exp.write_text("""
[experiment]
name = "simtest"
[setup]
builder = "locomotion"
[evolution]
pop_size = 4
[evaluator]
kind = "sim"
fitness = "locomotion"
environment = "flat"
duration_cycles = 100
noise = 0.1
""")
    out = tmp_path / "out"
    r = subprocess.run([PY, "-m", "sgoce_dist.cli", "evolve", str(exp), "--budget", "6",
                        "--workers", "2", "--out", str(out), "--quiet", "--window", "2"],
                       env=env(), capture_output=True, timeout=120)
    assert r.returncode == 0, r.stderr.decode()
    f = check_complete(out / "run.mcap", 10)
    res = [m for t, m in f["records"] if t == "/result"]
    assert all(not m["failed"] and {"x", "motion"} <= set(m["terms"]) for m in res), res[:2]


def _session_members(sid: int) -> list[int]:
    """Live processes of session ``sid`` (Linux /proc; zombies excluded)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            f = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(f[3]) == sid and f[0] != "Z":
            out.append(int(stat.parent.name))
    return out


def test_worker_slots_in_a_spawned_process_pool(tmp_path):
    exp = write_experiment(tmp_path / "e.toml", kind="cpu", extra_eval="iterations = 2000")
    out = tmp_path / "out"
    p = subprocess.Popen([PY, "-m", "sgoce_dist.cli", "evolve", str(exp), "--budget", "40",
                          "--workers", "1", "--slots", "2", "--out", str(out), "--quiet",
                          "--log-level", "INFO"], env=env(), stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, start_new_session=True)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 0, err.decode()
    assert "2 slots" in err.decode()
    # the worker's pool processes (and their resource tracker) left with it: before, a
    # pool forgotten by shutdown() could outlive the worker and hold its pipes open
    if Path("/proc/self/stat").exists():
        wait_for(lambda: not _session_members(p.pid), 5, "the pool processes to exit")
    f = check_complete(out / "run.mcap", 48)
    res = [m for t, m in f["records"] if t == "/result"]
    assert not any(m["failed"] for m in res)


def test_evolve_init_seeds_the_initial_population(tmp_path):
    """``sgoce evolve --init G`` puts G in slot 0: the log's experiment carries its text,
    and eval 0 is G; a genome of another setup is refused before anything starts."""
    import numpy as np

    from sgoce_dist.core.grammar import GRAM1
    from sgoce_dist.core.tree import Genome, parse_tree

    exp = write_experiment(tmp_path / "e.toml", kind="null")
    jp = "JP(k=6)"
    tree = GRAM1.generate(np.random.default_rng(5))
    g = Genome(tuple([*[parse_tree(jp)] * 6, tree]))
    (tmp_path / "g.genome").write_text(g.to_text())
    out = tmp_path / "out"
    r = subprocess.run([PY, "-m", "sgoce_dist.cli", "evolve", str(exp), "--budget", "4",
                        "--workers", "1", "--out", str(out), "--init", str(tmp_path / "g.genome"),
                        "--no-figures"], env=env(), capture_output=True, timeout=60)
    assert r.returncode == 0, r.stderr.decode()
    f = check_complete(out / "run.mcap", 12)
    assert f["header"]["experiment"]["evolution"]["initial_genomes"] == [g.to_text()]
    first = next(m for t, m in f["records"] if t == "/request" and m["eval_id"] == 0)
    assert Genome.from_wire(first["genome"]).to_text() == g.to_text()
    (tmp_path / "bad.genome").write_text("0: DIE\n")
    r = subprocess.run([PY, "-m", "sgoce_dist.cli", "evolve", str(exp), "--budget", "4",
                        "--workers", "1", "--out", str(tmp_path / "o2"), "--init",
                        str(tmp_path / "bad.genome")], env=env(), capture_output=True,
                       timeout=60)
    assert r.returncode != 0 and "initial genome 0" in r.stderr.decode()


def test_reusing_an_out_folder_is_refused_without_touching_its_log(tmp_path):
    exp = write_experiment(tmp_path / "e.toml", kind="null")
    cmd = [PY, "-m", "sgoce_dist.cli", "evolve", str(exp), "--budget", "5", "--workers", "1",
           "--out", str(tmp_path / "out"), "--quiet", "--no-figures"]
    assert subprocess.run(cmd, env=env(), capture_output=True, timeout=60).returncode == 0
    before = (tmp_path / "out" / "run.mcap").read_bytes()
    r = subprocess.run(cmd, env=env(), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "already holds a run" in r.stderr and "sgoce resume" in r.stderr
    assert (tmp_path / "out" / "run.mcap").read_bytes() == before



def test_a_run_whose_first_evaluations_all_fail_stops_with_the_reason(tmp_path):
    exp = write_experiment(tmp_path / "e.toml", kind="null", extra_eval="fail_fraction = 1.0")
    cmd = [PY, "-m", "sgoce_dist.cli", "evolve", str(exp), "--budget", "500", "--workers",
           "1", "--out", str(tmp_path / "out"), "--quiet", "--no-figures"]
    r = subprocess.run(cmd, env=env(), capture_output=True, text=True, timeout=60)
    assert r.returncode == 1, r.stderr
    assert ("stopped: all of the first 8 evaluations failed; the first said: RuntimeError: "
            "null evaluator: injected failure") in r.stderr
    assert "(8 initial + 0 of 500 offspring events)" in r.stderr  # stopped early
    # half of them failing is a run like any other
    exp = write_experiment(tmp_path / "h.toml", kind="null", extra_eval="fail_fraction = 0.5")
    cmd[4], cmd[10] = str(exp), str(tmp_path / "half")
    r = subprocess.run(cmd, env=env(), capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr


def test_an_evaluator_the_simulator_refuses_is_one_line_before_the_run(tmp_path):
    pytest.importorskip("mujoco")
    exp = write_experiment(tmp_path / "e.toml", kind="sim", extra_eval="duration_cycle = 10")
    r = subprocess.run([PY, "-m", "sgoce_dist.cli", "evolve", str(exp), "--budget", "2",
                        "--out", str(tmp_path / "out")], env=env(), capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2 and "unknown key(s) ['duration_cycle', 'seconds']" in r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "out").exists()


def test_an_oscillation_evaluator_with_a_bad_key_is_one_line_before_the_run(tmp_path):
    exp = write_experiment(tmp_path / "e.toml", kind="oscillation")  # it has `seconds`
    r = subprocess.run([PY, "-m", "sgoce_dist.cli", "evolve", str(exp), "--budget", "2",
                        "--out", str(tmp_path / "out")], env=env(), capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2 and "unknown [evaluator] key(s) ['seconds']" in r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "out").exists()


@pytest.mark.parametrize(("evolution", "cli", "needle"), [
    ("budget = -5", [], "budget must be an integer >= 0, got -5 (from [evolution])"),
    ('budget = "ten"', [], "budget must be an integer >= 0, got 'ten'"),
    ("", ["--budget", "-3"], "got -3 (from the command line)"),
    ("", ["--window", "0"], "window must be an integer >= 1"),
    ("", ["--rerun", "bogus:x"], "--rerun 'bogus:x': expected save:PATH.rrd"),
    ("pop_sise = 3", [], "[evolution]: unknown key(s) ['pop_sise']"),
    ("", ["--connect", "10.0.0.1"], "endpoint '10.0.0.1' has no protocol"),
])
def test_bad_options_are_one_line_and_write_nothing(tmp_path, evolution, cli, needle):
    exp = write_experiment(tmp_path / "e.toml", kind="null")
    exp.write_text(exp.read_text().replace("[evolution]", f"[evolution]\n{evolution}"))
    r = subprocess.run([PY, "-m", "sgoce_dist.cli", "evolve", str(exp), *cli,
                        "--out", str(tmp_path / "out")], env=env(), capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()


def test_a_listen_port_in_use_is_one_line_and_writes_nothing(tmp_path):
    import socket

    exp = write_experiment(tmp_path / "e.toml", kind="null")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        r = subprocess.run([PY, "-m", "sgoce_dist.cli", "evolve", str(exp), "--budget", "2",
                            "--listen", f"tcp/127.0.0.1:{port}", "--out", str(tmp_path / "o")],
                           env=env(), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "address is in use" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "o").exists()


def test_a_finished_run_says_what_it_did_and_leaves_its_history(tmp_path):
    exp = write_experiment(tmp_path / "e.toml", kind="null", pop=8)
    out = tmp_path / "out"
    r = subprocess.run([PY, "-m", "sgoce_dist.cli", "evolve", str(exp), "--budget", "50",
                        "--workers", "1", "--out", str(out), "--quiet"], env=env(),
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "done: 58 evaluations (8 initial + 50 of 50 offspring events), 0 failed" in r.stderr
    assert f"inspect: sgoce inspect {out / 'run.mcap'}" in r.stderr
    assert "best fitness " in r.stderr and "(eval " in r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["budget"] == 50 and summary["evaluations_planned"] == 58
    rows = list(csv.DictReader((out / "history.csv").read_text().splitlines()))
    assert rows[-1]["events"] == "50" and rows[-1]["evaluations"] == "58"
    assert float(rows[-1]["best"]) == pytest.approx(summary["best"], rel=1e-5)
    assert [int(x["evaluations"]) for x in rows] == sorted(int(x["evaluations"]) for x in rows)
    assert (out / "history.png").stat().st_size > 1000


def test_the_coordinator_says_where_it_listens_and_how_to_join(tmp_path):
    exp = write_experiment(tmp_path / "e.toml", kind="null", pop=8)
    r = subprocess.run([PY, "-m", "sgoce_dist.cli", "evolve", str(exp), "--budget", "10",
                        "--workers", "1", "--out", str(tmp_path / "o"), "--run", "joinme"],
                       env=env(), capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    line = next(x for x in r.stderr.splitlines() if x.startswith("coordinator c0 of run"))
    assert "of run joinme listening on tcp/127.0.0.1:" in line and "loopback only" in line
    port = line.split("listening on tcp/127.0.0.1:")[1].split(" ")[0]
    assert line.endswith(f"join with: sgoce worker --connect tcp/127.0.0.1:{port} --run joinme")


@pytest.mark.parametrize(("flag", "value", "says"), [
    ("--depth", "0", "--depth must be an integer >= 1, got 0"),
    ("--snapshot-every", "0", "--snapshot-every must be an integer >= 1, got 0")])
def test_a_bad_runtime_setting_is_one_line_and_starts_nothing(tmp_path, flag, value, says):
    exp = write_experiment(tmp_path / "e.toml", kind="null")
    r = subprocess.run([PY, "-m", "sgoce_dist.cli", "evolve", str(exp), "--budget", "5",
                        "--workers", "1", "--out", str(tmp_path / "out"), flag, value],
                       env=env(), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stderr.strip() == f"sgoce evolve: {says}", r.stderr
    assert not (tmp_path / "out").exists()
