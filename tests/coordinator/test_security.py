"""Security: user/password auth + ACL, and mTLS, with the documented deploy/ configs.

A peer without credentials (or with credentials but no rights) can neither inject results
into the coordinator nor reach workers: the run completes and the coordinator's log shows
no message from it at all (it never got past Zenoh), while real workers are served.
"""

from __future__ import annotations

import subprocess
import time

import pytest
import zenoh

from sgoce_dist import protocol as P

from .helpers import (
    REPO,
    check_complete,
    count_results,
    deploy_config,
    free_port,
    label,
    wait_for,
    write_experiment,
)

pytestmark = pytest.mark.timeout(60)
DEPLOY = REPO / "deploy" / "zenoh"


def inject(endpoint: str, extra: dict, run: str) -> int:
    """Try to inject; returns how many peers the injector got connected to."""
    item = {"eval_id": 0, "attempt": 1, "fitness": 1e9, "terms": {}, "failed": False,
            "reason": "", "t_recv": 0.0, "t_start": 0.0, "t_end": 0.0}
    with zenoh.open(P.zenoh_config(connect=[endpoint], extra=extra)) as s:
        t_end = time.monotonic() + 1.5
        while time.monotonic() < t_end and not list(s.info.peers_zid()):
            time.sleep(0.05)
        for _ in range(3):
            s.put(P.key_results(run, "c0"), b"\xc1 garbage")
            s.put(P.key_results(run, "c0"),
                  P.pack(P.make_eval_result(run, "c0", "wa", [item])))
            s.liveliness().declare_token(P.key_alive_worker(run, "evil", "sim", 64))
        time.sleep(0.3)
        return len(list(s.info.peers_zid()))


def run_secure(procs, tmp_path, ep, coord_cfg, worker_cfg, injectors, run):
    exp = write_experiment(tmp_path / "e.toml", kind="sleep", seconds=0.05)
    out = tmp_path / "out"
    coord = procs.start(["evolve", str(exp), "--budget", "120", "--workers", "0", "--listen", ep,
                         "--out", str(out), "--run", run, "--quiet", "--flush-s", "0.1",
                         "--zenoh-config", coord_cfg, "--log-level", "INFO"],
                        tmp_path / "coord.log")
    procs.worker(ep.replace("127.0.0.1", "localhost") if ep.startswith("tls") else ep, run,
                 "wa", tmp_path / "wa.log", "--zenoh-config", worker_cfg)
    mcap = out / "run.mcap"
    wait_for(lambda: mcap.exists() and count_results(mcap) > 10, 20, "first results")
    for extra, connects in injectors:
        n = inject(ep.replace("127.0.0.1", "localhost") if ep.startswith("tls") else ep, extra,
                   run)
        assert n == connects, (extra, n)
    assert coord.poll() is None  # the coordinator was up during all the injections
    assert coord.wait(timeout=40) == 0, (tmp_path / "coord.log").read_text()
    f = check_complete(mcap, 128)
    assert f["summary"]["rejections"] == {}, f["summary"]["rejections"]
    workers = {label(m["worker"]) for t, m in f["records"] if t == "/worker"}
    assert workers == {"wa"}
    assert {label(m["worker"]) for t, m in f["records"] if t == "/result"} == {"wa"}
    return f


def test_usrpwd_and_acl(procs, tmp_path):
    cred = tmp_path / "credentials.txt"
    cred.write_text("coordinator:cpw\nworker:wpw\nobserver:opw\n")
    cred.chmod(0o600)
    subst = {"/etc/sgoce/credentials.txt": str(cred),
             "CHANGE-ME-coordinator-password": "cpw", "CHANGE-ME-worker-password": "wpw"}
    coord_cfg = deploy_config(tmp_path, "coordinator-acl.json5", subst)
    worker_cfg = deploy_config(tmp_path, "worker-usrpwd.json5", subst)
    user = "transport/auth/usrpwd/user"
    pw = "transport/auth/usrpwd/password"
    injectors = [({user: "observer", pw: "opw"}, 1),     # connects, but the ACL denies it
                 ({}, 0),                                # no credentials: cannot connect
                 ({user: "worker", pw: "wrong"}, 0)]     # wrong password: cannot connect
    run_secure(procs, tmp_path, f"tcp/127.0.0.1:{free_port()}", coord_cfg, worker_cfg,
               injectors, "sec1")


def test_mtls(procs, tmp_path):
    certs = tmp_path / "certs"
    subprocess.run(["sh", str(REPO / "deploy" / "gen-certs.sh"), str(certs), "coordinator",
                    "worker"], check=True, capture_output=True)
    other = tmp_path / "other"   # a certificate from another CA
    subprocess.run(["sh", str(REPO / "deploy" / "gen-certs.sh"), str(other), "coordinator",
                    "worker"], check=True, capture_output=True)
    subst = {"/etc/sgoce/certs": str(certs)}
    coord_cfg = deploy_config(tmp_path, "coordinator-mtls.json5", subst)
    worker_cfg = deploy_config(tmp_path, "worker-mtls.json5", subst)
    tls = "transport/link/tls/"
    injectors = [({tls + "root_ca_certificate": str(certs / "ca.pem")}, 0),  # no client cert
                 ({tls + "root_ca_certificate": str(certs / "ca.pem"),       # another CA's
                   tls + "connect_certificate": str(other / "worker.pem"),
                   tls + "connect_private_key": str(other / "worker.key"),
                   tls + "enable_mtls": True}, 0)]
    run_secure(procs, tmp_path, f"tls/127.0.0.1:{free_port()}", coord_cfg, worker_cfg,
               injectors, "sec2")


def test_default_is_loopback_without_scouting():
    cfg = P.zenoh_config()
    assert cfg.get_json("scouting/multicast/enabled") == "false"
    assert cfg.get_json("listen/endpoints") == "[]"   # not Zenoh's tcp/[::]:0
    for name in ("coordinator-acl.json5", "worker-usrpwd.json5", "coordinator-mtls.json5",
                 "worker-mtls.json5", "router-acl.json5", "coordinator-usrpwd.json5",
                 "router-mtls.json5", "coordinator-router-mtls.json5"):
        zenoh.Config.from_file(str(DEPLOY / name))    # the shipped configs parse
