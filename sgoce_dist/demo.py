"""``sgoce demo``: evolve tripod oscillations in-process, without physics.

Runs the sequential driver :func:`sgoce_dist.core.evolve.evolve` (the same decisions
as the distributed runtime in ordered mode with W = 1) on
``experiments/demo_oscillation.toml`` (or another experiment with an ``oscillation``
evaluator), shows a progress line and writes the champion's genome and network, and an MCAP run log
(``run.mcap``: the same records a coordinator writes, so ``sgoce inspect`` reads it)
with ``history.csv`` / ``history.png``.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from . import protocol as P
from .clihelp import parser
from .config import add_initial_genomes, load_experiment
from .coordinator.log import RunLog
from .core.evolve import EvalTask, evolve
from .core.oscillation import DEFAULT_DT, LEGS, TRIPOD_A, run_open_loop
from .core.runner import evaluate_genome, experiment_spec, oscillation_options
from .progress import ProgressLine

DEFAULT = Path(__file__).resolve().parent.parent / "experiments" / "demo_oscillation.toml"


def plot_motor_traces(traces: np.ndarray, names: tuple[str, ...], dt: float,
                      path: Path, title: str = "") -> Path:
    """PNG of the UP outputs of the six legs (tripod A blue, B orange) over PS/RS of L1."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    col = {n: i for i, n in enumerate(names)}
    t = np.arange(len(traces)) * dt
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(8, 4.5), sharex=True,
                                 gridspec_kw={"height_ratios": [3, 1]})
    for row, leg in enumerate(LEGS):
        colour = "tab:blue" if leg in TRIPOD_A else "tab:orange"
        ax.plot(t, traces[:, col[f"UP.{leg}"]] - 1.1 * row, color=colour, lw=1)
    ax.set_yticks([-1.1 * r + 0.5 for r in range(len(LEGS))], [f"UP.{g}" for g in LEGS])
    ax.set_title(title or "motoneuron outputs (tripod A blue, B orange)", fontsize=9)
    for m, c in (("PS", "tab:green"), ("RS", "tab:red")):
        bx.plot(t, traces[:, col[f"{m}.L1"]], color=c, lw=1, label=f"{m}.L1")
    bx.legend(loc="upper right", fontsize=7)
    bx.set_xlabel("time (units of tau)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``sgoce demo``."""
    p = parser("sgoce demo", __doc__, first_line=True)
    p.add_argument("experiment", nargs="?", default=str(DEFAULT))
    p.add_argument("--budget", type=int, help="offspring events (default: the file's)")
    p.add_argument("--seed", type=int, help="run seed (default: the file's)")
    p.add_argument("--pop", type=int, help="population size (default: the file's)")
    p.add_argument("--out", default=None,
                   help="output directory (default runs/demo-s<seed>-<date>-<time>; an "
                        "existing run folder is refused unless --force)")
    p.add_argument("--force", action="store_true", help="overwrite the run in --out")
    p.add_argument("--no-figures", action="store_true", help="skip champion/motor_traces.png")
    p.add_argument("--init", nargs="+", action="extend", default=None, metavar="GENOME",
                   help="genome files that take the first slots of the initial population")
    args = p.parse_args(argv)
    evo = {k: v for k, v in (("budget", args.budget), ("seed", args.seed),
                             ("pop_size", args.pop)) if v is not None}
    d = load_experiment(args.experiment, {"evolution": evo} if evo else None)
    if args.init:
        d = add_initial_genomes(d, args.init)
    spec = experiment_spec(d)
    out = Path(args.out or f"runs/demo-s{spec.seed}-{time.strftime('%Y%m%d-%H%M%S')}")
    if (out / "run.mcap").exists() and not args.force:
        print(f"sgoce demo: {out} already holds a run; choose another --out (or --force)",
              file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    runlog = RunLog(out / "run.mcap")
    runlog.write("/run", {"run": f"demo-{spec.name}-s{spec.seed}", "coordinator": "demo",
                          "experiment": d, "config_hash": P.config_hash(d),
                          "seed": spec.seed, "budget": spec.budget, "mode": "ordered",
                          "window": spec.ea.window, "protocol": list(P.VERSION)})
    t_started = time.monotonic()
    bar = ProgressLine(spec.budget, "demo", unit="events")
    state: dict = {"evaluations": 0, "first_success": None}

    def evaluate(task: EvalTask):
        r = evaluate_genome(d, task.genome, task.seed)
        state["evaluations"] += 1
        if state["first_success"] is None and r.terms.get("success", 0.0) >= 1.0:
            # offspring event number (0: a member of the initial population)
            state["first_success"] = max(0, state["evaluations"] - spec.ea.pop_size)
        return r

    def progress(rec: dict) -> None:
        bar.update(int(rec["events"]), float(rec["best"]),
                   f"median {rec.get('median', float('nan')):.3g}")

    def record(topic: str, m: dict) -> None:
        runlog.write(topic, m)
        runlog.maybe_flush()

    try:
        res = evolve(spec.genome_spec, evaluate, spec.budget, spec.seed, spec.ea, progress,
                     record)
        runlog.write("/summary", {"integrated": res.evaluations, "failures": 0,
                                  "rejections": {}, "dropped": 0, "done": True,
                                  "best": res.fitness, "champion_fitness": res.fitness,
                                  "digest": res.digest})
    finally:
        runlog.close()
    bar.update(spec.budget, res.fitness, final=True)
    champ = evaluate_genome(d, res.genome, 0)
    dev = spec.develop(res.genome)
    (out / "champion.genome").write_text(res.genome.to_text() + "\n")
    (out / "champion.network.json").write_text(json.dumps(dev.network.to_wire()))
    summary = {"experiment": spec.name, "seed": spec.seed, "budget": spec.budget,
               "evaluations": res.evaluations, "fitness": res.fitness,
               "terms": dict(champ.terms), "sizes": vars(dev.sizes), "digest": res.digest,
               "first_success_event": state["first_success"]}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    if not args.no_figures:
        opts = oscillation_options(spec)
        opts.pop("transient", None)  # the figure shows the whole run
        traces, _ = run_open_loop(dev.network, seed=0, **opts)
        dt = float(opts.get("dt", DEFAULT_DT))
        plot_motor_traces(traces, dev.network.motor_names, dt, out / "champion" /
                          "motor_traces.png", f"{spec.name} seed {spec.seed}: champion "
                          f"{res.fitness:.3f}")
    ok = "yes" if champ.terms.get("success", 0.0) >= 1.0 else "no"
    first = state["first_success"]
    when = "no network succeeded" if first is None else f"first success at event {first}"
    print(f"champion fitness {res.fitness:.4f} (success: {ok}; {when}) after "
          f"{res.evaluations} evaluations; {dev.sizes.interneurons_after} interneurons, "
          f"{dev.sizes.connections_after} connections after pruning; written to {out}/")
    try:  # the same summary, history.csv and history.png as `sgoce evolve`
        from .coordinator.report import report

        _, lines = report(out / "run.mcap", out, time.monotonic() - t_started,
                          res.evaluations)
        print("\n".join([f"history: {out / 'history.csv'}, {out / 'history.png'}",
                         *lines[1:]]))
    except Exception as exc:  # noqa: BLE001 (the run itself is done and written)
        print(f"no run report: {exc}", file=sys.stderr)
    return 0
