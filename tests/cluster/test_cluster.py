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
from collections import Counter

import pytest

from ..coordinator.helpers import (
    check_complete,
    count_results,
    dispatched,
    label,
    records,
    wait_for,
    write_experiment,
)

pytestmark = pytest.mark.timeout(120)
HOSTS = ("router", "coord", "w1", "w2", "w3", "w4")


def sh(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(list(args), capture_output=True, text=True, timeout=10)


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
        yield {"ns": ns, "router": f"tcp/{net}.1:7447", "coord_ip": f"{net}.2"}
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
