"""A run through ``sgoce router``: coordinator and workers only reach the router."""

from __future__ import annotations

import json
import subprocess
import time
from collections import Counter
from pathlib import Path

import pytest
import zenoh

from sgoce_dist import protocol as P

from .helpers import (
    PY,
    REPO,
    check_complete,
    count_results,
    deploy_config,
    dispatched,
    env,
    free_port,
    label,
    router_acl_configs,
    wait_for,
    write_experiment,
)

pytestmark = pytest.mark.timeout(120)


def test_coordinator_and_workers_meet_through_a_router(procs, tmp_path):
    router_ep = f"tcp/127.0.0.1:{free_port()}"
    router = procs.start(["router", "--listen", router_ep], tmp_path / "router.log")
    wait_for(lambda: "listening on" in (tmp_path / "router.log").read_text(), 20, "router")
    for wid in ("wa", "wb"):   # they connect to the router, not to the coordinator
        procs.worker(router_ep, "rt", wid, tmp_path / f"{wid}.log")
    exp = write_experiment(tmp_path / "e.toml", kind="sleep", seconds=0.01)
    out = tmp_path / "out"
    # the coordinator listens on an address nobody is told about: all goes via the router
    r = subprocess.run([PY, "-m", "sgoce_dist.cli", "evolve", str(exp), "--budget", "120",
                        "--workers", "0", "--min-workers", "2", "--connect", router_ep,
                        "--listen", f"tcp/127.0.0.1:{free_port()}", "--run", "rt",
                        "--out", str(out), "--quiet"], env=env(), capture_output=True,
                       text=True, timeout=90)
    assert r.returncode == 0, r.stderr
    f = check_complete(out / "run.mcap", 128)
    by_worker = Counter(w for w, _e, _a in dispatched(f["records"]))
    assert set(by_worker) == {"wa", "wb"} and min(by_worker.values()) > 10, by_worker
    for wid in ("wa", "wb"):
        assert "serving run rt for coordinator c0" in (tmp_path / f"{wid}.log").read_text()
    assert router.poll() is None


def test_a_malformed_router_endpoint_is_one_line(tmp_path):
    r = subprocess.run([PY, "-m", "sgoce_dist.cli", "router", "--listen", "0.0.0.0:7447"],
                       env=env(), capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "e.g. tcp/0.0.0.0:7447" in r.stderr


def inject_then_check(router_ep: str, run: str, clients: list[tuple[dict, bool]],
                      coord, mcap: Path) -> None:
    """Each client (extra Zenoh config, whether it should connect) puts forged results
    and declares a fake worker token; the run (200 events of 8) still completes with
    nothing of theirs in the log: no rejection (it never reached the coordinator), no
    other worker, no forged fitness."""
    item = {"eval_id": 0, "attempt": 1, "fitness": 1e9, "terms": {}, "failed": False,
            "reason": "", "t_recv": 0.0, "t_start": 0.0, "t_end": 0.0}
    for extra, reaches in clients:
        cfg = P.zenoh_config(connect=[router_ep], mode="client",
                             extra={**extra, "connect/timeout_ms": 2000})
        try:
            s = zenoh.open(cfg)
        except zenoh.ZError:
            assert not reaches, extra
            continue
        with s:
            assert reaches and list(s.info.routers_zid()), extra
            for _ in range(3):
                s.put(P.key_results(run, "c0"), P.pack(P.make_eval_result(
                    run, "c0", "wa", [item])))
                s.liveliness().declare_token(P.key_alive_worker(run, "evil", "sim", 64))
            time.sleep(0.3)
    assert coord.wait(timeout=60) == 0
    f = check_complete(mcap, 208)
    assert f["summary"]["rejections"] == {}, f["summary"]["rejections"]
    assert {label(m["worker"]) for t, m in f["records"] if t == "/worker"} == {"wa"}
    assert max(m["fitness"] for t, m in f["records"] if t == "/result") < 1e9


def test_an_authenticating_router_serves_only_its_users(procs, tmp_path):
    """``deploy/zenoh/router-acl.json5``: the coordinator and the worker authenticate and
    the run completes; a client with no credentials or a wrong password cannot connect,
    and an authenticated user outside the ACL's subjects connects but injects nothing."""
    cfgs = router_acl_configs(tmp_path, "observer:opw\n")
    router_ep = f"tcp/127.0.0.1:{free_port()}"
    procs.start(["router", "--listen", router_ep, "--zenoh-config", cfgs["router-acl.json5"]],
                tmp_path / "router.log")
    wait_for(lambda: "listening on" in (tmp_path / "router.log").read_text(), 20, "router")
    procs.worker(router_ep, "acl", "wa", tmp_path / "wa.log", "--zenoh-config",
                 cfgs["worker-usrpwd.json5"])
    exp = write_experiment(tmp_path / "e.toml", kind="sleep", seconds=0.02)
    out = tmp_path / "out"
    coord = procs.start(["evolve", str(exp), "--budget", "200", "--workers", "0",
                         "--connect", router_ep, "--listen", f"tcp/127.0.0.1:{free_port()}",
                         "--zenoh-config", cfgs["coordinator-usrpwd.json5"], "--run", "acl",
                         "--out", str(out), "--quiet", "--flush-s", "0.1"],
                        tmp_path / "coord.log")
    mcap = out / "run.mcap"
    wait_for(lambda: mcap.exists() and count_results(mcap) > 10, 30, "first results")
    user, pw = "transport/auth/usrpwd/user", "transport/auth/usrpwd/password"
    inject_then_check(router_ep, "acl", [({user: "observer", pw: "opw"}, True), ({}, False),
                                          ({user: "worker", pw: "wrong"}, False)], coord, mcap)


def test_the_mtls_router_has_the_acl_routers_rules_with_certificate_subjects():
    acl, mtls = (zenoh.Config.from_file(str(REPO / "deploy" / "zenoh" / n))
                 for n in ("router-acl.json5", "router-mtls.json5"))
    for part in ("rules", "policies", "default_permission", "enabled"):
        path = f"access_control/{part}"
        assert acl.get_json(path) == mtls.get_json(path), part
    subjects = json.loads(mtls.get_json("access_control/subjects"))
    assert {s["id"]: s["cert_common_names"] for s in subjects} == {
        "coordinators": ["coordinator"], "workers": ["worker"], "robots": ["robot"],
        "monitors": ["monitor"], "operators": ["operator"]}
    assert not any(s.get("usernames") for s in subjects)


def test_an_mtls_router_admits_by_certificate_name(procs, tmp_path):
    """``deploy/zenoh/router-mtls.json5``: coordinator and worker show certificates whose
    common names the ACL knows, and the run completes through the router; a client without
    a certificate, or with one from another CA, cannot connect; one whose certificate's
    name is not in the ACL connects but injects nothing."""
    certs, other = tmp_path / "certs", tmp_path / "other"
    for d in (certs, other):
        subprocess.run(["sh", str(REPO / "deploy" / "gen-certs.sh"), str(d), "router",
                        "coordinator", "worker", "observer"], check=True, capture_output=True)
    subst = {"/etc/sgoce/certs": str(certs)}
    cfgs = {n: deploy_config(tmp_path, n, subst) for n in
            ("router-mtls.json5", "coordinator-router-mtls.json5", "worker-mtls.json5")}
    port = free_port()
    listen_ep, router_ep = f"tls/127.0.0.1:{port}", f"tls/localhost:{port}"
    procs.start(["router", "--listen", listen_ep, "--zenoh-config", cfgs["router-mtls.json5"]],
                tmp_path / "router.log")
    wait_for(lambda: "listening on" in (tmp_path / "router.log").read_text(), 20, "router")
    procs.worker(router_ep, "mt", "wa", tmp_path / "wa.log", "--zenoh-config",
                 cfgs["worker-mtls.json5"])
    exp = write_experiment(tmp_path / "e.toml", kind="sleep", seconds=0.02)
    out = tmp_path / "out"
    coord = procs.start(["evolve", str(exp), "--budget", "200", "--workers", "0",
                         "--connect", router_ep, "--zenoh-config",
                         cfgs["coordinator-router-mtls.json5"], "--run", "mt",
                         "--out", str(out), "--quiet", "--flush-s", "0.1"],
                        tmp_path / "coord.log")
    mcap = out / "run.mcap"
    wait_for(lambda: mcap.exists() and count_results(mcap) > 10, 30, "first results")
    tls = "transport/link/tls/"

    def client(d: Path | None, name: str = "observer") -> dict:
        c: dict = {tls + "root_ca_certificate": str(certs / "ca.pem")}
        if d is not None:
            c.update({tls + "connect_certificate": str(d / f"{name}.pem"),
                      tls + "connect_private_key": str(d / f"{name}.key"),
                      tls + "enable_mtls": True})
        return c

    inject_then_check(router_ep, "mt", [(client(certs), True), (client(None), False),
                                        (client(other, "worker"), False)], coord, mcap)


def test_one_worker_serves_two_runs_through_a_router(procs, tmp_path):
    router_ep = f"tcp/127.0.0.1:{free_port()}"
    procs.start(["router", "--listen", router_ep], tmp_path / "router.log")
    wait_for(lambda: "listening on" in (tmp_path / "router.log").read_text(), 20, "router")
    wlog = tmp_path / "w.log"
    procs.start(["worker", "--connect", router_ep, "--id", "wall", "--slots", "2",
                 "--log-level", "INFO"], wlog)
    wait_for(lambda: "every run it sees" in wlog.read_text(), 20, "worker ready")
    exp = write_experiment(tmp_path / "e.toml", kind="sleep", seconds=0.01)
    coords = {}
    for run in ("ra", "rb"):
        coords[run] = subprocess.Popen(
            [PY, "-m", "sgoce_dist.cli", "evolve", str(exp), "--budget", "100", "--workers",
             "0", "--min-workers", "1", "--connect", router_ep, "--listen",
             f"tcp/127.0.0.1:{free_port()}", "--run", run, "--out", str(tmp_path / run),
             "--quiet"], env=env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    for run, p in coords.items():
        assert p.wait(timeout=120) == 0, p.stderr.read().decode()
        f = check_complete(tmp_path / run / "run.mcap", 108)
        by_worker = Counter(w for w, _e, _a in dispatched(f["records"]))
        assert set(by_worker) == {"wall"}, by_worker
    text = wlog.read_text()
    for run in ("ra", "rb"):
        assert f"serving run {run} for coordinator c0" in text
    wait_for(lambda: wlog.read_text().count("no coordinator of run") == 2, 20,
             "the worker leaves both finished runs")


def test_islands_on_two_coordinators_exchange_migrants_through_a_router(procs, tmp_path):
    """Two coordinators of one run, one island each, that know only the router (they
    listen nowhere: Zenoh clients of it) and a worker that knows only the router: both
    runs are served and migrants pass both ways."""
    router_ep = f"tcp/127.0.0.1:{free_port()}"
    procs.start(["router", "--listen", router_ep], tmp_path / "router.log")
    wait_for(lambda: "listening on" in (tmp_path / "router.log").read_text(), 20, "router")
    exp = write_experiment(tmp_path / "e.toml", kind="sleep", seconds=0.005)
    common = ["--budget", "300", "--workers", "0", "--min-workers", "1", "--run", "isl",
              "--quiet", "--migrate-every", "50", "--connect", router_ep]
    procs.start(["worker", "--connect", router_ep, "--run", "isl", "--id", "wi",
                 "--slots", "2"], tmp_path / "w.log")
    coords = {}
    for me, base, to, seed in (("a", 0, 1, 1), ("b", 1, 0, 2)):
        coords[me] = procs.start(
            ["evolve", str(exp), *common, "--id", f"c{me}", "--island-base", str(base),
             "--migrate-to", str(to), "--out", str(tmp_path / me), "--seed", str(seed)],
            tmp_path / f"{me}.log")  # no --listen: a client of the router
    for me, p in coords.items():
        assert p.wait(timeout=90) == 0, (tmp_path / f"{me}.log").read_text()
    for me, other in (("a", "cb"), ("b", "ca")):
        f = check_complete(tmp_path / me / "run.mcap", 308)
        inc = [m for t, m in f["records"] if t == "/migration" and m["direction"] == "in"]
        assert inc and all(m["coordinator"] == other for m in inc), inc
