"""Does a physics profile select the same genomes as the reference? Prints the figures.

Usage: .venv/bin/python bench/bench_fidelity.py [--candidate NAME[=JSON] ...] [--limit N]

Evaluates the committed panel ``bench/fidelity_panel.jsonl`` (random GRAM1 genomes and
genomes from real runs; see ``bench/make_fidelity_panel.py``) on the locomotion
experiment under the ``reference`` profile with two noise seeds (A, B) and under each
candidate with seed A. A candidate is a profile name (default: ``fast``) or
``LABEL={json}``, an ``[evaluator]`` override table (e.g. one lever on its own:
``ws-off={"profile": "fast", "body": {"warmstart": false}}``). Per candidate it prints:

* Spearman's rho of fitness between reference and the profile (same noise seed), and
  between the two reference seeds (how much bias noise alone moves ranks), for the
  paper's fitness and for the stability-weighted one (``x * s_bar + eps * motion``),
  over the whole panel and over the run genomes only;
* the hand-written reference tripod's distance and stable fraction under both;
* how many run genomes change gait class (``sim.gait.classify``), next to how many
  change between the two reference seeds;
* the panel's evaluations/s under both profiles (measured in this run).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SEED_A, SEED_B = 1000, 2000


def ranks(x: np.ndarray) -> np.ndarray:
    """Ranks with ties averaged (-inf ranks lowest)."""
    order = np.argsort(x, kind="stable")
    r = np.empty(len(x))
    r[order] = np.arange(len(x), dtype=float)
    for v in np.unique(x):
        tie = x == v
        if tie.sum() > 1:
            r[tie] = r[tie].mean()
    return r


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman's rank correlation (Pearson's r of the tie-averaged ranks)."""
    return float(np.corrcoef(ranks(a), ranks(b))[0, 1])


def run_panel(exp: dict, genomes: list, seed0: int, batch: int = 32) -> tuple[list, float]:
    """(per genome: its SimResult on the experiment's environment, wall seconds)."""
    from sgoce_dist.sim.runner import simulate_genomes

    out, t = [], time.perf_counter()
    for i in range(0, len(genomes), batch):
        chunk = genomes[i:i + batch]
        seeds = [seed0 + i + k for k in range(len(chunk))]
        out += [r[0] for r in simulate_genomes(exp, chunk, seeds)]
    return out, time.perf_counter() - t


def stable_fitness(r, eps: float) -> float:
    """The stability-weighted locomotion fitness from a paper-fitness result."""
    from sgoce_dist.sim.gait import stable_fraction

    if r.failed:
        return float("-inf")
    return r.terms["x"] * stable_fraction(r.trace) + eps * r.terms["motion"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--candidate", action="append", default=None,
                    help="profile name or LABEL={json evaluator overrides} (repeatable)")
    ap.add_argument("--panel", default=str(ROOT / "bench" / "fidelity_panel.jsonl"))
    ap.add_argument("--limit", type=int, default=None, help="first N genomes only")
    a = ap.parse_args()
    from sgoce_dist.config import load_experiment
    from sgoce_dist.core.grammar import parse_genome
    from sgoce_dist.sim.gait import classify, stable_fraction

    panel = [json.loads(line) for line in Path(a.panel).read_text().splitlines()][:a.limit]
    genomes = [parse_genome(p["genome"]) for p in panel]
    run = np.array([p["source"] != "random" for p in panel])
    base = load_experiment(str(ROOT / "experiments" / "locomotion.toml"), {})
    eps = float(base["evaluator"].get("epsilon", 1e-3))

    def exp(over: dict) -> dict:
        return {**base, "evaluator": {**base["evaluator"], **over}}

    cands = []
    for c in a.candidate or ["fast"]:
        label, _, js = c.partition("=")
        cands.append((label, json.loads(js) if js else {"profile": label}))
    ref_a, t_ref = run_panel(exp({"profile": "reference"}), genomes, SEED_A)
    ref_b, _ = run_panel(exp({"profile": "reference"}), genomes, SEED_B)
    print(f"panel: {len(panel)} genomes ({int((~run).sum())} random, {int(run.sum())} from "
          f"runs); locomotion, noise {base['evaluator'].get('noise')}, 1000 cycles")
    fits = {"paper fitness": lambda r: r.total,
            "stability-weighted": lambda r: stable_fitness(r, eps)}
    for name, fn in fits.items():
        fa, fb = (np.array([fn(r) for r in rs]) for rs in (ref_a, ref_b))
        print(f"noise floor, {name:18s}: rho(reference seed A, seed B) = "
              f"{spearman(fa, fb):.4f} all, {spearman(fa[run], fb[run]):.4f} run genomes, "
              f"{spearman(fa[~run], fb[~run]):.4f} random")
    idx = np.flatnonzero(run)
    cls_a = [classify(ref_a[i].trace).label for i in idx]
    cls_b = [classify(ref_b[i].trace).label for i in idx]
    hist = {c: cls_a.count(c) for c in sorted(set(cls_a))}
    noise = sum(x != y for x, y in zip(cls_a, cls_b, strict=True))
    print(f"gait class of run genomes (reference, seed A): {hist}; changes seed A -> seed B: "
          f"{noise} of {len(idx)}")
    tripod("reference", {"profile": "reference"}, base)
    n = len(genomes)
    for label, over in cands:
        new_a, t_new = run_panel(exp(over), genomes, SEED_A)
        print(f"--- {label}: {json.dumps(over)}")
        for name, fn in fits.items():
            fa, fn_ = (np.array([fn(r) for r in rs]) for rs in (ref_a, new_a))
            print(f"  {name:18s}: rho(reference, {label}) = {spearman(fa, fn_):.4f} all, "
                  f"{spearman(fa[run], fn_[run]):.4f} run genomes, "
                  f"{spearman(fa[~run], fn_[~run]):.4f} random")
        fails = (sum(r.failed for r in ref_a), sum(r.failed for r in new_a))
        print(f"  failed evaluations: reference {fails[0]}, {label} {fails[1]}")
        for cls in ("tripod", "bound"):
            sel = [i for i, c in zip(idx, cls_a, strict=True) if c == cls]
            if sel:
                sr = np.mean([stable_fraction(ref_a[i].trace) for i in sel])
                sn = np.mean([stable_fraction(new_a[i].trace) for i in sel])
                dr = np.mean([ref_a[i].trace.distance for i in sel])
                dn = np.mean([new_a[i].trace.distance for i in sel])
                print(f"  run genomes classed {cls} ({len(sel)}): distance {dr:.3f} -> {dn:.3f} m,"
                      f" stable fraction {sr:.3f} -> {sn:.3f}")
        tripod(label, over, base)
        cls_n = [classify(new_a[i].trace).label for i in idx]
        changed = [(panel[i]["source"], x, y) for i, x, y in zip(idx, cls_a, cls_n, strict=True)
                   if x != y]
        print(f"  gait class changes reference -> {label}: {len(changed)} of {len(idx)}"
              + "".join(f"\n     {src}: {x} -> {y}" for src, x, y in changed))
        print(f"  panel evaluations/s (batches of 32, one thread): reference {n / t_ref:.2f}, "
              f"{label} {n / t_new:.2f}, ratio {t_ref / t_new:.2f}")


def tripod(label: str, over: dict, base: dict) -> None:
    """The hand-written tripod's distance, stable fraction and class (3 noise seeds)."""
    from sgoce_dist.sim.environment import Environment
    from sgoce_dist.sim.evaluate import evaluate
    from sgoce_dist.sim.gait import classify, stable_fraction
    from sgoce_dist.sim.reference import tripod_cpg
    from sgoce_dist.sim.runner import plan_from_evaluator
    from sgoce_dist.sim.schedule import InputSchedule

    cfg = plan_from_evaluator({**base["evaluator"], **over}).config
    r = [evaluate(tripod_cpg(), Environment(), InputSchedule(), 1000, s, cfg)
         for s in (SEED_A, SEED_B, SEED_B + 1)]
    d = np.mean([x.trace.distance for x in r])
    s = np.mean([stable_fraction(x.trace) for x in r])
    cls = sorted({classify(x.trace).label for x in r})
    print(f"  reference tripod under {label}: distance {d:.4f} m, stable {s:.3f}, class {cls} "
          f"(mean of 3 noise seeds)")


if __name__ == "__main__":
    main()
