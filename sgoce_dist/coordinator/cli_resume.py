"""``sgoce resume RUN.mcap|PIPELINE_DIR``: continue a run whose coordinator stopped or
was killed (a pipeline folder continues its unfinished stages: ``cli_pipeline``).

Reads the log with a streaming reader (a killed coordinator leaves no footer), re-creates
the Evolver from the logged header (experiment, seed, budget, mode, window), restores its
last logged snapshot (the Evolver's whole state) and feeds it the ask/tell sequence logged
after it (all of it, for a log without a restorable snapshot) without re-evaluating
anything; evaluations that were asked but have no logged result are dispatched again.
The continued run writes a new, complete log (``<stem>.r<k>.mcap`` next to the old one
unless ``--out``/``--log-name``): the old records are copied into it, so it can itself be
resumed. In ordered mode the final state
equals that of an uninterrupted run.

``--budget N`` continues a run, finished or not, to N offspring events in all: the
Evolver restores the last snapshot taken before the logged run generated its last
offspring, and the continued run equals one started with ``--budget N`` (ordered mode).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from ..clihelp import parser
from .genomes import expand, referred, request_key
from .launch import add_runtime_args, launch
from .log import LogProblem, read_log, unpack

REPLAYED = ("/request", "/result", "/failure", "/migration", "/event")


def build_parser() -> argparse.ArgumentParser:
    p = parser("sgoce resume", __doc__)
    p.add_argument("log", help="MCAP log of the interrupted run, or a pipeline folder")
    p.add_argument("--out", default=None, help="output directory (default: the log's)")
    p.add_argument("--log-name", default=None, help="name of the continued log")
    p.add_argument("--budget", type=int, default=None,
                   help="offspring events in all: extend the run past its logged budget")
    add_runtime_args(p)
    return p


def load_for_resume(path: str, budget: int | None = None
                    ) -> tuple[dict, list[tuple[str, Any, int]], tuple[int, dict] | None]:
    """The header, the replayed records (each with its original log time in ns: the
    continued log and its live view keep the run's own clock) and the log's last
    restorable snapshot as ``(k, record)``, written after ``records[:k]`` (None if none).

    The ``/request`` and ``/event`` records before that snapshot stay msgpack bytes
    (:func:`~sgoce_dist.coordinator.log.unpack` decodes them): the Evolver restored from
    the snapshot does not need them, the continued log copies them as they are. Every
    other record is decoded. ``budget``: the one the run continues to (default: the
    logged one); a snapshot that does not :func:`continue to
    <sgoce_dist.core.evolver.continues_to>` it is passed over."""
    from ..core.evolver import SNAPSHOT_FORMAT, continues_to

    header = None
    records: list[tuple[str, Any, int]] = []
    snapshots: list[tuple[int, bytes]] = []
    problems: list[LogProblem] = []
    for topic, m, t in read_log(path, problems, raw=("/request", "/event", "/snapshot")):
        if topic == "/run" and header is None:
            header = m
        elif topic in REPLAYED:
            records.append((topic, m, t))
        elif topic == "/snapshot":
            snapshots.append((len(records), m))
    if header is None:
        raise SystemExit(f"{path}: no /run header: not an sgoce run log (or empty)")
    for p in problems:  # a killed coordinator leaves a cut tail: say so, then continue
        print(f"sgoce resume: note: {p.describe(path)}", file=sys.stderr)
    snapshot = None
    for k, data in reversed(snapshots):
        m = unpack(data)
        if not isinstance(m, dict) or not isinstance(m.get("state"), dict) \
                or m["state"].get("format") != SNAPSHOT_FORMAT:
            continue
        try:
            if budget is not None and not continues_to(m["state"], budget):
                continue
        except (KeyError, TypeError, ValueError):
            continue
        try:  # its genomes are references to the genomes of the log's requests
            want, genomes = referred(m["state"]), {}
            for topic, req, _t in records[:k] if want else ():
                if topic == "/request" and request_key(req) in want:
                    full = unpack(req)
                    genomes[full["key"]] = full["genome"]
            snapshot = (k, {**m, "state": expand(m["state"], genomes)})
        except (KeyError, TypeError, ValueError) as exc:
            print(f"sgoce resume: note: a snapshot is incomplete ({exc}); trying the one "
                  "before", file=sys.stderr)
            continue
        break
    start = snapshot[0] if snapshot else 0
    records[start:] = [(topic, unpack(m), t) for topic, m, t in records[start:]]
    return header, records, snapshot


def resume_log(args: argparse.Namespace, src: Path, out: Path | None,
               name: str | None) -> int:
    """Continue the run logged in ``src`` into ``out / name`` (defaults: the log's folder,
    ``<stem>.r<k>.mcap``)."""
    header, records, snapshot = load_for_resume(str(src), args.budget)
    budget = int(header["budget"]) if args.budget is None else args.budget
    if budget < int(header["budget"]):
        raise SystemExit(f"sgoce resume: --budget {budget} is below the run's logged budget "
                         f"of {header['budget']} offspring events")
    out = out or src.parent
    if name is None:
        stem = src.stem.split(".r")[0]
        k = 1
        while (out / f"{stem}.r{k}.mcap").exists():
            k += 1
        name = f"{stem}.r{k}.mcap"
    if args.cid == "c0":  # a fresh coordinator id: stale results to the old one are not ours
        args.cid = f"{str(header.get('coordinator', 'c0'))[:40]}-r{int(time.time()) % 1000000}"
    n_res = sum(1 for r in records if r[0] in ("/result", "/failure"))
    extended = f" (extended from {header['budget']})" if budget != header["budget"] else ""
    print(f"resuming run {header['run']} from {src}: {n_res} results logged of "
          f"{budget} budget{extended}; continuing into {out / name}", file=sys.stderr)
    return launch(args, header["experiment"], seed=int(header["seed"]),
                  budget=budget, mode=header.get("mode", "ordered"),
                  window=int(header.get("window", 0)), out=out, run=header["run"],
                  replay=records, snapshot=snapshot, header_extra={"continues": str(src)},
                  log_name=name)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    src = Path(args.log)
    if src.is_dir():
        from .cli_pipeline import resume_pipeline

        if not (src / "pipeline.json").exists():
            print(f"sgoce resume: {src} is a folder without pipeline.json (give a run.mcap)",
                  file=sys.stderr)
            return 2
        if args.budget is not None:
            print("sgoce resume: --budget extends a single run (give its run.mcap), not a "
                  "pipeline", file=sys.stderr)
            return 2
        return resume_pipeline(args, src)
    return resume_log(args, src, Path(args.out) if args.out else None, args.log_name)


if __name__ == "__main__":
    sys.exit(main())
