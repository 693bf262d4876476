"""Build the fixed genome panel of ``bench/bench_fidelity.py`` (run once; the output is committed).

Usage: .venv/bin/python bench/make_fidelity_panel.py --random 240 \\
           --log runs/panel/loco_s0/run.mcap --log ... [--genome NAME=FILE ...]

The panel mixes what selection has to rank: random GRAM1 genomes of the locomotion setup
(drawn from a seeded generator, as an initial population is), and genomes taken from
real run logs: per log, the best-so-far genome at several budgets (the champions a run
would report had it stopped there) and the best distinct genomes overall. Each line of
``bench/fidelity_panel.jsonl`` is ``{"source": ..., "genome": <text form>}``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
BUDGETS = (100, 250, 500, 1000, 2000, 3000, 5000, 10000, 20000)


def from_log(path: str, label: str, top: int) -> list[dict]:
    """Best-so-far genomes at BUDGETS (offspring events) and the ``top`` best distinct."""
    from sgoce_dist.coordinator.log import read_log
    from sgoce_dist.core.tree import Genome

    genomes, order, fitness = {}, [], {}
    pop = None
    for topic, m, _ in read_log(path):
        if topic == "/run":
            pop = int(m["experiment"]["evolution"].get("pop_size", 200))
        elif topic == "/request" and m.get("new"):
            genomes[m["eval_id"]] = m["genome"]
        elif topic == "/result" and m["eval_id"] in genomes:
            fitness[m["eval_id"]] = float(m["fitness"])
            order.append(m["eval_id"])
    out, seen = [], set()

    def add(eid: int, source: str) -> None:
        g = Genome.from_wire(genomes[eid])
        h = g.content_hash()
        if h not in seen:
            seen.add(h)
            out.append({"source": source, "genome": g.to_text()})

    best, k = None, 0
    for i, eid in enumerate(order):
        if best is None or fitness[eid] > fitness[best]:
            best = eid
        events = i + 1 - (pop or 0)
        while k < len(BUDGETS) and events >= BUDGETS[k]:
            add(best, f"{label}@{BUDGETS[k]}")
            k += 1
    for eid in sorted(fitness, key=lambda e: -fitness[e])[:top * 3]:
        if sum(o["source"].startswith(f"{label}:top") for o in out) >= top:
            break
        add(eid, f"{label}:top")
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--random", type=int, default=240)
    ap.add_argument("--seed", type=int, default=20261215)
    ap.add_argument("--log", action="append", default=[], help="LABEL=run.mcap")
    ap.add_argument("--genome", action="append", default=[], help="LABEL=file.genome")
    ap.add_argument("--top", type=int, default=15)
    ap.add_argument("--out", default=str(ROOT / "bench" / "fidelity_panel.jsonl"))
    a = ap.parse_args()
    from sgoce_dist.config import load_experiment
    from sgoce_dist.core.grammar import parse_genome
    from sgoce_dist.core.runner import experiment_spec

    spec = experiment_spec(load_experiment(str(ROOT / "experiments" / "locomotion.toml"), {}))
    rng = np.random.Generator(np.random.PCG64(a.seed))
    panel = [{"source": "random", "genome": spec.genome_spec.random_genome(rng).to_text()}
             for _ in range(a.random)]
    for item in a.genome:
        label, path = item.split("=", 1)
        panel.append({"source": label, "genome": parse_genome(Path(path).read_text()).to_text()})
    for item in a.log:
        label, path = item.split("=", 1)
        panel += from_log(path, label, a.top)
    with open(a.out, "w") as f:
        for p in panel:
            f.write(json.dumps(p) + "\n")
    kinds: dict[str, int] = {}
    for p in panel:
        key = p["source"].split("@")[0].split(":")[0]
        kinds[key] = kinds.get(key, 0) + 1
    print(f"{len(panel)} genomes -> {a.out}: {kinds}")


if __name__ == "__main__":
    main()
