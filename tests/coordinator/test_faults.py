"""Fault tests with real processes and real Zenoh on loopback (docs/runtime.md, fault model).

In every case: the run completes, every eval id is integrated exactly once
(``check_complete``), and the log says what happened.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess

import pytest

from .helpers import (
    PY,
    check_complete,
    count_results,
    dispatched,
    env,
    free_port,
    label,
    records,
    wait_for,
    write_experiment,
)

pytestmark = pytest.mark.timeout(60)


def start_coord(procs, tmp_path, exp, run, budget, *extra, port=None, out="out"):
    port = port or free_port()
    ep = f"tcp/127.0.0.1:{port}"
    coord = procs.start(["evolve", str(exp), "--budget", str(budget), "--workers", "0",
                         "--listen", ep, "--out", str(tmp_path / out), "--run", run,
                         "--quiet", "--log-level", "INFO", "--flush-s", "0.1", *extra],
                        tmp_path / f"{out}-coord.log")
    return coord, ep, tmp_path / out / "run.mcap"


def log_text(p) -> str:
    return p.log_path.read_text(errors="replace")


def test_worker_sigkill_mid_run(procs, tmp_path):
    exp = write_experiment(tmp_path / "e.toml", kind="sleep", seconds=0.02)
    coord, ep, mcap = start_coord(procs, tmp_path, exp, "kill", 150, "--deadline", "20")
    wa = procs.worker(ep, "kill", "wa", tmp_path / "wa.log")
    procs.worker(ep, "kill", "wb", tmp_path / "wb.log")
    wait_for(lambda: mcap.exists() and count_results(mcap) > 30, 20, "first results")
    os.kill(wa.pid, signal.SIGKILL)
    assert coord.wait(timeout=40) == 0, log_text(coord)
    f = check_complete(mcap, 158)
    left = [m for t, m in f["records"] if t == "/worker" and m["event"] == "left"]
    assert [label(m["worker"]) for m in left] == ["wa"]
    reissued = [d for d in dispatched(f["records"]) if d[2] >= 2]
    assert len(reissued) == left[0]["in_flight"] > 0   # what wa held was re-issued
    assert all(w == "wb" for w, _, _ in reissued)
    assert f"worker {left[0]['worker']} left" in log_text(coord)


def test_worker_sigstop_lease_expiry_then_sigcont(procs, tmp_path):
    exp = write_experiment(tmp_path / "e.toml", kind="sleep", seconds=0.02)
    coord, ep, mcap = start_coord(procs, tmp_path, exp, "stop", 250, "--deadline", "30",
                                  "--lease-ms", "1000")
    wa = procs.worker(ep, "stop", "wa", tmp_path / "wa.log", "--lease-ms", "1000")
    procs.worker(ep, "stop", "wb", tmp_path / "wb.log", "--lease-ms", "1000")
    wait_for(lambda: mcap.exists() and count_results(mcap) > 30, 20, "first results")
    os.kill(wa.pid, signal.SIGSTOP)
    # the hung worker is seen at lease expiry (1 s), long before the 30 s deadline
    wait_for(lambda: any(t == "/worker" and m["event"] == "left" for t, m in records(mcap)),
             10, "lease expiry of the stopped worker")
    os.kill(wa.pid, signal.SIGCONT)
    assert coord.wait(timeout=40) == 0, log_text(coord)
    f = check_complete(mcap, 258)
    left = [m for t, m in f["records"] if t == "/worker" and m["event"] == "left"
            and label(m["worker"]) == "wa"]
    assert left, "the stopped worker never left"
    # what wa held when it left (it may hold nothing if it was stopped between a batch's
    # results and the next one) was re-issued, or, if wa's own late answer after SIGCONT
    # came before the re-issued attempt was sent, accepted from wa; nothing else was
    recs = f["records"]
    cut = next(i for i, (t, m) in enumerate(recs) if t == "/worker" and m is left[0])
    sent = {e for w, e, a in dispatched(recs[:cut]) if w == "wa"}
    answered = {m["eval_id"] for t, m in recs[:cut] if t == "/result"}
    lost = sent - answered
    assert len(lost) == left[0]["in_flight"]
    again = {e for _, e, a in dispatched(recs) if a >= 2}
    late = {m["eval_id"] for t, m in recs[cut:] if t == "/result"
            and label(m["worker"]) == "wa" and m["attempt"] == 1} & lost
    assert lost <= again | late and again <= lost
    assert f["summary"]["expired"] == 0       # detected by liveliness, not by deadline


def test_worker_hung_deadline_reissue(procs, tmp_path):
    """Long lease: a SIGSTOPped worker is only caught by the evaluation deadline."""
    exp = write_experiment(tmp_path / "e.toml", kind="sleep", seconds=0.02)
    coord, ep, mcap = start_coord(procs, tmp_path, exp, "dl", 400, "--deadline", "1.0")
    wa = procs.worker(ep, "dl", "wa", tmp_path / "wa.log")
    procs.worker(ep, "dl", "wb", tmp_path / "wb.log")
    wait_for(lambda: mcap.exists() and count_results(mcap) > 30, 20, "first results")
    os.kill(wa.pid, signal.SIGSTOP)
    assert coord.wait(timeout=40) == 0, log_text(coord)
    f = check_complete(mcap, 408)
    dl = [m for t, m in f["records"] if t == "/worker" and m["event"] == "deadline"]
    assert dl and all(label(m["worker"]) == "wa" for m in dl)
    assert f["summary"]["expired"] == len(dl)
    # after 3 deadline incidents (each one stall, whatever it held) the silent worker
    # gets no more work while wb serves
    recs = f["records"]
    q = [i for i, (t, m) in enumerate(recs) if t == "/worker" and m["event"] == "quarantined"]
    assert q and label(recs[q[0]][1]["worker"]) == "wa"
    assert not any(t == "/dispatch" and label(m["worker"]) == "wa" for t, m in recs[q[0]:])
    os.kill(wa.pid, signal.SIGCONT)


def test_attempts_bounded_then_recorded_failure(procs, tmp_path):
    """The only worker hangs: every attempt expires; after max attempts the evaluations
    are recorded as failed (told to the Evolver as failed) and the run still completes."""
    exp = write_experiment(tmp_path / "e.toml", kind="sleep", seconds=0.05)
    coord, ep, mcap = start_coord(procs, tmp_path, exp, "fail", 12, "--deadline", "0.3",
                                  "--max-attempts", "2", "--depth", "4")
    wa = procs.worker(ep, "fail", "wa", tmp_path / "wa.log")
    wait_for(lambda: mcap.exists() and count_results(mcap) >= 8, 20, "initial population")
    os.kill(wa.pid, signal.SIGSTOP)
    assert coord.wait(timeout=40) == 0, log_text(coord)
    f = check_complete(mcap, 20)
    fails = [m for t, m in f["records"] if t == "/failure"]
    assert fails and all("gave up after 2 attempts" in m["reason"] for m in fails)
    assert f["summary"]["failures"] == len(fails)
    os.kill(wa.pid, signal.SIGCONT)


def test_nan_and_failing_evaluations_are_recorded(procs, tmp_path):
    exp = write_experiment(tmp_path / "e.toml", kind="null",
                           extra_eval="nan_fraction = 0.2\nfail_fraction = 0.1")
    coord, ep, mcap = start_coord(procs, tmp_path, exp, "nan", 200)
    procs.worker(ep, "nan", "wa", tmp_path / "wa.log")
    assert coord.wait(timeout=40) == 0, log_text(coord)
    f = check_complete(mcap, 208)
    res = [m for t, m in f["records"] if t == "/result"]
    reasons = {m["reason"] for m in res if m["failed"]}
    assert "non-finite fitness" in reasons
    assert any("injected failure" in r for r in reasons)
    assert f["summary"]["rejections"] == {}


@pytest.mark.timeout(90)
@pytest.mark.parametrize("snapshots", [
    pytest.param(("--snapshot-s", "30"), marks=pytest.mark.slow, id="none"),
    pytest.param(("--snapshot-s", "0.05"), marks=pytest.mark.slow, id="timed"),
    pytest.param(("--snapshot-s", "30", "--snapshot-every", "40"), id="counted")])
def test_coordinator_sigkill_and_resume_equals_uninterrupted(procs, tmp_path, snapshots):
    """With no snapshot before the kill (30 s and the default 2 000 results; slow: the
    default run covers that path in test_run's and test_pipeline's resumes) the whole log
    is replayed; with snapshots (every 0.05 s, or every 40 results) the Evolver restores
    the last one and only the tail is replayed (at most 40 results when counted). Either
    way the resumed run ends as the uninterrupted one, with a complete log."""
    exp = write_experiment(tmp_path / "e.toml", kind="sleep", seconds=0.01)
    common = ["--budget", "400", "--window", "4", "--quiet", "--flush-s", "0.1",
              "--workers", "2", "--seed", "5"]
    ref = subprocess.run([PY, "-m", "sgoce_dist.cli", "evolve", str(exp), *common,
                          "--out", str(tmp_path / "ref")], env=env(), capture_output=True,
                         timeout=60)
    assert ref.returncode == 0, ref.stderr.decode()
    run = procs.start(["evolve", str(exp), *common, "--out", str(tmp_path / "cut"),
                       *snapshots], tmp_path / "cut.log")
    mcap = tmp_path / "cut" / "run.mcap"
    wait_for(lambda: mcap.exists() and count_results(mcap) > 100, 30, "results before kill")
    os.kill(run.pid, signal.SIGKILL)
    run.wait()
    n_before = count_results(mcap)
    # the embedded workers notice their parent is gone and exit
    wait_for(lambda: subprocess.run(["pgrep", "-f", f"parent-pid {run.pid}"],
                                    capture_output=True).stdout.strip() == b"", 5,
             "orphaned workers to exit")
    res = subprocess.run([PY, "-m", "sgoce_dist.cli", "resume", str(mcap), "--workers", "2",
                          "--quiet", "--log-level", "INFO"], env=env(), capture_output=True,
                         timeout=60)
    assert res.returncode == 0, res.stderr.decode()
    restored = re.search(r"(\d+) results from the log's snapshot, (\d+) replayed",
                         res.stderr.decode())
    assert restored, res.stderr.decode()
    assert (int(restored[1]) > 0) == (snapshots[1] == "0.05" or len(snapshots) > 2), \
        restored[0]
    if len(snapshots) > 2:
        assert int(restored[2]) <= 40, restored[0]
    resumed = tmp_path / "cut" / "run.r1.mcap"
    f = check_complete(resumed, 408)
    assert f["header"]["continues"] == str(mcap)
    assert n_before < 408

    def final_state(p):
        return [m for t, m in records(p) if t == "/snapshot"][-1]["state"]

    a, b = final_state(tmp_path / "ref" / "run.mcap"), final_state(resumed)
    assert a["digest"] == b["digest"]
    assert a == b

    def events(p):  # the Evolver's integration events, whatever the record grouping
        return [e for t, m in records(p) if t == "/event" for e in m["events"]]

    assert events(resumed) == events(tmp_path / "ref" / "run.mcap")  # a complete log
    said = res.stderr.decode()
    assert "note:" in said and ("without its footer" in said or "ends inside" in said), said


@pytest.mark.timeout(90)
def test_standalone_workers_survive_a_coordinator_crash(procs, tmp_path):
    """Workers started on their own keep retrying; a resumed coordinator on the same
    endpoint gets them back (they are stateless)."""
    exp = write_experiment(tmp_path / "e.toml", kind="sleep", seconds=0.01)
    port = free_port()
    coord, ep, mcap = start_coord(procs, tmp_path, exp, "crash", 300, port=port)
    procs.worker(ep, "crash", "wa", tmp_path / "wa.log")
    procs.worker(ep, "crash", "wb", tmp_path / "wb.log")
    wait_for(lambda: mcap.exists() and count_results(mcap) > 40, 20, "first results")
    os.kill(coord.pid, signal.SIGKILL)
    coord.wait()
    res = subprocess.run([PY, "-m", "sgoce_dist.cli", "resume", str(mcap), "--workers", "0",
                          "--listen", ep, "--quiet"], env=env(), capture_output=True,
                         timeout=60)
    assert res.returncode == 0, res.stderr.decode()
    f = check_complete(mcap.parent / "run.r1.mcap", 308)
    assert {label(m["worker"]) for t, m in f["records"] if t == "/worker"} == {"wa", "wb"}


def test_ordered_run_is_independent_of_workers_and_faults(procs, tmp_path):
    """Ordered mode: 1 worker, or 3 workers of which one is SIGKILLed mid-run, give the
    same final population (a pure function of experiment, seed and W)."""
    exp = write_experiment(tmp_path / "e.toml", kind="sleep", seconds=0.005)
    common = ["--budget", "300", "--window", "8", "--seed", "11"]
    ref = subprocess.run([PY, "-m", "sgoce_dist.cli", "evolve", str(exp), *common, "--workers",
                          "1", "--quiet", "--out", str(tmp_path / "ref")], env=env(),
                         capture_output=True, timeout=60)
    assert ref.returncode == 0, ref.stderr.decode()
    coord, ep, mcap = start_coord(procs, tmp_path, exp, "indep", 300, "--window", "8",
                                  "--seed", "11", "--deadline", "20")
    ws = [procs.worker(ep, "indep", f"w{i}", tmp_path / f"w{i}.log") for i in range(3)]
    wait_for(lambda: mcap.exists() and count_results(mcap) > 60, 20, "first results")
    os.kill(ws[1].pid, signal.SIGKILL)
    assert coord.wait(timeout=40) == 0
    f = check_complete(mcap, 308)
    assert any(t == "/worker" and m["event"] == "left" for t, m in f["records"])

    def final(p):
        return [m for t, m in records(p) if t == "/snapshot"][-1]["state"]

    assert final(mcap)["digest"] == final(tmp_path / "ref" / "run.mcap")["digest"]


def _joined(recs) -> list[str]:
    return [m["worker"] for t, m in recs if t == "/worker" and m["event"] == "joined"]


def test_replacement_with_the_same_id_is_its_own_worker(procs, tmp_path):
    """A worker hangs (SIGSTOP) and a replacement is started with the same --id: the
    replacement joins at once, the hung process leaves at its lease, nobody is quarantined;
    continued, the hung process is a worker again and gets no copy of the other's work."""
    exp = write_experiment(tmp_path / "e.toml", kind="sleep", seconds=0.02)
    coord, ep, mcap = start_coord(procs, tmp_path, exp, "same", 400, "--deadline", "30",
                                  "--lease-ms", "1000")
    old = procs.worker(ep, "same", "wa", tmp_path / "wa1.log", "--lease-ms", "1000")
    wait_for(lambda: mcap.exists() and count_results(mcap) > 30, 20, "first results")
    os.kill(old.pid, signal.SIGSTOP)
    procs.worker(ep, "same", "wa", tmp_path / "wa2.log", "--lease-ms", "1000")
    wait_for(lambda: len(set(_joined(records(mcap)))) == 2, 10, "the replacement joined")
    first = _joined(records(mcap))[0]
    wait_for(lambda: any(t == "/worker" and m["event"] == "left" and m["worker"] == first
                         for t, m in records(mcap)), 10, "lease expiry of the hung process")
    os.kill(old.pid, signal.SIGCONT)
    assert coord.wait(timeout=40) == 0, log_text(coord)
    f = check_complete(mcap, 408)
    recs = f["records"]
    wids = set(_joined(recs))
    assert len(wids) == 2 and {label(w) for w in wids} == {"wa"}
    second = (wids - {first}).pop()
    assert not any(t == "/worker" and m["event"] == "quarantined" for t, m in recs)
    assert f["summary"]["expired"] == 0
    assert any(t == "/result" and m["worker"] == second for t, m in recs)
    left = next(m for t, m in recs if t == "/worker" and m["event"] == "left")
    # at most the hung process's own in-flight evaluations come back twice
    assert f["summary"]["duplicates"] <= left["in_flight"]


def test_sigterm_worker_hands_back_and_finishes_within_its_drain_time(procs, tmp_path):
    exp = write_experiment(tmp_path / "e.toml", kind="sleep", seconds=0.1)
    coord, ep, mcap = start_coord(procs, tmp_path, exp, "leave", 60, "--deadline", "30")
    wa = procs.worker(ep, "leave", "wa", tmp_path / "wa.log", "--drain-s", "5")
    procs.worker(ep, "leave", "wb", tmp_path / "wb.log")
    wait_for(lambda: mcap.exists() and any(t == "/result" and label(m["worker"]) == "wa"
                                           for t, m in records(mcap)), 20, "wa serving")
    wa.send_signal(signal.SIGTERM)
    assert wa.wait(timeout=10) == 0
    assert coord.wait(timeout=40) == 0, log_text(coord)
    f = check_complete(mcap, 68)
    recs = f["records"]
    i = next(i for i, (t, m) in enumerate(recs) if t == "/worker" and m["event"] == "leaving")
    wid = recs[i][1]["worker"]
    assert label(wid) == "wa"
    assert not any(t == "/dispatch" and m["worker"] == wid for t, m in recs[i + 1:])
    assert f["summary"]["expired"] == 0          # nothing was left to its deadline
    assert "leaving:" in log_text(wa) and "handed back" in log_text(wa)
