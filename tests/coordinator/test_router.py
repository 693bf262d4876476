"""A run through ``sgoce router``: coordinator and workers only reach the router."""

from __future__ import annotations

import subprocess
from collections import Counter

import pytest

from .helpers import PY, check_complete, dispatched, env, free_port, wait_for, write_experiment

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
