"""The transient-stimuli stage's test and figure (the paper's Figure 18).

For a run folder of a ``switch`` experiment (its ``champion.genome`` and ``run.mcap``):
on fresh noise seeds, the champion's three-phase evaluation (walk; stop after S1; walk
again after S2, each phase only if the previous passed; stimulus times drawn from the
seed) and, for the figure, all three input schedules simulated in one batch whatever the
outcome: forward distance against time, S1 and S2 marked. Prints per seed the phase
reached, c2, c3, success, and whether it was walking when S1 came (``walking_at_s1``:
forward distance in the second before ``t1`` at least ``walk_min / T`` per second, the
pace that passes phase 1; ``before_s1`` is the distance from the start). A controller
that has not started walking by S1, and is kept from starting by it, passes the three
phases without stopping a walk. Writes ``<out>/switch_s<seed>.png`` and ``switch.json``.

    .venv/bin/python experiments/switch_phases.py runs/switch/s0 [--out DIR]
        [--seeds 1001 1002 1003] [--genome FILE]

``--genome`` tests another genome of the run's experiment instead of its champion (e.g.
``robust.genome`` from ``pick_robust.py``). ``--experiment EXP.toml`` in place of the run
tests ``--genome`` under that experiment's evaluation (e.g. a committed champion under a
stricter one; default ``--out``: ``<genome name>-switch`` here).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from champion_report import logged_run  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run", type=Path, nargs="?", default=None)
    p.add_argument("--experiment", type=Path, default=None,
                   help="with --genome, instead of a run: the experiment to test it under")
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--seeds", type=int, nargs="+", default=[1001, 1002, 1003])
    p.add_argument("--genome", type=Path, default=None,
                   help="genome file to test (default: the run's champion.genome)")
    args = p.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sgoce_dist.core.grammar import parse_genome
    from sgoce_dist.core.runner import experiment_spec
    from sgoce_dist.sim.evaluate import evaluate_batch
    from sgoce_dist.sim.runner import sim_plan
    from sgoce_dist.sim.switch import evaluate_switch, schedules, stimulus_times, walked_before

    if (args.run is None) == (args.experiment is None) or (args.experiment and not args.genome):
        p.error("give a run folder, or --experiment EXP.toml with --genome FILE")
    if args.experiment is not None:
        from sgoce_dist.config import load_experiment

        exp, genome = load_experiment(args.experiment, {}), args.genome
        default_out = Path(f"{genome.stem}-switch")
    else:
        exp, _wall = logged_run(args.run)
        genome = args.genome or args.run / "champion.genome"
        default_out = args.run / "switch"
    net = experiment_spec(exp).develop(parse_genome(genome.read_text())).network
    plan = sim_plan(exp)
    env, f, cfg, T = plan.envs[0], plan.fitness, plan.config, plan.duration
    out = args.out or default_out
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for seed in args.seeds:
        r = evaluate_switch([net], env, T, [seed], cfg, f)[0]
        t1, t2 = stimulus_times(seed, f)
        phases = evaluate_batch([net] * 3, env, list(schedules(t1, t2, f.pulse_cycles)), T,
                                [seed] * 3, cfg, "locomotion")
        fig, ax = plt.subplots(figsize=(7, 3.2))
        for res, label in zip(phases, ("1: no stimulus", "2: S1", "3: S1 then S2"),
                              strict=True):
            x = res.trace.com[:, 0] - res.trace.com[0, 0]
            ax.plot([i * cfg.control_dt for i in range(len(x))], x, label=label)
        for t, name in ((t1, "S1"), (t2, "S2")):
            ax.axvline(t * cfg.control_dt, color="k", lw=0.8, ls="--")
            ax.text(t * cfg.control_dt, ax.get_ylim()[1], f" {name}", va="top")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("forward distance (m)")
        ax.set_title(f"{exp['experiment']['name']} champion, noise seed {seed}: phase "
                     f"{int(r.terms['stage'])} reached, success {int(r.terms['success'])}")
        ax.legend(loc="upper left", fontsize=8)
        fig.tight_layout()
        fig.savefig(out / f"switch_s{seed}.png", dpi=120)
        plt.close(fig)
        # phases 1-3 are the same run until S1
        before = walked_before(phases[0], t1, t1)
        w = int(round(1.0 / cfg.control_dt))   # the last second before S1
        last_s = walked_before(phases[0], t1, w)
        row = {"seed": seed, "t_s1": t1 * cfg.control_dt, "t_s2": t2 * cfg.control_dt,
               **{k: round(float(v), 4) for k, v in r.terms.items()},
               "before_s1": round(before, 4), "last_s_before_s1": round(last_s, 4),
               "walking_at_s1": bool(last_s >= f.walk_min * w / T),
               "distance": [round(float(ph.trace.com[-1, 0] - ph.trace.com[0, 0]), 3)
                            for ph in phases]}
        rows.append(row)
        print(json.dumps(row))
    (out / "switch.json").write_text(json.dumps(rows, indent=1))
    ok = [r for r in rows if r["success"]]
    print(f"success on {len(ok)} of {len(rows)} noise seeds, walking when S1 came (at least "
          f"walk_min / T per second over the second before it) on "
          f"{sum(r['walking_at_s1'] for r in ok)} of those; figures in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
