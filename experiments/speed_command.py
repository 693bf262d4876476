"""The boolean-command stage's tests and figures (the paper's Figures 14 and 15).

For each run folder of a speed-control experiment (``fitness = "speed"``; its champion and
its log): re-simulate the champion with the experiment's own command schedule on fresh
noise seeds and report, per True / False interval, the distance covered (Figure 14:
distance against time, True intervals shaded); then clamp the command at 0, 0.1, ..., 1
for the whole evaluation and report the mean distance of ``--runs`` noise seeds (Figure
15). Training success: on every seed, the animat moves < ``--still`` m (0.05) in each True
interval and > ``--walk`` m (0.10) in each False interval after the first.

    .venv/bin/python experiments/speed_command.py runs/speed_s0 [--out docs/figures/speed_s0]
        [--champion 0 --prefix speed]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from champion_report import (  # noqa: E402
    add_to_index,
    champion_file_of,
    experiment_file_of,
    logged_run,
)


def intervals(schedule: list, duration: int) -> list[tuple[int, int, bool]]:
    """(start, end, command True) of each piece of a ``[[cycle, c0, c1], ...]`` schedule."""
    cuts = [(int(c), float(v) > 0.5) for c, v, *_ in schedule if int(c) < duration]
    if not cuts or cuts[0][0] != 0:
        cuts.insert(0, (0, False))
    ends = [c for c, _ in cuts[1:]] + [duration]
    return [(a, b, on) for (a, on), b in zip(cuts, ends, strict=True)]


def travelled(com: np.ndarray, a: int, b: int) -> float:
    """Ground distance between the centre of mass at cycles a and b - 1."""
    return float(np.hypot(*(com[b - 1, :2] - com[a, :2])))


def main() -> int:
    from sgoce_dist.core.grammar import parse_genome
    from sgoce_dist.sim.figures import _save, plt
    from sgoce_dist.sim.resim import resimulate, trace_of

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folder", type=Path)
    p.add_argument("--out", type=Path, default=None, help="figure folder (default: none)")
    p.add_argument("--seeds", type=int, nargs="+", default=[1001, 1002, 1003])
    p.add_argument("--runs", type=int, default=10, help="noise seeds per clamped value")
    p.add_argument("--still", type=float, default=0.05)
    p.add_argument("--walk", type=float, default=0.10)
    p.add_argument("--champion", type=int, default=None, metavar="S",
                   help="commit the champion as experiments/champions/<prefix>_seed<S>.genome "
                        "with its measurements in experiments/champions/index.json")
    p.add_argument("--prefix", default="speed", help="champion file prefix (default speed)")
    a = p.parse_args()
    exp, _ = logged_run(a.folder)
    genome = parse_genome((a.folder / "champion.genome").read_text())
    ev = exp["evaluator"]
    duration = int(ev.get("duration_cycles", 1000))
    pieces = intervals(ev.get("schedule", []), duration)
    report: dict = {"folder": str(a.folder), "seeds": {}, "clamped": {}}
    ok = True
    traces = {}
    for s in a.seeds:
        tr = trace_of(resimulate(exp, genome, s, poses=False)["envs"][0])
        traces[s] = tr
        moves = [(on, travelled(tr.com, lo, hi)) for lo, hi, on in pieces]
        seed_ok = all(d < a.still for on, d in moves if on) and all(
            d > a.walk for k, (on, d) in enumerate(moves) if not on and k > 0)
        ok &= seed_ok
        report["seeds"][s] = {"moves": moves, "ok": seed_ok}
        print(f"seed {s}: " + ", ".join(f"{'True' if on else 'False'} {d:.2f} m"
                                         for on, d in moves) + f"  -> {'ok' if seed_ok else 'no'}")
    print(f"training success on all seeds: {'YES' if ok else 'no'}")
    values = [round(v, 1) for v in np.linspace(0, 1, 11)]
    for v in values:
        e = {**exp, "evaluator": {**ev, "schedule": [[0, v, 0.0]]}}
        ds = [trace_of(resimulate(e, genome, 2000 + r, poses=False)["envs"][0]).distance
              for r in range(a.runs)]
        report["clamped"][v] = float(np.mean(ds))
        print(f"command clamped at {v:.1f}: mean distance {np.mean(ds):.2f} m "
              f"(min {min(ds):.2f}, max {max(ds):.2f}, {a.runs} runs)", flush=True)
    report["training_success"] = ok
    if a.out:
        a.out.mkdir(parents=True, exist_ok=True)
        fig, ax = plt.subplots(figsize=(6, 3))
        for lo, hi, on in pieces:
            if on:
                ax.axvspan(lo, hi, color="0.85", label="command True" if lo == min(
                    x for x, _, o in pieces if o) else None)
        for s, tr in traces.items():
            d = np.hypot(*(tr.com[:, :2] - tr.com[0, :2]).T)
            ax.plot(np.arange(tr.cycles), d, label=f"noise seed {s}")
        ax.set_xlabel("cycle (10 ms)")
        ax.set_ylabel("distance from start (m)")
        ax.set_title(f"{a.folder.name}: distance under the boolean command", fontsize=9)
        ax.legend(fontsize=7)
        _save(fig, a.out / "speed_distance_vs_time.png")
        fig, ax = plt.subplots(figsize=(5, 3))
        ax.plot(values, [report["clamped"][v] for v in values], "o-")
        ax.set_xlabel("command value (clamped for 1000 cycles)")
        ax.set_ylabel(f"mean distance, {a.runs} runs (m)")
        ax.set_title(f"{a.folder.name}: distance against a clamped command", fontsize=9)
        ax.grid(alpha=0.3)
        _save(fig, a.out / "speed_distance_vs_command.png")
        (a.out / "speed_report.json").write_text(json.dumps(report, indent=1, default=str))
    if a.champion is not None:
        commit_champion(a.folder, exp, a.champion, a.prefix, a.seeds, report)
    return 0


def commit_champion(folder: Path, exp: dict, seed: int, prefix: str, noise_seeds: list[int],
                    report: dict) -> None:
    """Write the champion genome and its index entry (stage ``speed``); the experiment
    file and the frozen walker are found from what the run logged."""
    root = Path(__file__).resolve().parent
    d = root / "champions"
    name = f"{prefix}_seed{seed}.genome"
    (d / name).write_text((folder / "champion.genome").read_text())
    base = champion_file_of(exp["setup"]["locomotion"])
    entry = {"stage": "speed", "genome": f"experiments/champions/{name}",
             "experiment": experiment_file_of(exp), "seed": seed,
             "frozen": base, "base": base, "noise_seeds": noise_seeds,
             "moves": [[[bool(on), round(float(x), 3)] for on, x in report["seeds"][s]["moves"]]
                       for s in noise_seeds],
             "training_success": [bool(report["seeds"][s]["ok"]) for s in noise_seeds],
             "clamped": {str(k): round(float(v), 3) for k, v in report["clamped"].items()}}
    index_path = add_to_index(entry)
    print(f"wrote {d / name} and {index_path}")


if __name__ == "__main__":
    sys.exit(main())
