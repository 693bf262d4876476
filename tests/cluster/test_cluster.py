"""A cluster on one machine: a router, a coordinator and four workers, each in its own
network namespace on one bridge, so each is a host with its own address that reaches the
others only over the network. Workers join late and leave mid-run. Needs root and
iproute2 (`ip netns`); skipped with the reason otherwise."""

from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys
from collections import Counter

import pytest

from ..coordinator.helpers import (
    check_complete,
    count_results,
    dispatched,
    env,
    label,
    records,
    router_acl_configs,
    sh,
    wait_for,
    write_experiment,
)

pytestmark = pytest.mark.timeout(240)
HOSTS = ("router", "coord", "w1", "w2", "w3", "w4")


@pytest.fixture
def cluster():
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("the cluster test needs root and iproute2 (network namespaces)")
    tag = f"{os.getpid() % 1000}{random.randint(0, 99)}"
    net = f"10.{random.randint(100, 250)}.{random.randint(0, 250)}"
    ns = {h: f"sg{h[:2]}{h[-1]}{tag}" for h in HOSTS}
    made: list[str] = []
    try:
        for h in HOSTS:
            r = sh("ip", "netns", "add", ns[h])
            if r.returncode != 0:
                pytest.skip(f"ip netns unavailable: {r.stderr.strip()}")
            made.append(ns[h])
            assert sh("ip", "-n", ns[h], "link", "set", "lo", "up").returncode == 0
        rt = ns["router"]
        steps = [("ip", "-n", rt, "link", "add", "br0", "type", "bridge"),
                 ("ip", "-n", rt, "link", "set", "br0", "up"),
                 ("ip", "-n", rt, "addr", "add", f"{net}.1/24", "dev", "br0")]
        for k, h in enumerate(HOSTS[1:], start=2):   # each host: a veth into the bridge
            a, b = f"v{k}{tag}", f"b{k}{tag}"
            steps += [("ip", "link", "add", a, "type", "veth", "peer", "name", b),
                      ("ip", "link", "set", a, "netns", ns[h]),
                      ("ip", "link", "set", b, "netns", rt),
                      ("ip", "-n", rt, "link", "set", b, "master", "br0"),
                      ("ip", "-n", rt, "link", "set", b, "up"),
                      ("ip", "-n", ns[h], "addr", "add", f"{net}.{k}/24", "dev", a),
                      ("ip", "-n", ns[h], "link", "set", a, "up")]
        for st in steps:
            r = sh(*st)
            if r.returncode != 0:
                pytest.skip(f"cannot build the cluster ({' '.join(st)}): {r.stderr.strip()}")
        yield {"ns": ns, "router": f"tcp/{net}.1:7447", "coord_ip": f"{net}.2",
               "dev": {h: f"v{k}{tag}" for k, h in enumerate(HOSTS[1:], start=2)}}
    finally:
        for n in made:
            sh("ip", "netns", "del", n)


def test_a_run_across_six_hosts_with_workers_joining_and_leaving(procs, tmp_path, cluster):
    ns, router = cluster["ns"], cluster["router"]

    def on(host: str) -> list[str]:
        return ["ip", "netns", "exec", ns[host]]

    procs.start(["router", "--listen", router], tmp_path / "router.log", prefix=on("router"))
    wait_for(lambda: "listening on" in (tmp_path / "router.log").read_text(), 20, "router")
    exp = write_experiment(tmp_path / "e.toml", kind="sleep", seconds=0.02)
    out = tmp_path / "out"
    procs.start(["evolve", str(exp), "--budget", "400", "--workers", "0", "--min-workers", "3",
                 "--connect", router, "--listen", f"tcp/{cluster['coord_ip']}:7447",
                 "--run", "cl", "--out", str(out), "--quiet", "--flush-s", "0.1",
                 "--window", "8", "--log-level", "INFO"],
                tmp_path / "coord.log", prefix=on("coord"))
    workers = {w: procs.worker(router, "cl", w, tmp_path / f"{w}.log", prefix=on(w))
               for w in ("w1", "w2", "w3")}
    mcap = out / "run.mcap"
    wait_for(lambda: mcap.exists() and count_results(mcap) > 60, 40, "first results")
    workers["w4"] = procs.worker(router, "cl", "w4", tmp_path / "w4.log", prefix=on("w4"))
    wait_for(lambda: "w4" in {label(m["worker"]) for t, m in records(mcap) if t == "/result"},
             30, "the late worker to serve")
    workers["w2"].send_signal(signal.SIGTERM)                # one machine leaves mid-run
    assert workers["w2"].wait(timeout=30) == 0
    wait_for(lambda: (out / "summary.json").exists(), 90, "the run to finish")
    f = check_complete(mcap, 408)                            # every id told exactly once
    served = Counter(w for w, _e, _a in dispatched(f["records"]))
    assert set(served) == {"w1", "w2", "w3", "w4"}, served
    events = [(label(m["worker"]), m["event"]) for t, m in f["records"] if t == "/worker"]
    assert ("w2", "leaving") in events and ("w4", "joined") in events


def test_faults_across_hosts_with_authentication_and_an_exact_result(procs, tmp_path, cluster):
    """Over TLS, with the router's user/password ACL on: a worker host's link is cut and
    restored, the router is killed and restarted, a client without credentials (but with
    the CA) tries to join; the run still integrates every evaluation once and, in ordered
    mode, ends in the state of the same run on one machine, bit for bit."""
    ns = cluster["ns"]
    router = cluster["router"].replace("tcp/", "tls/")  # its certificate names its IP
    cfg = router_acl_configs(tmp_path, router_name=router[4:].rsplit(":", 1)[0])

    def on(host: str) -> list[str]:
        return ["ip", "netns", "exec", ns[host]]

    def start_router(k: int):
        log = tmp_path / f"router{k}.log"
        p = procs.start(["router", "--listen", router, "--zenoh-config",
                         cfg["router-acl.json5"]], log, prefix=on("router"))
        wait_for(lambda: "listening on" in log.read_text(), 20, "router")
        return p

    rt = start_router(0)
    exp = write_experiment(tmp_path / "e.toml", kind="sleep", seconds=0.02)
    common = ["--budget", "400", "--window", "8", "--seed", "7"]
    out = tmp_path / "out"
    procs.start(["evolve", str(exp), *common, "--workers", "0", "--min-workers", "4",
                 "--connect", router, "--listen", f"tcp/{cluster['coord_ip']}:7447",
                 "--zenoh-config", cfg["coordinator-usrpwd.json5"], "--lease-ms", "1000",
                 "--deadline", "20", "--run", "fx", "--out", str(out), "--quiet",
                 "--flush-s", "0.1"], tmp_path / "coord.log", prefix=on("coord"))
    for w in ("w1", "w2", "w3", "w4"):
        procs.worker(router, "fx", w, tmp_path / f"{w}.log", "--lease-ms", "1000",
                     "--zenoh-config", cfg["worker-usrpwd.json5"], prefix=on(w))
    mcap = out / "run.mcap"
    wait_for(lambda: mcap.exists() and count_results(mcap) > 50, 40, "first results")
    # a worker host drops off the network, then comes back
    dev = cluster["dev"]["w3"]
    assert sh("ip", "-n", ns["w3"], "link", "set", dev, "down").returncode == 0
    wait_for(lambda: any(t == "/worker" and m["event"] == "left" and label(m["worker"]) == "w3"
                         for t, m in records(mcap)), 20, "the cut worker to be dropped")
    assert sh("ip", "-n", ns["w3"], "link", "set", dev, "up").returncode == 0
    # the router dies and is restarted on the same address
    n_before = count_results(mcap)
    os.killpg(rt.pid, signal.SIGKILL)
    rt.wait(timeout=10)
    start_router(1)
    wait_for(lambda: count_results(mcap) > n_before + 20, 40, "results after the restart")
    # a client without credentials cannot join through the router
    anon = subprocess.run([*on("w4"), sys.executable, "-c", (
        "import zenoh,sys; from sgoce_dist import protocol as P\n"
        f"c=P.zenoh_config(connect=['{router}'], mode='client', "
        "extra={'connect/timeout_ms': 2000, 'transport/link/tls/root_ca_certificate': "
        f"'{tmp_path / 'certs' / 'ca.pem'}'}})\n"
        "try:\n    zenoh.open(c)\nexcept zenoh.ZError:\n    sys.exit(3)\n")],
        capture_output=True, text=True, timeout=30, env=env())
    assert anon.returncode == 3, anon.stderr[-500:]
    wait_for(lambda: (out / "summary.json").exists(), 90, "the run to finish")
    f = check_complete(mcap, 408)
    events = [(label(m["worker"]), m["event"]) for t, m in f["records"] if t == "/worker"]
    assert ("w3", "left") in events
    joins = Counter(w for w, e in events if e == "joined")
    assert all(joins[w] >= 2 for w in ("w1", "w2", "w3", "w4")), events  # all came back
    # the same run on one machine, in-process workers, no network
    ref = tmp_path / "ref"
    r = subprocess.run([sys.executable, "-m", "sgoce_dist.cli", "evolve", str(exp), *common,
                        "--workers", "2", "--out", str(ref), "--quiet"], env=env(),
                       capture_output=True, text=True, timeout=90)
    assert r.returncode == 0, r.stderr

    def final(p):
        return [m for t, m in records(p) if t == "/snapshot"][-1]["state"]

    assert final(mcap) == final(ref / "run.mcap")
