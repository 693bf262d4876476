"""Coordinator and a worker in separate network namespaces joined by a veth link; the link
is cut mid-run (partition) and restored. Needs root and `ip netns`; skipped otherwise."""

from __future__ import annotations

import os
import random
import shutil

import pytest

from .helpers import (
    check_complete,
    count_results,
    dispatched,
    label,
    records,
    sh,
    wait_for,
    write_experiment,
)

pytestmark = pytest.mark.timeout(60)


@pytest.fixture
def netns():
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("network namespaces need root and iproute2")
    tag = f"{os.getpid() % 10000}{random.randint(0, 99)}"
    nc, nw = f"sgc{tag}", f"sgw{tag}"
    net = f"10.{random.randint(100, 250)}.{random.randint(0, 250)}"
    r = sh("ip", "netns", "add", nc)
    if r.returncode != 0:
        pytest.skip(f"ip netns unavailable: {r.stderr.strip()}")
    try:
        steps = [("ip", "netns", "add", nw),
                 ("ip", "link", "add", f"vc{tag}", "type", "veth", "peer", "name", f"vw{tag}"),
                 ("ip", "link", "set", f"vc{tag}", "netns", nc),
                 ("ip", "link", "set", f"vw{tag}", "netns", nw),
                 ("ip", "-n", nc, "addr", "add", f"{net}.1/24", "dev", f"vc{tag}"),
                 ("ip", "-n", nw, "addr", "add", f"{net}.2/24", "dev", f"vw{tag}"),
                 ("ip", "-n", nc, "link", "set", f"vc{tag}", "up"),
                 ("ip", "-n", nw, "link", "set", f"vw{tag}", "up"),
                 ("ip", "-n", nc, "link", "set", "lo", "up"),
                 ("ip", "-n", nw, "link", "set", "lo", "up")]
        for st in steps:
            r = sh(*st)
            if r.returncode != 0:
                pytest.skip(f"cannot set up namespaces ({' '.join(st)}): {r.stderr.strip()}")
        yield {"nc": nc, "nw": nw, "coord_ip": f"{net}.1", "link": (nw, f"vw{tag}")}
    finally:
        sh("ip", "netns", "del", nc)
        sh("ip", "netns", "del", nw)


def test_partitioned_worker(procs, tmp_path, netns):
    exp = write_experiment(tmp_path / "e.toml", kind="sleep", seconds=0.02)
    ep = f"tcp/{netns['coord_ip']}:7447"
    out = tmp_path / "out"
    in_c = ["ip", "netns", "exec", netns["nc"]]
    in_w = ["ip", "netns", "exec", netns["nw"]]
    coord = procs.start(["evolve", str(exp), "--budget", "300", "--workers", "0", "--listen", ep,
                         "--out", str(out), "--run", "ns", "--quiet", "--flush-s", "0.1",
                         "--lease-ms", "1000", "--deadline", "30", "--log-level", "INFO"],
                        tmp_path / "coord.log", prefix=in_c)
    procs.worker(ep, "ns", "remote", tmp_path / "remote.log", "--lease-ms", "1000", prefix=in_w)
    procs.worker(ep, "ns", "local", tmp_path / "local.log", "--lease-ms", "1000", prefix=in_c)
    mcap = out / "run.mcap"
    wait_for(lambda: mcap.exists() and len({label(m["worker"]) for t, m in records(mcap)
                                            if t == "/result"}) == 2, 20, "both workers serve")
    nw, dev = netns["link"]
    assert sh("ip", "-n", nw, "link", "set", dev, "down").returncode == 0   # cut the link
    wait_for(lambda: any(t == "/worker" and m["event"] == "left" and label(m["worker"]) == "remote"
                         for t, m in records(mcap)), 10, "partitioned worker dropped")
    n_cut = count_results(mcap)
    assert sh("ip", "-n", nw, "link", "set", dev, "up").returncode == 0     # heal it
    # the worker keeps retrying its connection: it comes back as a new transport
    wait_for(lambda: sum(1 for t, m in records(mcap) if t == "/worker" and m["event"] == "joined"
                         and label(m["worker"]) == "remote") == 2, 15, "remote worker rejoined")
    assert coord.wait(timeout=40) == 0, (tmp_path / "coord.log").read_text()
    f = check_complete(mcap, 308)
    ev = [(label(m["worker"]), m["event"]) for t, m in f["records"] if t == "/worker"]
    assert ("remote", "left") in ev
    assert any(a >= 2 for _, _, a in dispatched(f["records"]))
    assert n_cut < 308
    recs = f["records"]
    rejoin = [i for i, (t, m) in enumerate(recs) if t == "/worker" and m["event"] == "joined"
              and label(m["worker"]) == "remote"][1]
    assert any(t == "/result" and label(m["worker"]) == "remote" for t, m in recs[rejoin:])
