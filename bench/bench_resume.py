"""How long `sgoce resume` takes to continue a long run (the null evaluator: the cost is
the coordinator's own).

    python bench/bench_resume.py RUN.mcap [--cut 0.97] [--src DIR ...]

Cuts a copy of RUN.mcap at ``--cut`` of its bytes (a coordinator killed there: no footer,
a record cut in half), resumes it with one local worker and prints, from the command's
start: the log read (the "resuming" line), the replay done (the coordinator's "results
from the log's snapshot" line) and the first worker joined (integration starts). Each
``--src`` is a source tree to run it from (e.g. a worktree of an older commit, as the
baseline measured on the same machine in the same run); the default is this checkout.
Make RUN.mcap with e.g. ``sgoce evolve NULL.toml --budget 100000 --workers 1 --slots 64``
on an experiment whose ``[evaluator] kind = "null"``.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

MARKS = (("read", re.compile(r"^resuming run ")),
         ("replayed", re.compile(r"results from the log's snapshot")),
         ("joined", re.compile(r"coordinator .* worker .* joined")))


def one(src: Path, log: Path, cut: float) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as d:
        cutlog = Path(d) / "run.mcap"
        with open(log, "rb") as f:
            cutlog.write_bytes(f.read(int(log.stat().st_size * cut)))
        env = {**os.environ, "PYTHONPATH": str(src)}
        t0 = time.monotonic()
        p = subprocess.Popen([sys.executable, "-m", "sgoce_dist.cli", "resume", str(cutlog),
                              "--workers", "1", "--slots", "64", "--quiet", "--no-figures",
                              "--log-level", "INFO"], cwd=src, env=env, text=True,
                             stderr=subprocess.PIPE, stdout=subprocess.DEVNULL)
        got: dict[str, float] = {}
        restored = ""
        for line in p.stderr:
            for name, rx in MARKS:
                if name not in got and rx.search(line):
                    got[name] = time.monotonic() - t0
                    if name == "replayed":
                        restored = line.split(": ", 2)[-1].strip()
            if len(got) == len(MARKS):
                break
        p.send_signal(signal.SIGINT)  # Ctrl-C: it stops its worker and closes the log
        p.communicate(timeout=120)
        got["what"] = restored  # type: ignore[assignment]
        return got


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log", type=Path)
    ap.add_argument("--cut", type=float, default=0.97)
    ap.add_argument("--src", type=Path, action="append", default=None)
    ap.add_argument("--repeats", type=int, default=2)
    a = ap.parse_args()
    srcs = a.src or [Path(__file__).resolve().parents[1]]
    for k in range(a.repeats):      # alternate the trees: the machine's load drifts
        for src in srcs:
            r = one(src.resolve(), a.log, a.cut)
            print(f"{src} #{k}: read {r.get('read', float('nan')):.1f} s, replayed "
                  f"{r.get('replayed', float('nan')):.1f} s, worker joined "
                  f"{r.get('joined', float('nan')):.1f} s  ({r['what']})", flush=True)


if __name__ == "__main__":
    main()
