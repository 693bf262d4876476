"""The incremental stages' study table: one row per run folder.

For each run of a stage on a frozen walker: evaluations, wall time, the new module's size
(the champion's developed network minus its frozen walker's), and what the tests found:
``sgoce test`` results under ``RUN/test-<envs>-<seed>/test.json`` (training and held-out
arenas: reached without collision, per noise seed) or the boolean-command stage's
``speed_report.json`` (``experiments/speed_command.py --out``, passed with ``--speed``).

    .venv/bin/python experiments/stage_table.py runs/goalp/s0 runs/goalp/s1 ...
        [--speed docs/figures/speed_pace_s0 ...] [--outcomes]
        [--commit PREFIX --heldout FILE] [--pick]

``--commit PREFIX`` writes each run's champion as
``experiments/champions/<PREFIX>_seed<S>.genome`` with an ``index.json`` entry holding what
its tests found (goal and obstacle stages: arenas reached without collision per noise
seed, training and held-out); a run seeded with ``--init`` on a frozen walker names the
genome files it was seeded with (``initial_genomes``).

``--pick`` takes each run's validation pick instead of its logged champion:
``RUN/robust.genome`` and ``RUN/robust.json`` (``pick_robust.py RUN``), its tests under
``RUN/robust/test-<envs>-<seed>/``; the entry says how it was picked.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from champion_report import (  # noqa: E402
    add_to_index,
    champion_file_of,
    experiment_file_of,
    logged_run,
    pick_command,
)

STAGES = {"goal": "goal", "obstacle": "obstacle", "locomotion": "rough", "speed": "speed",
          "switch": "switch"}


def new_module(exp: dict, genome_text: str) -> tuple[int, int] | None:
    """(interneurons, connections) the champion's network has beyond its frozen walker's
    (the walker developed alone under GRAM1's setup); None for a stage that evolves the
    walker itself (rough terrain)."""
    if "locomotion" not in exp["setup"]:
        return None
    from sgoce_dist.core.grammar import parse_genome
    from sgoce_dist.core.runner import experiment_spec

    full = experiment_spec(exp).develop(parse_genome(genome_text)).sizes
    loco = {"experiment": {"name": "walker"}, "setup": {"builder": "locomotion"},
            "evolution": {}, "development": exp.get("development", {}),
            "evaluator": {"kind": "sim"}}
    walker = parse_genome(exp["setup"]["locomotion"])
    alone = experiment_spec(loco).develop(walker).sizes
    return (full.interneurons_after - alone.interneurons_after,
            full.connections_after - alone.connections_after)


def tested(run: Path) -> dict[str, list[tuple[int, int, int]]]:
    """``envs`` -> ``(noise seed, reached without collision, arenas with a goal)`` per
    ``test-<envs>-<seed>/test.json``."""
    out: dict[str, list[tuple[int, int, int]]] = {}
    for f in sorted(run.glob("test-*-*/test.json")):
        d = json.loads(f.read_text())
        envs = f.parent.name.rsplit("-", 1)[0].removeprefix("test-")
        goals = [a for a in d["arenas"] if a.get("goal")]
        ok = sum(a["reached"] and not a["collided"] for a in goals)
        out.setdefault(envs, []).append((int(d["seed"]), ok, len(goals)))
    return out


def outcomes(run: Path, envs: str = "training") -> str:
    """What the runs under ``test-<envs>-<seed>`` ended in: reached without collision,
    collided (per arena) and missed (by how much: the closest approach), all noise seeds
    together."""
    arenas = [a for f in sorted(run.glob(f"test-{envs}-*/test.json"))
              for a in json.loads(f.read_text())["arenas"] if a.get("goal")]
    reached = sum(a["reached"] and not a["collided"] for a in arenas)
    hit = Counter(a["arena"] for a in arenas if a["collided"])
    missed = [a["d_min"] for a in arenas if not a["reached"] and not a["collided"]]
    near = sum(d <= 0.2 for d in missed)
    far = sum(d >= 0.8 for d in missed)
    where = ", ".join(f"{k} {v}" for k, v in sorted(hit.items()))
    return (f"{len(arenas)} runs: {reached} reached, {sum(hit.values())} collided"
            f"{f' ({where})' if where else ''}, {len(missed)} missed ({near} by 0.2 m or "
            f"less, {far} by 0.8 m or more)")


def run_header(run: Path) -> dict:
    """The run's ``/run`` header (seed, budget, experiment...)."""
    from sgoce_dist.coordinator.log import latest_log, read_log

    log = latest_log(run)
    for topic, msg, _t in read_log(log):
        if topic == "/run":
            return msg
    raise ValueError(f"{log} has no /run header")


def sources(run: Path, pick: bool) -> tuple[Path, Path]:
    """The genome file and the folder of its ``test-<envs>-<seed>/`` tests: the logged
    champion's, or with ``pick`` the validation pick's (see the module docstring)."""
    return (run / "robust.genome", run / "robust") if pick else (run / "champion.genome", run)


def seed_file_of(text: str) -> str:
    """The committed genome file (``experiments/champions/`` or ``experiments/baselines/``)
    a run was seeded with (``--init``), or ``"inline"``."""
    here = Path(__file__).resolve().parent
    for f in sorted(f for d in ("champions", "baselines") for f in (here / d).glob("*.genome")):
        if f.read_text() == text:
            return str(f.relative_to(here.parent))
    return "inline"


def commit(run: Path, exp: dict, prefix: str, size: tuple[int, int] | None,
           heldout: str | None, pick: bool = False) -> None:
    """The champion (or with ``pick`` the validation pick) and its index entry (see the
    module docstring)."""
    root = Path(__file__).resolve().parent / "champions"
    header = run_header(run)
    seed = int(header["seed"])
    name = f"{prefix}_seed{seed}.genome"
    genome, tests = sources(run, pick)
    (root / name).write_text(genome.read_text())
    seeded = exp["evolution"].get("initial_genomes") or [None]
    base = champion_file_of(exp["setup"].get("locomotion") or seeded[0])
    found = tested(tests)
    entry = {"stage": STAGES[exp["evaluator"].get("fitness", "locomotion")],
             "genome": f"experiments/champions/{name}", "experiment": experiment_file_of(exp),
             "seed": seed, "frozen": base, "base": base,
             "budget_events": int(header["budget"]),
             "noise_seeds": [s for s, _, _ in found.get("training", [])],
             **({} if size is None else
                {"new_module": {"interneurons": size[0], "connections": size[1]}})}
    if heldout:
        entry["heldout"] = heldout
    if exp["setup"].get("locomotion") and seeded[0] is not None:
        entry["initial_genomes"] = [seed_file_of(t) for t in seeded]
    if pick:
        robust = json.loads((run / "robust.json").read_text())
        entry["picked"] = {"by": pick_command(robust), "validation_seeds": robust["seeds"],
                           "slot": robust["pick"]["slot"],
                           "logged_champion": bool(robust["pick"].get("champion"))}
    if "goal_seeking" in exp["setup"]:
        entry["frozen_goal"] = champion_file_of(exp["setup"]["goal_seeking"])
    for envs, rows in found.items():
        key = "training" if envs == "training" else "heldout"
        entry[f"{key}_reached"] = [ok for _, ok, _ in rows]
        entry[f"{key}_goals"] = rows[0][2]
    index_path = add_to_index(entry)
    print(f"wrote {root / name} and {index_path}")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", type=Path, nargs="+")
    p.add_argument("--speed", type=Path, nargs="*", default=[],
                   help="folders holding speed_report.json (matched to runs by the folder "
                        "each report names)")
    p.add_argument("--commit", metavar="PREFIX", default=None,
                   help="commit each champion as experiments/champions/PREFIX_seed<S>.genome")
    p.add_argument("--outcomes", action="store_true",
                   help="also print each run's training outcomes: collisions per arena, "
                        "misses by closest approach")
    p.add_argument("--heldout", default=None, metavar="FILE",
                   help="with --commit: the held-out arena file the test-heldout-* ran")
    p.add_argument("--pick", action="store_true",
                   help="each run's validation pick (RUN/robust.genome, its tests under "
                        "RUN/robust/) instead of its champion")
    a = p.parse_args()
    reports = {}
    for d in a.speed:
        rep = json.loads((d / "speed_report.json").read_text())
        reports[Path(rep["folder"]).resolve()] = rep
    ends: list[str] = []
    print("| run | evaluations | wall | new module (interneurons, connections) | tests |")
    print("|---|---|---|---|---|")
    for run in a.runs:
        exp, wall = logged_run(run)
        summary = json.loads((run / "summary.json").read_text())
        genome, tests = sources(run, a.pick)
        size = new_module(exp, genome.read_text())
        grown = "-" if size is None else f"+{size[0]}, +{size[1]}"
        found = ", ".join(f"{envs} {' '.join(f'{ok}/{n}' for _, ok, n in v)}"
                          for envs, v in tested(tests).items())
        rep = reports.get(run.resolve())
        if rep is not None:
            ok = [s["ok"] for s in rep["seeds"].values()]
            found = f"training success on {sum(ok)} of {len(ok)} noise seeds"
        print(f"| {run} | {summary['integrated']} | {wall / 60:.0f} min | {grown} | "
              f"{found or '-'} |")
        if a.outcomes:
            ends.append(f"{run}: {outcomes(tests)}")
        if a.commit:
            commit(run, exp, a.commit, size, a.heldout, a.pick)
    if ends:
        print("\n" + "\n".join(ends))
    return 0


if __name__ == "__main__":
    sys.exit(main())
