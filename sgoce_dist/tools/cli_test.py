"""``sgoce test RUN --envs FILE.toml``: a logged controller in arenas it never saw.

The generalisation harness (the paper's Figures 21 and 24). ``RUN_OR_GENOME`` is a run
log (``run.mcap``) or the folder holding it (its newest log, a resumed run's
``run.r<k>.mcap`` if there is one), where ``--eval`` picks the evaluation (default: the
champion); or a genome file, simulated with ``--experiment EXP.toml`` (``--set`` as for
evolve), by default the experiment its entry in the ``index.json`` beside it names (a
committed champion). ``FILE.toml`` holds ``[[environment]]`` tables, each an arena as in an
experiment's ``environments`` list (``name``, ``source``, ``circles``, ``boxes``,
``triangles``, ``polygons``, ``walls``, ``terrain_seed``) and optionally a top-level
``duration_cycles``; ``--envs training`` takes the run's own training environments;
``--duration-cycles`` overrides both durations. Each arena is simulated alone with the
run's (or the genome's) experiment (setup, frozen modules, fitness, physics), once, on
noise seed ``--seed``: a run that scored each evaluation on several noise draws
(``repeats``) is tested one draw at a time, so that reached and collided are one
simulation's, not a mean of several; a run that drew its arenas per evaluation
(``arena_mirror``, ``arena_jitter``) is tested in the arenas as written; one trained with
its torso inflated for the collision test (``collision_margin``) is tested on the torso
itself, unless ``--set evaluator.collision_margin=M`` asks for a margin. Per arena it
prints whether the goal was reached (centre between the antenna tips within the goal
radius), whether the torso hit an obstacle, the time it took, the closest approach, the
distance walked, the stable fraction, the falls and the fitness; it writes ``test.json``
and ``trajectories.png`` (every arena on one page) into ``--out``. Several ``--seed``
values run each in turn, each into ``--out``/seed-<N>, and end with one line of the counts
per seed.
Exit status: 0, or 2 for bad arguments.

Like ``replay`` and ``export``, it needs the simulator, imported lazily in :func:`main`.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tomllib
from pathlib import Path

from ..clihelp import parser
from .cli_replay import load_eval_arg


def read_arenas(path: Path) -> tuple[list[dict], int | None]:
    """The ``[[environment]]`` tables of an arena file and its optional duration."""
    with open(path, "rb") as f:
        d = tomllib.load(f)
    envs = d.get("environment", [])
    unknown = sorted(set(d) - {"environment", "duration_cycles", "description"})
    if unknown or not isinstance(envs, list) or not envs:
        raise ValueError(f"{path}: needs [[environment]] tables (and optionally "
                         f"duration_cycles, description); unknown keys {unknown}")
    dur = d.get("duration_cycles")
    if dur is not None and (not isinstance(dur, int) or dur < 1):
        raise ValueError(f"{path}: duration_cycles must be a positive integer, got {dur!r}")
    return [dict(e, name=e.get("name", f"arena{i}")) for i, e in enumerate(envs)], dur


def build_parser() -> argparse.ArgumentParser:
    p = parser("sgoce test", __doc__)
    p.add_argument("log", metavar="RUN_OR_GENOME",
                   help="run log (run.mcap), its folder (its newest log: a resumed run's "
                   "run.r<k>.mcap), or a genome file (a committed champion, or any genome "
                   "with --experiment)")
    p.add_argument("--envs", required=True, help="arena file ([[environment]]), or "
                   "'training': the run's own training environments")
    p.add_argument("--eval", dest="eval_id", default="champion",
                   help="eval id, or 'champion' (default); run logs only")
    p.add_argument("--experiment", default=None, metavar="EXP.toml",
                   help="a genome's experiment (default: its entry in the index.json "
                   "beside it)")
    p.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                   help="override an experiment value, as for evolve (genome files only)")
    p.add_argument("--seed", type=int, nargs="+", default=[1001],
                   help="noise seed(s) (default 1001); several: each in turn")
    p.add_argument("--duration-cycles", type=int, default=None, metavar="N",
                   help="simulate N cycles (10 ms each) per arena, over the arena file's "
                   "duration_cycles and the run's own (a longer t_max, as the paper tried "
                   "for goals it missed)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: next "
                   "to the log, test-<arena file name>; for a genome, <genome "
                   "name>/test-<arena file name> here)")
    return p


def champion_experiment(genome: Path) -> Path:
    """The experiment file of a committed champion: its entry in the ``index.json`` beside
    it (paths there are relative to the repository, two folders above the index)."""
    index = genome.resolve().parent / "index.json"
    try:
        entries = json.loads(index.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"{genome}: no --experiment given and no readable index.json beside "
                         f"it ({exc})") from None
    root = index.parent.parent.parent
    for e in entries if isinstance(entries, list) else []:
        if isinstance(e, dict) and (root / str(e.get("genome", ""))).resolve() == \
                genome.resolve() and "experiment" in e:
            return root / str(e["experiment"])
    raise ValueError(f"{genome}: not in {index}; name its experiment with --experiment")


def check_fixed(genome, template) -> None:
    """ValueError unless ``genome`` has the template's subprogram count and its fixed and
    frozen subprograms (a genome grown on other frozen modules is another controller)."""
    if len(genome.subprograms) != len(template.fixed):
        raise ValueError(f"the genome has {len(genome.subprograms)} subprograms, the "
                         f"experiment's setup {len(template.fixed)}")
    for i, tree in enumerate(template.fixed):
        if tree is not None and genome.subprograms[i].to_text() != tree.to_text():
            raise ValueError(f"the genome's subprogram {i} differs from the experiment's "
                             f"({template.role(i)})")


def _target(args: argparse.Namespace):
    """``(experiment, genome, title, label, id, folder for the default --out)`` of a run log
    (id: the eval id) or a genome file (id: its file name); None, the problem printed, if
    it can't."""
    log = Path(args.log)
    if log.suffix == ".genome" or args.experiment is not None:
        if args.eval_id != "champion":
            print("sgoce test: --eval picks an evaluation of a run log, not of a genome file",
                  file=sys.stderr)
            return None
        from ..config import load_experiment, parse_sets
        from ..core.experiment import build_experiment
        from ..core.grammar import parse_genome

        try:
            exp_path = Path(args.experiment) if args.experiment else champion_experiment(log)
            exp = load_experiment(exp_path, parse_sets(args.set or []))
            genome = parse_genome(log.read_text())
            check_fixed(genome, build_experiment(exp).template)
        except (OSError, ValueError) as exc:
            print(f"sgoce test: {exc}", file=sys.stderr)
            return None
        return (exp, genome, f"{log.name} ({exp_path.name})", log.name, log.name,
                Path.cwd() / log.stem)
    if args.set:
        print("sgoce test: --set needs a genome file (a run log holds its own experiment)",
              file=sys.stderr)
        return None
    if log.is_dir():
        from ..coordinator.log import latest_log

        log = latest_log(log)
    args.log = str(log)
    loaded = load_eval_arg(args, "sgoce test")
    if loaded is None:
        return None
    s, rec = loaded
    return (s.header["experiment"], rec.request["genome"], f"{s.header.get('run', '')} eval "
            f"{rec.eval_id}", f"eval {rec.eval_id}", rec.eval_id, log.parent)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.duration_cycles is not None and args.duration_cycles <= 0:
        print(f"sgoce test: --duration-cycles must be a positive integer, got "
              f"{args.duration_cycles}", file=sys.stderr)
        return 2
    training = args.envs == "training"
    if not training:
        try:
            arenas, duration = read_arenas(Path(args.envs))
        except (OSError, ValueError, tomllib.TOMLDecodeError) as exc:
            print(f"sgoce test: {exc}", file=sys.stderr)
            return 2
    target = _target(args)
    if target is None:
        return 2
    exp, genome, title, which, ident, folder = target
    if training:  # the arenas it was evolved in, on a noise seed of your choice
        envs = exp["evaluator"].get("environments")
        if not envs:
            print("sgoce test: --envs training: the experiment has no "
                  "[evaluator].environments list; give an arena file", file=sys.stderr)
            return 2
        arenas = [dict(e, name=e.get("name", f"env{i}")) for i, e in enumerate(envs)]
        duration = None
    from ..config import parse_sets
    from ..sim.runner import plan_from_evaluator

    ev = dict(exp["evaluator"])
    ev.pop("environment", None)
    if ev.pop("repeats", 1) != 1:  # one simulation per arena and noise seed (docstring)
        print("sgoce test: the run scored each evaluation on several noise draws "
              "(repeats); each test below is one draw", file=sys.stderr)
    ev.pop("repeat_score", None)
    asked = "collision_margin" in parse_sets(args.set or []).get("evaluator", {})
    if not asked and ev.pop("collision_margin", 0.0):
        print("sgoce test: the experiment inflated the torso for its collision test "
              "(collision_margin); the tests below use the torso itself", file=sys.stderr)
    if any([ev.pop("arena_mirror", False), ev.pop("arena_jitter", 0.0)]):
        print("sgoce test: the run drew its arenas per evaluation (mirrored, obstacles "
              "moved); the tests below use each arena as written", file=sys.stderr)
    if args.duration_cycles is not None:
        duration = args.duration_cycles
    if duration is not None:
        ev["duration_cycles"] = duration
    try:
        plan_from_evaluator({**ev, "environments": arenas})  # every arena checked first
    except Exception as exc:
        print(f"sgoce test: {args.envs}: {exc}", file=sys.stderr)
        return 2
    out = args.out or folder / f"test-{'training' if training else Path(args.envs).stem}"
    counts = []
    for seed in args.seed:
        where = out if len(args.seed) == 1 else out / f"seed-{seed}"
        counts.append(_one_seed(args.log, exp, ev, arenas, genome, seed, where, title, which,
                                ident))
    if len(args.seed) > 1 and counts[0][1]:
        print(f"reached without collision on noise seeds {', '.join(map(str, args.seed))}: "
              f"{', '.join(str(ok) for ok, _ in counts)} of {counts[0][1]} arenas")
    return 0


def _one_seed(log: str, exp: dict, ev: dict, arenas: list[dict], genome, seed: int,
              out: Path, title: str, which: str, ident) -> tuple[int, int]:
    """Every arena on noise seed ``seed``: printed, ``test.json`` and ``trajectories.png``
    into ``out``; (arenas with a goal reached without collision, arenas with a goal)."""
    from ..sim.figures import trajectories_page
    from ..sim.gait import analyse
    from ..sim.resim import environment_of, resimulate, trace_of

    out.mkdir(parents=True, exist_ok=True)
    rows, panels = [], []
    for arena in arenas:
        e = {**exp, "evaluator": {**ev, "environments": [arena]}}
        res = resimulate(e, genome, seed, poses=False)
        terms = res["terms"]
        env_res = res["envs"][0] if res["envs"] else None
        trace = trace_of(env_res) if env_res else None
        row = {"arena": arena["name"], "fitness": res["fitness"] if math.isfinite(
            res["fitness"]) else None, "failed": res["failed"],
            "reached": bool(terms.get("reached", 0.0)),
            "collided": bool(terms.get("collided", 0.0)),
            "t_end": terms.get("t_end", trace.cycles * trace.dt if trace else None),
            "d_min": terms.get("d_min")}
        if trace is not None:
            g = analyse(trace)
            row.update(distance=g.distance, stable_fraction=g.stable_fraction, falls=g.falls)
        rows.append(row)
        panels.append((arena["name"], trace, environment_of(e), row))
        row["goal"] = "source" in arena
        goal = ("reached" if row["reached"] else "missed ") if row["goal"] else "no goal"
        print(f"{row['arena']:>16}: {goal} "
              f"{'COLLIDED' if row['collided'] else 'no collision'}  t {row['t_end']:.1f} s"
              + (f"  closest {row['d_min']:.2f} m" if row["d_min"] is not None else "")
              + (f"  walked {row['distance']:.2f} m, stable {row['stable_fraction']:.0%}, "
                 f"falls {row['falls']}" if "distance" in row else "")
              + ("  FAILED" if row["fitness"] is None else f"  fitness {row['fitness']:.4g}"),
              flush=True)
    goals = [r for r in rows if r["goal"]]
    ok = sum(r["reached"] and not r["collided"] for r in goals)
    if goals:
        print(f"{ok} of {len(goals)} arenas with a goal: reached without collision "
              f"({which}, noise seed {seed})")
    (out / "test.json").write_text(json.dumps({"log": log, "eval_id": ident,
                                               "seed": seed, "arenas": rows}, indent=1))
    trajectories_page(panels, out / "trajectories.png",
                      f"{title}, noise seed {seed}: {ok}/{len(goals)} reached "
                      "(line: centre of mass; reached: the point between the antenna tips "
                      "within the goal radius)")
    print(f"wrote {out}/test.json and {out}/trajectories.png")
    return ok, len(goals)


if __name__ == "__main__":
    sys.exit(main())
