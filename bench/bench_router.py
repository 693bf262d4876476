"""Throughput through ``sgoce router``: N worker processes against one.

A router, a coordinator (no local workers, connected to the router) and N worker
processes (connected to the router only), with the ``sleep`` evaluator (a CPU-free
evaluation of fixed duration). For each N the run's rate is measured from its log (first
to last result) and compared with N times the one-worker rate.

    .venv/bin/python bench/bench_router.py [--workers 1 4 32] [--seconds 0.05] [--slots 1]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PY = sys.executable


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(args: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen([PY, "-m", "sgoce_dist.cli", *args], stdout=open(log, "wb"),  # noqa: SIM115
                            stderr=subprocess.STDOUT, start_new_session=True,
                            env={**os.environ, "RERUN_ANALYTICS": "0"})


def stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()


def rate(mcap: Path) -> tuple[float, int, float]:
    """Results per second from first to last result, their count, and the sustained rate
    over the middle 80 % of the results (start-up and the last stragglers left out)."""
    from sgoce_dist.coordinator.log import read_log

    ts = [t for topic, _m, t in read_log(mcap) if topic == "/result"]
    a, b = len(ts) // 10, len(ts) * 9 // 10
    steady = (b - a) / ((ts[b] - ts[a]) / 1e9) if b > a and ts[b] > ts[a] else float("nan")
    return (len(ts) - 1) / ((ts[-1] - ts[0]) / 1e9), len(ts), steady


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of a live process (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def one(n: int, seconds: float, slots: int, budget: int, d: Path, extra: list[str]) -> float:
    exp = d / "e.toml"
    exp.write_text(f"""[experiment]
name = "routerbench"
[setup]
builder = "locomotion"
[evolution]
pop_size = 100
[evaluator]
kind = "sleep"
seconds = {seconds}
""")
    router = f"tcp/127.0.0.1:{free_port()}"
    procs = [start(["router", "--listen", router, "--log-level", "WARNING"], d / "router.log")]
    try:
        time.sleep(1.0)
        for k in range(n):
            procs.append(start(["worker", "--connect", router, "--run", f"rb{n}", "--slots",
                                str(slots), "--id", f"w{k}", "--log-level", "WARNING"],
                               d / f"w{k}.log"))
        out = d / f"out{n}"
        time.sleep(5.0)   # the workers' start-up (imports, sessions) is not counted
        idle = [cpu_s(p.pid) for p in procs]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        r = subprocess.run([PY, "-m", "sgoce_dist.cli", "evolve", str(exp), "--budget",
                            str(budget), "--workers", "0", "--min-workers", str(n),
                            "--connect", router, "--run", f"rb{n}", "--out", str(out),
                            "--quiet", "--depth", "2", "--window", "1000000",
                            "--unordered", *extra], capture_output=True, text=True, timeout=1800)
        if r.returncode != 0:
            raise SystemExit(f"N = {n}: the run failed: {r.stderr[-500:]}")
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        coord = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
        used = [cpu_s(p.pid) - c for p, c in zip(procs, idle, strict=True)]
        router, workers = used[0], sum(used[1:])
        ev, count, steady = rate(out / "run.mcap")
        msgs = json.loads((out / "summary.json").read_text())["messages_out"]
        print(f"  {msgs} request messages ({count / max(1, msgs):.1f} evaluations each)")
        print(f"  CPU per evaluation: coordinator {1e3 * coord / count:.2f} ms, router "
              f"{1e3 * router / count:.2f} ms, workers {1e3 * workers / count:.2f} ms "
              f"(the coordinator's start-up included); sustained over the middle 80 % of "
              f"the results: {steady:.1f} evaluations/s", flush=True)
        return ev
    finally:
        stop(procs)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, nargs="+", default=[1, 4, 32])
    p.add_argument("--seconds", type=float, default=0.05)
    p.add_argument("--slots", type=int, default=1)
    p.add_argument("--evals-per-slot", type=int, default=60,
                   help="budget = this x workers x slots (so each N runs about as long)")
    p.add_argument("--topup", type=float, nargs="+", default=[None],
                   help="the coordinator's --topup; several values run one after the other")
    a = p.parse_args()
    base = None
    with tempfile.TemporaryDirectory() as tmp:
        for topup in a.topup:
            extra = [] if topup is None else ["--topup", str(topup)]
            for n in a.workers:
                d = Path(tmp) / f"n{n}t{topup}"
                d.mkdir()
                r = one(n, a.seconds, a.slots, a.evals_per_slot * n * a.slots, d, extra)
                base = r if base is None and n == a.workers[0] else base
                ideal = base * n / a.workers[0]
                print(f"N = {n:3d} workers x {a.slots} slots, {a.seconds} s evaluations"
                      f"{'' if topup is None else f', topup {topup}'}: {r:7.1f} "
                      f"evaluations/s = {r / ideal:.2f} x N x the {a.workers[0]}-worker "
                      f"rate ({base:.1f}/s)", flush=True)


if __name__ == "__main__":
    main()
