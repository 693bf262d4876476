"""The robot endpoint as a process on the bus: an evaluation with its trace and timing,
the e-stop over the bus and from the operator's command, one coordinator at a time, a
killed coordinator, and the robot-side ACL."""

from __future__ import annotations

import os
import subprocess
import time

import numpy as np
import pytest

from sgoce_dist import protocol as P
from sgoce_dist.sim.trace import Trace
from tests.coordinator.helpers import PY, REPO, deploy_config, env, free_port, wait_for

from .bus import FakeCoordinator
from .helpers import champion_wire, robot_experiment

pytestmark = pytest.mark.timeout(90)


def _fifo_allowed() -> bool:
    """Whether this host lets a process take the real-time FIFO scheduler (CAP_SYS_NICE)."""
    probe = "import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))"
    return hasattr(os, "sched_setscheduler") and subprocess.run(
        [PY, "-c", probe], capture_output=True).returncode == 0


# As on a real robot's computer: the endpoint's ticks under SCHED_FIFO where the host
# allows it, so other work on the host (a parallel test run, an evolution) cannot stall
# the control loop past its watchdog. Without it the tests still run, at normal priority.
RT = ["--realtime-priority", "50"] if _fifo_allowed() else []


def robot(procs, tmp_path, port, run, *extra, listen=False):
    ep = f"tcp/127.0.0.1:{port}"
    return procs.start(["robot", "--listen" if listen else "--connect", ep, "--run", run,
                        "--id", "sect", *RT, *extra], tmp_path / "robot.log")


def log_of(tmp_path) -> str:
    return (tmp_path / "robot.log").read_text()


def creds(user: str, pw: str) -> dict:
    return {"transport/auth/usrpwd/user": user, "transport/auth/usrpwd/password": pw}


def check_acl(tmp_path, port: int, run: str, **kw) -> None:
    """Through an ACL (the robot's or a router's): a coordinator's requests are served; a
    worker's credentials can neither send requests nor trip or clear the e-stop; the
    coordinator may trip it but not clear it; an operator clears it."""
    c = FakeCoordinator(port, run, robot_experiment(duration_cycles=50),
                        extra=creds("coordinator", "cpw"), connect=True, **kw)
    evil = FakeCoordinator(port, run, robot_experiment(duration_cycles=50), cid="c-test",
                           extra=creds("worker", "wpw"), connect=True, **kw)
    op = FakeCoordinator(port, run, {}, cid="op", extra=creds("operator", "opw"),
                         connect=True, **kw)
    try:
        rid = c.robots()[0]
        c.send(rid, champion_wire(), eval_id=0)
        assert c.receive()["t"] == "eval_res"
        evil.send(rid, champion_wire(), eval_id=1)
        evil.put(P.key_robot_estop(run, rid), P.make_estop(run, rid, "evil", "x"))
        time.sleep(1.0)
        assert c.inbox.empty() and "evil" not in log_of(tmp_path)
        assert "trial 2" not in log_of(tmp_path)
        c.put(P.key_robot_estop(run, rid), P.make_estop(run, rid, "coordinator", "why"))
        wait_for(lambda: "EMERGENCY STOP" in log_of(tmp_path), 5, "the trip")
        c.put(P.key_robot_estop_clear(run, rid), P.make_estop(run, rid, "coordinator"))
        evil.put(P.key_robot_estop_clear(run, rid), P.make_estop(run, rid, "evil"))
        time.sleep(0.5)
        assert "cleared" not in log_of(tmp_path)
        op.put(P.key_robot_estop_clear(run, rid), P.make_estop(run, rid, "operator"))
        wait_for(lambda: "e-stop cleared by operator" in log_of(tmp_path), 5, "the clear")
    finally:
        for x in (op, evil, c):
            x.close()


def test_an_evaluation_over_the_bus(procs, tmp_path):
    port = free_port()
    c = FakeCoordinator(port, "r1", robot_experiment(duration_cycles=200))
    try:
        robot(procs, tmp_path, port, "r1")
        rid = c.robots()[0]
        assert rid.startswith("sect.")
        c.send(rid, champion_wire(), seed=1001)
        m = c.receive()
        assert m["t"] == "eval_res", m
        it = m["items"][0]
        assert not it["failed"], it["reason"]
        assert it["info"]["driver"] == "SimSectDriver" and it["info"]["interneurons"] > 0
        t = Trace.from_wire(it["trace"])
        assert t.leg_up.shape == (6, 200) and t.leg_up.any()
        assert np.isfinite(t.com[:, :2]).all()  # sim-sect: the ground truth at every tick
        assert it["fitness"] == pytest.approx(it["terms"]["distance"])
        assert it["terms"]["ticks"] == 200 and it["terms"]["missed_deadlines"] <= 5
        assert it["terms"]["jitter_rms_ms"] < 5.0
        # a 20 ms trial: the watchdog and the limiter follow the trial's period
        c.serve(robot_experiment(duration_cycles=50, period_s=0.02))
        c.send(rid, champion_wire(), eval_id=2)
        it = c.receive(timeout=20)["items"][0]
        assert not it["failed"], it["reason"]
        assert it["terms"]["ticks"] == 50 and it["trace"]["dt"] == 0.02
        # a simulation experiment is refused: the robot runs only kind = "robot"
        c.serve({**robot_experiment(), "evaluator": {"kind": "sim"}})
        c.send(rid, champion_wire(), eval_id=1)
        m = c.receive(timeout=20)
        assert m["t"] == "eval_nack" and "runs only [evaluator] kind = 'robot'" in \
            m["items"][0]["reason"]
    finally:
        c.close()


def test_estop_latches_over_the_bus_until_an_operator_clears_it(procs, tmp_path):
    port = free_port()
    c = FakeCoordinator(port, "r2", robot_experiment(duration_cycles=3000))
    try:
        robot(procs, tmp_path, port, "r2")
        rid = c.robots()[0]
        c.send(rid, champion_wire(), eval_id=0)
        wait_for(lambda: "trial" in log_of(tmp_path) or "serving coordinator c-test"
                 in log_of(tmp_path), 20, "the trial to start")
        time.sleep(0.5)
        t = time.monotonic()
        cmd = [PY, "-m", "sgoce_dist.cli", "robot", "estop", rid, "--connect",
               f"tcp/127.0.0.1:{port}", "--run", "r2", "--by", "tester", "--reason", "stuck"]
        assert subprocess.run(cmd, env=env(), cwd=REPO, timeout=30).returncode == 0
        m = c.receive(timeout=10)
        assert time.monotonic() - t < 10
        it = m["items"][0]
        assert it["failed"] and "emergency stop: stuck (by tester)" in it["reason"]
        assert it["terms"]["ticks"] < 3000
        c.send(rid, champion_wire(), eval_id=1)
        m = c.receive(timeout=10)
        assert m["t"] == "eval_nack" and "e-stop latched" in m["items"][0]["reason"]
        cmd[4] = "clear"
        assert subprocess.run(cmd, env=env(), cwd=REPO, timeout=30).returncode == 0
        wait_for(lambda: "e-stop cleared by tester" in log_of(tmp_path), 10, "the clear")
        c.serve(robot_experiment(duration_cycles=50))
        c.send(rid, champion_wire(), eval_id=2)
        m = c.receive(timeout=20)
        assert m["t"] == "eval_res" and not m["items"][0]["failed"]
        # an operator command for a robot that is not there says so
        cmd[5] = "nobody"
        r = subprocess.run(cmd, env=env(), cwd=REPO, timeout=30, capture_output=True,
                           text=True)
        assert r.returncode == 1 and "no robot 'nobody'" in r.stderr
    finally:
        c.close()


def test_one_coordinator_at_a_time(procs, tmp_path):
    port = free_port()
    c = FakeCoordinator(port, "r3", robot_experiment(duration_cycles=50))
    c2 = FakeCoordinator(port, "r3", robot_experiment(duration_cycles=50), cid="c-two",
                         connect=True)
    try:
        robot(procs, tmp_path, port, "r3")
        rid = c.robots()[0]
        c.send(rid, champion_wire())
        assert c.receive()["t"] == "eval_res"
        c2.send(rid, champion_wire())
        m = c2.receive(timeout=10)
        assert m["t"] == "eval_nack" and "serves coordinator c-test" in m["items"][0]["reason"]
    finally:
        c2.close()
        c.close()


def test_a_killed_coordinator_stops_the_trial(procs, tmp_path):
    port = free_port()
    coord = subprocess.Popen([PY, "-m", "tests.robot.coord_proc", str(port), "r4", "3000"],
                             env=env(), cwd=REPO, stdout=subprocess.PIPE, text=True,
                             start_new_session=True)
    procs.procs.append(coord)
    robot(procs, tmp_path, port, "r4")
    assert coord.stdout.readline().startswith("sent")
    wait_for(lambda: "serving coordinator" in log_of(tmp_path), 20, "the trial to start")
    time.sleep(1.0)
    coord.kill()
    t = time.monotonic()
    wait_for(lambda: "coordinator c-test gone" in log_of(tmp_path), 10, "the abort")
    assert time.monotonic() - t < 3.0
    wait_for(lambda: "trial 1: coordinator c-test gone" in log_of(tmp_path), 10,
             "the failed trial")


def test_the_robot_acl_admits_only_coordinators_and_operators(procs, tmp_path):
    cred = tmp_path / "credentials.txt"
    cred.write_text("coordinator:cpw\noperator:opw\nworker:wpw\n")
    cred.chmod(0o600)
    cfg = deploy_config(tmp_path, "robot-acl.json5",
                        {"/etc/sgoce/credentials.txt": str(cred),
                         "CHANGE-ME-robot-password": "rpw"})
    port = free_port()
    robot(procs, tmp_path, port, "r5", "--zenoh-config", cfg, listen=True)

    check_acl(tmp_path, port, "r5")


@pytest.mark.parametrize("args, words", [
    (["--driver", "serial"], "--driver serial needs --port"),
    (["--driver", "serial", "--port", "/dev/nonexistent-tty"], "cannot open serial port"),
    (["--calibration", "missing.toml"], "calibration missing.toml"),
    (["--connect", "127.0.0.1:7447"], "has no protocol"),
    (["--gate", "auto", "--driver", "serial", "--port", "/dev/null"], "cannot put the robot"),
])
def test_bad_robot_arguments_fail_in_one_line(args, words):
    r = subprocess.run([PY, "-m", "sgoce_dist.cli", "robot", *args], env=env(), cwd=REPO,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr
    assert words in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_through_the_router_acl_workers_cannot_command_robots(procs, tmp_path):
    """deploy/zenoh/router-acl.json5: a worker's credentials can neither send the robot a
    request nor clear its e-stop; a coordinator can trip but not clear it; an operator can."""
    from tests.coordinator.helpers import router_acl_configs

    cfg = router_acl_configs(tmp_path, "robot:bpw\noperator:opw\n")
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    procs.start(["router", "--listen", ep, "--zenoh-config", cfg["router-acl.json5"],
                 "--log-level", "INFO"], tmp_path / "router.log")
    wait_for(lambda: "listening" in (tmp_path / "router.log").read_text(), 20, "the router")
    procs.start(["robot", "--connect", ep, "--run", "r6", "--id", "sect",
                 "--zenoh-set", 'transport/auth/usrpwd/user="robot"',
                 "--zenoh-set", 'transport/auth/usrpwd/password="bpw"'], tmp_path / "robot.log")

    check_acl(tmp_path, port, "r6", mode="client")


def test_a_serial_robot_with_bus_gate_and_operator_distance(procs, tmp_path):
    """The real-robot path without hardware: the serial driver on the emulator's pty, the
    supervisor process, the operator's gate over the bus and the distance typed in."""
    from sgoce_dist.robot.emulator import Emulator

    port = free_port()
    c = FakeCoordinator(port, "r7", robot_experiment(duration_cycles=100))
    with Emulator(inputs=lambda: {"VA": 10, "VB": 20, "A": 1, "B": 1},
                  realtime_priority=50 if RT else 0) as emu:
        log = open(tmp_path / "robot.log", "wb")  # noqa: SIM115 (closed by the OS at exit)
        p = subprocess.Popen([PY, "-m", "sgoce_dist.cli", "robot", "--driver", "serial",
                              "--port", emu.port, "--baud", "230400", "--gate", "bus",
                              "--position", "operator", "--connect", f"tcp/127.0.0.1:{port}",
                              "--run", "r7", "--id", "sect", *RT], env=env(), cwd=REPO,
                             stdin=subprocess.PIPE, stdout=log, stderr=subprocess.STDOUT,
                             start_new_session=True)
        procs.procs.append(p)
        try:
            rid = c.robots()[0]
            c.send(rid, champion_wire())
            wait_for(lambda: "start pose" in log_of(tmp_path), 20, "the gate prompt")
            assert not emu.received  # nothing moves before the operator says so
            c.put(P.key_robot_gate("r7", rid), P.make_gate("r7", rid, "tester"))
            wait_for(lambda: "distance walked" in log_of(tmp_path), 20, "the distance prompt")
            p.stdin.write(b"0.3\n")
            p.stdin.flush()
            m = c.receive(timeout=20)
            it = m["items"][0]
            assert m["t"] == "eval_res" and not it["failed"], it["reason"]
            assert it["fitness"] == 0.3 and it["terms"]["ticks"] == 100
            assert it["info"]["driver"] == "SerialDriver" and not emu.errors
        finally:
            c.close()
            p.terminate()
            p.wait(10)


def test_sigusr1_trips_the_estop_locally(procs, tmp_path):
    import os
    import signal

    port = free_port()
    c = FakeCoordinator(port, "r8", robot_experiment(duration_cycles=50))
    try:
        p = robot(procs, tmp_path, port, "r8")
        rid = c.robots()[0]
        os.kill(p.pid, signal.SIGUSR1)
        wait_for(lambda: "EMERGENCY STOP: SIGUSR1 (local)" in log_of(tmp_path), 10, "the trip")
        c.send(rid, champion_wire())
        m = c.receive(timeout=10)
        assert m["t"] == "eval_nack" and "e-stop latched (SIGUSR1 (local))" in \
            m["items"][0]["reason"]
    finally:
        c.close()
