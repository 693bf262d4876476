"""A router killed and restarted mid-run: how long until results flow again, and whether
any evaluation is lost or told twice.

A router, a coordinator and ``--workers`` worker processes connected to the router only
(the ``sleep`` evaluator). Once ``--before`` results are in the log, the router gets
SIGKILL and a new one starts on the same address after ``--down`` seconds. From the log:
the gap from the restart (and from the kill) to the first result integrated after it, and
whether every evaluation id was integrated exactly once.

    .venv/bin/python bench/bench_router_restart.py [--workers 4] [--down 0] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_router import PY, free_port, start, stop  # noqa: E402


def results(mcap: Path) -> list[tuple[int, int]]:
    """(log time ns, eval id) of every /result and /failure so far (a live log is read
    up to its last complete chunk)."""
    from sgoce_dist.coordinator.log import read_log

    if not mcap.exists():
        return []
    return [(t, m["eval_id"]) for topic, m, t in read_log(mcap)
            if topic in ("/result", "/failure")]


def one(workers: int, down: float, before: int, budget: int, d: Path) -> dict:
    exp = d / "e.toml"
    exp.write_text('[experiment]\nname = "restartbench"\n[setup]\nbuilder = "locomotion"\n'
                   '[evolution]\npop_size = 50\n[evaluator]\nkind = "sleep"\n'
                   'seconds = 0.05\n')
    router = f"tcp/127.0.0.1:{free_port()}"
    procs = [start(["router", "--listen", router, "--log-level", "WARNING"], d / "r0.log")]
    out = d / "out"
    coord = None
    try:
        time.sleep(1.0)
        for k in range(workers):
            procs.append(start(["worker", "--connect", router, "--run", "rr", "--id", f"w{k}",
                                "--log-level", "WARNING"], d / f"w{k}.log"))
        coord = subprocess.Popen(
            [PY, "-m", "sgoce_dist.cli", "evolve", str(exp), "--budget", str(budget),
             "--workers", "0", "--min-workers", str(workers), "--connect", router,
             "--run", "rr", "--out", str(out), "--quiet", "--flush-s", "0.1"],
            stdout=open(d / "coord.log", "wb"), stderr=subprocess.STDOUT,  # noqa: SIM115
            start_new_session=True, env={**os.environ, "RERUN_ANALYTICS": "0"})
        mcap = out / "run.mcap"
        t_end = time.monotonic() + 300
        while len(results(mcap)) < before:
            if time.monotonic() > t_end or coord.poll() is not None:
                raise SystemExit(f"no {before} results (see {d})")
            time.sleep(0.2)
        t_kill = time.time_ns()
        os.killpg(procs[0].pid, signal.SIGKILL)
        procs[0].wait()
        time.sleep(down)
        t_restart = time.time_ns()
        procs[0] = start(["router", "--listen", router, "--log-level", "WARNING"], d / "r1.log")
        coord.wait(timeout=600)
        if coord.returncode != 0:
            raise SystemExit(f"the run failed (rc {coord.returncode}, see {d / 'coord.log'})")
    finally:
        stop(procs + ([coord] if coord is not None else []))
    told = results(out / "run.mcap")
    after = [t for t, _ in told if t > t_restart]
    counts = Counter(e for _, e in told)
    import json

    planned = json.loads((out / "summary.json").read_text())["evaluations_planned"]
    return {"gap_restart_s": (min(after) - t_restart) / 1e9 if after else float("nan"),
            "gap_kill_s": (min(after) - t_kill) / 1e9 if after else float("nan"),
            "told": len(told), "planned": planned,
            "twice": sum(1 for n in counts.values() if n > 1),
            "complete": sorted(counts) == list(range(planned))}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, default=4)
    p.add_argument("--down", type=float, default=0.0, help="seconds without a router")
    p.add_argument("--before", type=int, default=300, help="results before the kill")
    p.add_argument("--budget", type=int, default=1500)
    p.add_argument("--repeat", type=int, default=3)
    a = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(a.repeat):
            d = Path(tmp) / f"r{k}"
            d.mkdir()
            r = one(a.workers, a.down, a.before, a.budget, d)
            print(f"run {k}: results again {r['gap_restart_s']:.2f} s after the restart "
                  f"({r['gap_kill_s']:.2f} s after the kill, router down {a.down:g} s); "
                  f"{r['told']} told of {r['planned']} planned, {r['twice']} twice, "
                  f"every id once: {r['complete']}", flush=True)


if __name__ == "__main__":
    main()
