"""Runtime benchmarks (prints figures; not a test). Real Zenoh on loopback, real processes.

1. coordinator offspring/s: null evaluator, MCAP logging on, real Evolver (target >= 2000/s)
2. scaling: 1 vs 2 workers on 2 cores with a CPU-bound evaluator (target >= 1.8x)
3. 64 simulated workers with fixed-duration evaluations (target >= 0.9 of ideal)
4. ordered vs unordered throughput (the setup of 3, and of 1)
5. slots of one worker process with the MuJoCo evaluator: threads vs spawned processes

usage: python bench/bench_runtime.py [--only 1,2,3,4] [--quick] [--profile]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sgoce_dist.coordinator.evolver import make_evolver  # noqa: E402
from sgoce_dist.coordinator.local import free_port, spawn_workers, stop_workers  # noqa: E402
from sgoce_dist.coordinator.log import RunLog  # noqa: E402
from sgoce_dist.coordinator.node import Coordinator  # noqa: E402
from sgoce_dist.coordinator.settings import RuntimeConfig  # noqa: E402


def experiment(kind: str, pop: int = 50, **ev) -> dict:
    return {"experiment": {"name": "bench"}, "setup": {"builder": "locomotion"},
            "evolution": {"pop_size": pop}, "evaluator": {"kind": kind, **ev}}


def run(exp: dict, *, budget: int, workers: int, slots: int = 1, mode: str = "ordered",
        window: int = 256, depth: int = 2, log: bool = True, batch: int = 64,
        profile: bool = False, pool: str = "auto") -> dict:
    """One run; the coordinator waits for all workers, rate measured from the first result
    to the end (startup excluded), and over 10-90% of the evaluations (steady state)."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    run_id = f"bench{os.getpid()}{int(time.time() * 1000) % 100000}"
    ev, rc = make_evolver(exp, seed=1, budget=budget, mode=mode, window=window)
    tmp = tempfile.mkdtemp(prefix="sgoce-bench-")
    rl = RunLog(Path(tmp) / "run.mcap") if log else None
    coord = Coordinator(exp, ev, run=run_id, seed=1, budget=budget, mode=mode, window=window,
                        runlog=rl, listen=[ep], result_cls=rc,
                        runtime=RuntimeConfig(depth=depth, batch_max=batch, snapshot_s=5.0,
                                              min_workers=workers))
    procs = spawn_workers(workers, ep, run_id, slots, None, None, "WARNING",
                          ["--pool", pool])
    first: dict = {}
    orig = coord._tell
    total = ev.total
    marks = {int(total * 0.1): "t10", int(total * 0.9): "t90"}

    def tell(eid, r, replaying=False):
        n = coord.stats.integrated
        if "t" not in first and n == 0:
            first["t"] = time.perf_counter()
            first["cpu"] = time.process_time()
            first["main"] = time.thread_time()
        if n in marks:
            first[marks[n]] = time.perf_counter()
        return orig(eid, r, replaying)

    coord._tell = tell
    prof = None
    if profile:
        import cProfile
        prof = cProfile.Profile()
        prof.enable()
    try:
        summary = coord.serve()
    finally:
        if prof:
            prof.disable()
        stop_workers(procs)
        if rl:
            rl.close()
    t = time.perf_counter() - first["t"]
    cpu = time.process_time() - first["cpu"]
    main_cpu = time.thread_time() - first["main"]
    if prof:
        import pstats
        pstats.Stats(prof).sort_stats("cumulative").print_stats(25)
        pstats.Stats(prof).sort_stats("tottime").print_stats(25)
        prof.dump_stats("/tmp/bench1.prof")
    n = summary["integrated"]
    busy = None
    if rl:
        from sgoce_dist.coordinator.log import read_log

        res = [m for topic, m, _ in read_log(rl.path) if topic == "/result"]
        ev_time = sum(m["t_end"] - m["t_start"] for m in res)
        busy = {"mean_eval_s": ev_time / max(1, len(res)),
                "busy": ev_time / (t * max(1, workers * slots))}
    steady = (int(total * 0.9) - int(total * 0.1)) / (first["t90"] - first["t10"])
    return {"evals": n, "seconds": t, "rate": (n - 1) / t, "steady": steady, "summary": summary,
            "busy": busy, "cpu_us": 1e6 * cpu / max(1, n),
            "main_us": 1e6 * main_cpu / max(1, n)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--only", default="1,2,3,4,5")
    p.add_argument("--quick", action="store_true", help="smaller budgets")
    p.add_argument("--profile", action="store_true", help="cProfile the coordinator (bench 1)")
    p.add_argument("--sim-procs", type=int, default=8,
                   help="processes for the 64 simulated workers (64 = one process each)")
    args = p.parse_args(argv)
    only = {int(x) for x in args.only.split(",")}
    q = 0.3 if args.quick else 1.0
    print(f"host: {os.cpu_count()} cores; Zenoh over tcp/127.0.0.1; MCAP logging on")

    if 1 in only:
        for w in (1, 2):
            r = run(experiment("null"), budget=int(20000 * q), workers=w, profile=args.profile)
            print(f"[1] coordinator, null evaluator, {w} worker(s), ordered W=256: "
                  f"{r['rate']:8.0f} offspring/s  ({r['evals']} evals in {r['seconds']:.2f}s, "
                  f"{r['summary']['messages_out']} request messages; coordinator CPU "
                  f"{r['cpu_us']:.0f} us per offspring, all its threads; "
                  f"{r['main_us']:.0f} us its main thread)")
        r = run(experiment("null"), budget=int(20000 * q), workers=1, log=False)
        print(f"[1] same, 1 worker, logging off:            {r['rate']:8.0f} offspring/s "
              f"(coordinator CPU {r['cpu_us']:.0f} us per offspring)")

    if 2 in only:
        exp = experiment("cpu", pop=20, iterations=200_000)
        rates = {}
        for w in (1, 2):
            r = run(exp, budget=int(300 * q), workers=w, window=64)
            rates[w] = r["rate"]
            rates[w] = r["steady"]
            print(f"[2] CPU-bound evaluator, {w} worker(s):        {r['rate']:8.1f} evals/s "
                  f"(steady {r['steady']:.1f}); mean evaluation "
                  f"{r['busy']['mean_eval_s'] * 1e3:.1f} ms, slots busy "
                  f"{100 * r['busy']['busy']:.0f}% of the time")
        print(f"[2] speed-up 2 workers / 1 worker (steady): {rates[2] / rates[1]:8.2f}x "
              f"(target >= 1.8; needs 2 otherwise idle cores)")

    if 3 in only or 4 in only:
        secs = 0.1
        procs = args.sim_procs
        slots = 64 // procs
        exp = experiment("sleep", pop=64, seconds=secs)
        ideal = 64 / secs
        for mode in (("ordered", "unordered") if 4 in only else ("ordered",)):
            r = run(exp, budget=int(3000 * q), workers=procs, slots=slots, mode=mode,
                    window=256)
            print(f"[3] 64 simulated workers ({procs} procs x {slots} slots, {secs}s evals), "
                  f"{mode:9s}: {r['rate']:7.1f} evals/s = {r['rate'] / ideal:.3f} of ideal "
                  f"{ideal:.0f}/s over the whole run; steady state (10-90%): "
                  f"{r['steady']:.1f} evals/s = {r['steady'] / ideal:.3f}")
    if 4 in only:
        for mode in ("ordered", "unordered"):
            r = run(experiment("null"), budget=int(20000 * q), workers=1, mode=mode)
            print(f"[4] null evaluator, 1 worker, {mode:9s}:       {r['rate']:8.0f} offspring/s")
    if 5 in only:
        from sgoce_dist.config import load_experiment

        exp = load_experiment(Path(__file__).resolve().parents[1] / "experiments" /
                              "locomotion.toml")
        exp["evolution"]["pop_size"] = 8
        n = max(8, int(56 * q))
        base = None
        for slots, pool in ((1, "thread"), (2, "thread"), (2, "process")):
            r = run(exp, budget=n, workers=1, slots=slots, pool=pool, window=16, depth=1)
            base = base or r["rate"]
            print(f"[5] sim evaluator, 1 worker x {slots} slot(s), {pool:7s} pool: "
                  f"{r['rate']:6.2f} evals/s ({r['rate'] / base:.2f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
