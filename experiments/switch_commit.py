"""Commit a transient-stimuli run's pick as a champion: the genome file and its
``index.json`` entry (stage ``switch``), from what the run's tests wrote.

Needs ``RUN/robust.genome`` and ``RUN/robust.json`` (``pick_robust.py RUN``) and
``RUN/robust_phases/switch.json`` (``switch_phases.py RUN --genome RUN/robust.genome --out
RUN/robust_phases``). The entry names the experiment file, frozen walker and settings the
run logged, the pick's slot and validation seeds, and per test noise seed the phase
reached, c2, c3, success and whether it was walking when S1 came.

    .venv/bin/python experiments/switch_commit.py runs/switchwalk/s0 switch_walking_seed0_60k
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from champion_report import (  # noqa: E402
    add_to_index,
    champion_file_of,
    experiment_file_of,
    logged_run,
    pick_command,
)

EVOLUTION_KEYS = ("reevaluate", "champion_min_evals")


def run_seed(run: Path) -> int:
    """The seed a run's ``/run`` header logged (``--seed``; the experiment's is a default)."""
    from sgoce_dist.coordinator.log import latest_log, read_log

    return next(int(m["seed"]) for topic, m, _t in read_log(latest_log(run))
                if topic == "/run")


def entry_of(run: Path, genome: str) -> dict:
    """The ``index.json`` entry of ``run``'s pick, committed as ``genome``."""
    exp, _wall = logged_run(run)
    phases = json.loads((run / "robust_phases" / "switch.json").read_text())
    robust = json.loads((run / "robust.json").read_text())
    walker = champion_file_of(exp["setup"]["locomotion"])
    ev = exp["evolution"]
    return {"stage": "switch", "genome": genome, "experiment": experiment_file_of(exp),
            "seed": run_seed(run), "frozen": walker, "base": walker,
            "budget_events": int(ev["budget"]),
            "evolution": {k: ev[k] for k in EVOLUTION_KEYS if k in ev},
            "picked": {"by": pick_command(robust),
                       "validation_seeds": robust["seeds"], "slot": robust["pick"]["slot"]}
            | ({"scored_on_seeds": len(robust["pick"]["validation"]),
                "logged_champion": bool(robust["pick"].get("champion"))}
               if "top" in robust else {}),
            "noise_seeds": [r["seed"] for r in phases],
            "stage_reached": [int(r["stage"]) for r in phases],
            "c2": [round(r.get("c2", 0.0), 4) for r in phases],
            "c3": [round(r.get("c3", 0.0), 4) for r in phases],
            "success": [bool(r["success"]) for r in phases],
            "walking_at_s1": [bool(r["walking_at_s1"]) for r in phases]}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run", type=Path)
    p.add_argument("name", help="champion name: experiments/champions/NAME.genome")
    a = p.parse_args(argv)
    genome = f"experiments/champions/{a.name}.genome"
    entry = entry_of(a.run, genome)
    (Path(__file__).resolve().parent.parent / genome).write_text(
        (a.run / "robust.genome").read_text())
    print(f"{add_to_index(entry)}: {genome}, all three phases on {sum(entry['success'])} of "
          f"{len(entry['success'])} noise seeds, walking at S1 on "
          f"{sum(s and w for s, w in zip(entry['success'], entry['walking_at_s1'], strict=True))}"
          " of those")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
