"""Run-log size: rewrite a logged run through the current writer and compare sizes.

Reads every record of LOG (any sgoce run log) and writes it again with ``RunLog``,
flushing (closing a chunk) whenever the records' own log times have advanced by
``--flush-s`` since the last flush, which is what the coordinator does live. Prints the
size per 1 000 evaluations and per 20 000 for each compression and flush interval, and
checks that the rewritten log reads back identical. With ``--genomes`` it also rewrites
the snapshots as the coordinator now logs them (genomes stored once, by content key:
``coordinator/genomes.py``), for a log written before that, and checks that every
snapshot expands back to the original.

    .venv/bin/python bench/bench_log_size.py runs/.../run.mcap [--flush-s 0.5 1 2] [--genomes]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

from sgoce_dist.coordinator.genomes import REF, GenomeTable, expand
from sgoce_dist.coordinator.log import RunLog, read_log


def compacted(records: list) -> list:
    """The records as the coordinator writes them now: requests with their genome's key,
    snapshots referring to the genomes requests carried."""
    table, out = GenomeTable(), []
    for topic, m, t in records:
        if topic == "/request" and "genome" in m and "key" not in m:
            m = {"key": table.stored(m["genome"]), **m}
        state = m.get("state") if topic == "/snapshot" else None
        if state and state.get("islands") and not any(
                isinstance(w, dict) and REF in w for r in state["islands"] for w in r["genomes"]):
            m = {**m, "state": table.compact(state)}
        out.append((topic, m, t))
    return out


def expanded(records: list) -> list:
    """Inverse of :func:`compacted` (the request keys dropped)."""
    store = {m["key"]: m["genome"] for t, m, _ in records if t == "/request" and "key" in m}

    def back(t: str, m: dict) -> dict:
        if t == "/snapshot":
            return {**m, "state": expand(m["state"], store)}
        return {k: v for k, v in m.items() if k != "key"} if t == "/request" else m

    return [(t, back(t, m), ns) for t, m, ns in records]


def rewrite(records: list, path: str, flush_s: float, compression: str) -> float:
    t0 = time.perf_counter()
    log = RunLog(path, flush_s=1e9, compression=compression)
    last = records[0][2] if records else 0
    for topic, m, t in records:
        if t - last >= flush_s * 1e9:
            log.flush()
            last = t
        log.write(topic, m, t_ns=t)
    log.close()
    return time.perf_counter() - t0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("log")
    p.add_argument("--flush-s", type=float, nargs="+", default=[0.5, 1.0, 2.0])
    p.add_argument("--compression", nargs="+", default=["none", "zstd"])
    p.add_argument("--genomes", action="store_true",
                   help="also rewrite with snapshot genomes stored once")
    a = p.parse_args()
    records = list(read_log(a.log))
    variants = [("as logged", records)]
    if a.genomes:
        small = compacted(records)
        assert expanded(small) == records, "a compacted snapshot does not expand back"
        variants.append(("genomes once", small))
    n_eval = sum(1 for t, _, _ in records if t in ("/result", "/failure"))
    span = (records[-1][2] - records[0][2]) / 1e9 if records else 0.0
    orig = os.path.getsize(a.log)
    print(f"{a.log}: {len(records)} records, {n_eval} evaluations over {span:.0f} s, "
          f"{orig / 1e6:.1f} MB ({orig / max(1, n_eval) * 0.02:.1f} MB per 20 000)")
    with tempfile.TemporaryDirectory() as d:
        for (what, recs), comp, fs in ((v, c, f) for v in variants for c in a.compression
                                       for f in a.flush_s):
            path = os.path.join(d, f"{comp}-{fs}.mcap")
            wall = rewrite(recs, path, fs, comp)
            size = os.path.getsize(path)
            same = [(t, m) for t, m, _ in read_log(path)] == [(t, m) for t, m, _ in recs]
            print(f"  {what}, {comp:5} flush {fs:4g} s: {size / 1e6:7.1f} MB, "
                  f"{size / max(1, n_eval) * 0.02:6.2f} MB per 20 000 evaluations, "
                  f"written in {wall:.1f} s, reads back identical: {same}", flush=True)


if __name__ == "__main__":
    main()
