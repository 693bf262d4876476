"""Re-simulate run champions on fresh noise seeds and judge them against the walking bar.

Each argument is a run folder of `sgoce evolve` (``champion.genome`` + ``run.mcap``) or a
pipeline folder (its last stage). The champion is re-simulated with the experiment the run
logged, on noise seeds it never saw (default 1001-1003); per seed: distance in 10 s,
stable fraction, falls, gait class and swing phases. A champion is a **stable tripod**
when on every seed it walks >= 0.8 m, is stable >= 80 % of the cycles and is classified
tripod. Also printed: evaluations, wall time (from ``summary.json``) and the network size.

``--champions S`` (one seed per folder) also writes each champion to
``experiments/champions/<prefix>_seed<S>.genome`` (``--prefix``, default ``locomotion``)
and its entry (stage, genome, experiment, pipeline, seed, the measurements) into
``experiments/champions/index.json``; ``--experiment`` names the TOML (relative to the
repository root) that evaluates it, ``--pipeline`` the pipeline that evolved it.

    .venv/bin/python experiments/champion_report.py runs/study/inc_slung_s{0,1,2,3,4}
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BAR_DISTANCE, BAR_STABLE = 0.8, 0.8


def run_folder(folder: Path) -> Path:
    """The run folder of a pipeline's last stage, or the folder itself."""
    if (folder / "pipeline.json").exists():
        plan = json.loads((folder / "pipeline.json").read_text())
        k = len(plan["stages"])
        return folder / f"{k}-{plan['stages'][-1]['name']}"
    return folder


def logged_run(run: Path) -> tuple[dict, float]:
    """The experiment a run logged and its wall time, in s: from its first to its last log
    record (its newest log: a resumed run's holds the records of every part), less any
    silence over a minute (a run writes a snapshot every 10 s, so that is the time between
    a stopped run and its resume)."""
    from sgoce_dist.coordinator.log import latest_log, read_log

    log = latest_log(run)
    exp, times = None, []
    for topic, msg, t in read_log(log):
        times.append(t)
        if topic == "/run" and exp is None:
            exp = msg["experiment"]
    if exp is None:
        raise ValueError(f"{log} has no /run header")
    times.sort()
    gaps = [b - a for a, b in zip(times, times[1:], strict=False)]
    return exp, sum(d for d in gaps if d < 60e9) / 1e9


def add_to_index(entry: dict) -> Path:
    """Put ``entry`` into ``experiments/champions/index.json`` (replacing the entry of the
    same genome file), sorted by stage and genome; returns the index's path."""
    path = Path(__file__).resolve().parent / "champions" / "index.json"
    index = [e for e in json.loads(path.read_text()) if e.get("genome") != entry["genome"]]
    index.append(entry)
    index.sort(key=lambda e: (e["stage"], e["genome"]))
    path.write_text(json.dumps(index, indent=1) + "\n")
    return path


def champion_file_of(text: str) -> str:
    """The committed champion file (``experiments/champions/*.genome``) whose text a run's
    experiment holds for a frozen module (the loader replaced the ``_file`` key by it)."""
    for f in sorted((Path(__file__).resolve().parent / "champions").glob("*.genome")):
        if f.read_text() == text:
            return f"experiments/champions/{f.name}"
    raise ValueError("the frozen module is none of experiments/champions/*.genome")


def experiment_file_of(exp: dict) -> str:
    """The experiment file (``experiments/*.toml``) whose ``[experiment].name`` a run logged."""
    import tomllib

    name = exp["experiment"]["name"]
    for f in sorted(Path(__file__).resolve().parent.glob("*.toml")):
        if tomllib.loads(f.read_text()).get("experiment", {}).get("name") == name:
            return f"experiments/{f.name}"
    raise ValueError(f"no experiments/*.toml is named {name!r}")


def pick_command(robust: dict) -> str:
    """The ``pick_robust.py`` options that made ``robust`` (``robust.json``)."""
    if "top" not in robust:                 # written before the options below existed
        return f"experiments/pick_robust.py --top {len(robust['candidates'])}"
    return (f"experiments/pick_robust.py --top {robust['top']}"
            + " --champion" * robust["champion"]
            + f" --tie-rounds {robust['tie_rounds']}" * bool(robust["tie_rounds"])
            + f" --tie-tol {robust.get('tie_tol', 0.0):g}" * bool(robust.get("tie_tol"))
            + f" --score {robust.get('score')}" * (robust.get("score", "mean") != "mean")
            + f" --by {robust.get('by')}" * (robust.get("by", "fitness") != "fitness")
            + "".join(f" --set {shlex.quote(item)}" for item in robust.get("set", []))
            + f" --envs {shlex.quote(str(robust.get('envs')))}" * bool(robust.get("envs")))


def judge(run: Path, seeds: list[int]) -> dict:
    from sgoce_dist.core.grammar import parse_genome
    from sgoce_dist.core.runner import experiment_spec
    from sgoce_dist.sim import gait
    from sgoce_dist.sim.resim import resimulate, trace_of

    exp, wall = logged_run(run)
    text = (run / "champion.genome").read_text()
    genome = parse_genome(text)
    sizes = experiment_spec(exp).develop(genome).sizes
    rows = []
    for s in seeds:
        tr = trace_of(resimulate(exp, genome, s, poses=False)["envs"][0])
        st, gc = gait.analyse(tr), gait.classify(tr)
        rows.append({"seed": s, "distance": round(st.distance, 3),
                     "stable": round(st.stable_fraction, 3), "falls": st.falls,
                     "gait": gc.label,
                     "phases": {k: (None if v != v else round(v, 2))
                                for k, v in gc.phases.items()}})
    ok = all(r["distance"] >= BAR_DISTANCE and r["stable"] >= BAR_STABLE
             and r["gait"] == "tripod" for r in rows)
    summ = {}
    if (run / "summary.json").exists():
        summ = json.loads((run / "summary.json").read_text())
    return {"run": str(run), "genome_text": text, "rows": rows, "stable_tripod": ok,
            "evaluations": summ.get("integrated"), "wall_s": round(wall),
            "interneurons": sizes.interneurons_after, "connections": sizes.connections_after}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folders", nargs="+", type=Path)
    p.add_argument("--seeds", type=int, nargs="+", default=[1001, 1002, 1003])
    p.add_argument("--champions", type=int, nargs="+", default=None, metavar="S",
                   help="commit each champion as experiments/champions/locomotion_seed<S>")
    p.add_argument("--experiment", default="experiments/locomotion_stable.toml")
    p.add_argument("--prefix", default="locomotion",
                   help="champion file name: <prefix>_seed<S>.genome")
    p.add_argument("--pipeline", default="experiments/locomotion_incremental.toml",
                   help="the pipeline that evolved them (recorded in the index)")
    p.add_argument("--json", type=Path, default=None, help="also write the report here")
    a = p.parse_args()
    if a.champions is not None and len(a.champions) != len(a.folders):
        p.error("--champions needs one seed per folder")
    reports = []
    for folder in a.folders:
        r = judge(run_folder(folder), a.seeds)
        reports.append(r)
        for row in r["rows"]:
            ph = " ".join(f"{k} {'-' if v is None else f'{v:.2f}'}"
                          for k, v in row["phases"].items())
            print(f"{folder}  seed {row['seed']}: x {row['distance']:.2f} m, stable "
                  f"{row['stable']:.2f}, falls {row['falls']}, {row['gait']} ({ph})")
        print(f"{folder}: stable tripod {'YES' if r['stable_tripod'] else 'no'}; "
              f"{r['evaluations']} evaluations, wall {r['wall_s']} s, network "
              f"{r['interneurons']} interneurons / {r['connections']} connections", flush=True)
    if a.json:
        a.json.write_text(json.dumps(reports, indent=1))
    if a.champions is not None:
        d = ROOT / "experiments" / "champions"
        d.mkdir(exist_ok=True)
        index_path = d / "index.json"
        index = json.loads(index_path.read_text()) if index_path.exists() else []
        for seed, r in zip(a.champions, reports, strict=True):
            name = f"{a.prefix}_seed{seed}.genome"
            (d / name).write_text(r["genome_text"])
            entry = {"stage": "locomotion", "genome": f"experiments/champions/{name}",
                     "experiment": a.experiment, "pipeline": a.pipeline, "seed": seed,
                     "noise_seeds": a.seeds,
                     "distance": [row["distance"] for row in r["rows"]],
                     "stable_fraction": [row["stable"] for row in r["rows"]],
                     "falls": [row["falls"] for row in r["rows"]],
                     "gait": [row["gait"] for row in r["rows"]],
                     "stable_tripod": r["stable_tripod"],
                     "interneurons": r["interneurons"], "connections": r["connections"]}
            old = next((e for e in index if e.get("genome") == entry["genome"]), {})
            if "name" in old:  # a name given to a champion (LOCO1) stays with it
                entry["name"] = old["name"]
            index = [e for e in index if e.get("genome") != entry["genome"]] + [entry]
        index.sort(key=lambda e: (e["stage"], e["genome"]))
        index_path.write_text(json.dumps(index, indent=1) + "\n")
        print(f"wrote {len(a.champions)} champion(s) and {index_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
