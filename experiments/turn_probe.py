"""How hard can an antenna contact turn the frozen walker? A probe of the obstacle stage.

Module 3 of the separate-halves obstacle experiment gets a hand-written left half: one
neuron held on (bias 4, so its output is sigma(4) = 0.98, as while its antenna touches)
with ``GROW2`` links of weight ``w`` to chosen cells of module 0; the right half stays off
(bias -4, no links). The frozen LOCO1 + GRAD2 then walk for 6 s in an empty arena whose
source is 30 m ahead (GRAD2 barely steers). Printed per probe and noise seed: the heading
of the path (degrees, + = left, over 1 s windows centred at 1-5 s), the distance walked
and the stable fraction. A probe is *in reach* when every link has r <= 2, the range a
GRAM3 ``GROW2`` may draw; the others show what a longer link would do.

    .venv/bin/python experiments/turn_probe.py [--seeds 1001 1002] [--all]
        [--write-mirrored DIR]

``--all`` adds every module-0 cell in reach with w = +8 and -8 (60 more probes, 20 s
on two seeds); without it, the named probes (5 s). ``--write-mirrored DIR`` writes each
named probe as a mirrored avoidance module on the circles experiment, driven by the
antennae (bias -4), as ``DIR/<name>.genome``, for ``sgoce test GENOME --experiment
experiments/obstacle_avoidance_circles.toml --envs training``.

``--reflexes DIR`` writes the reflexes of ``REFLEXES`` the same way on the circles
experiment whose module 3 may also link into GRAD2 (``into_goal``), some of them
inhibiting GRAD2's cells on the touching side, and tests each with ``sgoce test`` on the
five training arenas and on the same arenas with the source moved 30 m ahead, where
GRAD2 smells almost nothing (15 s): reached and collided, summed over ``--seeds``
(about 10 s per reflex and seed).

``--memory-reflex FILE`` writes ``MEMORY``, a contact reflex with a memory, as a mirrored
module on the experiment whose module 3 may also DRAW from its own cells
(``obstacle_avoidance_circles_recurrent.toml``): on a touch it holds the other front leg
down and tips GRAD2 away from the touching side, and a self-connection keeps it on for
seconds after the touch ends.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import tempfile
from pathlib import Path

import numpy as np

from sgoce_dist.core.experiment import build_experiment, parse_experiment
from sgoce_dist.core.grammar import parse_genome
from sgoce_dist.core.setups import aim
from sgoce_dist.core.tree import Genome
from sgoce_dist.sim.resim import resimulate, trace_of

ROOT = Path(__file__).resolve().parent
SEPARATE = ROOT / "obstacle_avoidance_separate.toml"
CIRCLES = ROOT / "obstacle_avoidance_circles.toml"
INTO_GOAL = ROOT / "obstacle_avoidance_circles_into_goal.toml"
RECURRENT = ROOT / "obstacle_avoidance_circles_recurrent.toml"
BASE = {SEPARATE: ROOT / "champions/obstacle_separate_seed1.genome",
        CIRCLES: ROOT / "champions/obstacle_circles_seed0.genome",
        INTO_GOAL: ROOT / "champions/obstacle_circles_seed0.genome",
        RECURRENT: ROOT / "baselines/obstacle_reflex_robust_goal.genome"}
OFF = "SIMULT3[SETBIAS(b=-4.0) DEFTAU SIMULT4[NOLINK NOLINK NOLINK NOLINK]]"
REACH = 2.0
"""The largest r of a GROW2 under the default instruction ranges."""
CELLS = {"UP.R1": (2.5, 1.5), "UP.R2": (2.5, 0.0), "UP.R3": (2.5, -1.5),
         "UP.L1": (-2.5, 1.5), "UP.L2": (-2.5, 0.0), "L2 inner": (-0.36, -0.08),
         "L3 outer": (-1.45, -0.95), "L3 inner": (-0.75, -1.0), "R3 inner": (0.75, -1.0),
         "L2 cell": (-1.0, 0.0)}
"""Module-0 cells by position (LOCO1's, after pruning; ``--all`` lists them all); the L2
cell is the left middle leg's precursor cell."""
NAMED = {"hold R1": [("UP.R1", -8.0)], "hold R2": [("UP.R2", -8.0)],
         "hold L1": [("UP.L1", -8.0)], "hold L2": [("UP.L2", -8.0)],
         "lift L2": [("UP.L2", 8.0)],
         "L2 inner -8": [("L2 inner", -8.0)], "L3 outer +8": [("L3 outer", 8.0)],
         "L2 inner -8, L3 outer +8": [("L2 inner", -8.0), ("L3 outer", 8.0)],
         "L2 inner -8, L3 inner -8": [("L2 inner", -8.0), ("L3 inner", -8.0)],
         "R3 inner +3.64": [("R3 inner", 3.64)],
         "hold R1 R2": [("UP.R1", -8.0), ("UP.R2", -8.0)],
         "hold R1 R2, L2 inner -8": [("UP.R1", -8.0), ("UP.R2", -8.0), ("L2 inner", -8.0)]}
GOAL_CELLS = {"G.L outer": (-1.31, 10.66), "G.L inner": (-0.21, 9.35),
              "G.R outer": (1.31, 10.66), "G.R inner": (0.21, 9.35)}
"""GRAD2's cells (module 1, in its layer: 10 units above module 0's) after pruning that
module 3 can link to: ``odour.left`` feeds the ``G.L`` cells, ``odour.right`` the ``G.R``
ones; ``G.L outer`` drives ``PS.L2``, ``G.L inner`` inhibits ``G.R inner`` and GRAD2's
right precursor cell. GRAD2's precursor cells (+-1, 10) cannot be reached: module 0's
middle-leg precursor cells sit at the same place in their layer, and the tie goes to
module 0 (``L2 cell``)."""
LAYER = {**{c: (x, y + 20.0) for c, (x, y) in CELLS.items()},
         **{c: (x, y + 10.0) for c, (x, y) in GOAL_CELLS.items()}}
"""Every named cell's position as seen from module 3's layer (20 units above module 0's),
the point a GROW2 of module 3 aims at (the projections between modules are translations)."""
GRAD2_OFF = [("G.L outer", -8.0), ("G.L inner", -8.0)]
REFLEXES = {"hold R1 R2": [("UP.R1", -8.0), ("UP.R2", -8.0)],
            "hold R1": [("UP.R1", -8.0)],
            "GRAD2 left off": GRAD2_OFF,
            "hold R1, GRAD2 left off": [("UP.R1", -8.0), *GRAD2_OFF],
            "hold R1 R2, GRAD2 left off": [("UP.R1", -8.0), ("UP.R2", -8.0), *GRAD2_OFF],
            "hold R1, GRAD2 left off, L2 cell -8": [("UP.R1", -8.0), *GRAD2_OFF,
                                                    ("L2 cell", -8.0)],
            "GRAD2 left off, L2 cell -8": [*GRAD2_OFF, ("L2 cell", -8.0)],
            "GRAD2 left off, G.R inner +8": [*GRAD2_OFF, ("G.R inner", 8.0)],
            "GRAD2 left off, L2 inner -8, L2 cell -8": [*GRAD2_OFF, ("L2 inner", -8.0),
                                                         ("L2 cell", -8.0)]}
"""Contact reflexes of the left half (mirrored on the right), for ``--reflexes``."""
MEMORY = {"links": [("UP.R1", -8.0), ("G.L inner", -8.0), ("G.R inner", 8.0)],
          "bias": -4.0, "tau": 1.5, "self": 5.0}
"""``--memory-reflex``: off until a touch (bias -4); the touch (+8 from the antenna) and
the self-connection (+5) together drive it on, and after the touch the self-connection
alone holds it near its threshold for a few time constants before it falls back."""


def load(path: Path, overrides: dict | None = None) -> dict:
    return parse_experiment(path.read_text(), read=lambda p: (path.parent / p).read_text(),
                            overrides=overrides)


def module_tree(precursor, bias: float, links: list[tuple[tuple[float, float], float]],
                layer: bool = False, tau: float | None = None,
                self_weight: float | None = None) -> str:
    """A GRAM3 neuron with ``GROW2`` links aimed at module-0 points (its module is 2), or
    with ``layer`` at points of module 3's own layer (``LAYER``); ``tau``: its time
    constant (else the default); ``self_weight``: a ``DRAW`` from itself (GRAM3+DRAW)."""
    out = []
    for (x, y), w in links:
        a, r = aim(precursor, (x, y) if layer else (x, y + 20.0))
        out.append(f"GROW2(a={a!r},r={r!r},w={w!r})")
    if self_weight is not None:
        out.append(f"DRAW(a=0.0,r=0.0,w={float(self_weight)!r})")
    out += ["NOLINK"] * (4 - len(out))
    t = "DEFTAU" if tau is None else f"SETTAU(tau={float(tau)!r})"
    return f"SIMULT3[SETBIAS(b={bias!r}) {t} SIMULT4[{' '.join(out)}]]"


def memory_reflex() -> str:
    """The genome text of ``MEMORY`` on ``RECURRENT``."""
    lp = next(p for p in build_experiment(load(RECURRENT)).setup.precursors
              if p.name == "precursor.antenna.left")
    m = MEMORY
    return with_module(RECURRENT, {"12": module_tree(
        lp, m["bias"], [(LAYER[c], w) for c, w in m["links"]], layer=True, tau=m["tau"],
        self_weight=m["self"])})


def with_module(exp: Path, trees: dict[str, str]) -> str:
    """The base genome's text with subprograms ``"12"`` / ``"13"`` replaced."""
    lines = BASE[exp].read_text().splitlines()
    return "\n".join(f"{ln.split(':')[0]}: {trees[ln.split(':')[0]]}"
                     if ln.split(":")[0] in trees else ln for ln in lines) + "\n"


def walk(d: dict, genome: Genome, seed: int) -> tuple[list[int], float, float]:
    """Headings at 1-5 s (degrees), distance walked (m), stable fraction."""
    tr = trace_of(resimulate(d, genome, seed, poses=False)["envs"][0])
    com = tr.com
    heads = [round(math.degrees(math.atan2(*(com[k + 50, :2] - com[k - 50, :2])[::-1])))
             for k in (100, 200, 300, 400, 500)]
    return heads, float(np.linalg.norm(com[-1, :2] - com[0, :2])), float(tr.stable.mean())


def run_reflexes(folder: Path, seeds: list[int]) -> None:
    """``--reflexes``: each of ``REFLEXES`` as a mirrored module on ``INTO_GOAL``, with the
    sources where they are and moved 30 m ahead; printed as reached and collided."""
    from sgoce_dist.tools.cli_test import main as sgoce_test

    folder.mkdir(parents=True, exist_ok=True)
    d = load(INTO_GOAL)
    lp = next(p for p in build_experiment(d).setup.precursors
              if p.name == "precursor.antenna.left")
    far = folder / "sources_30m_ahead.toml"
    far.write_text("duration_cycles = 1500\n" + "".join(
        f"[[environment]]\nname = {e['name']!r}\nsource = [30.0, 0.0]\n"
        + "".join(f"{k} = {json.dumps(e[k])}\n" for k in ("circles", "walls") if k in e)
        for e in d["evaluator"]["environments"]))
    base = parse_genome(with_module(INTO_GOAL, {"12": OFF}))
    near = load(INTO_GOAL, {"evaluator": {"environments": [{"name": "near",
                                                            "source": [1.0, 1.0]}],
                                          "duration_cycles": 600}})
    for s in seeds:
        heads, walked, stable = walk(near, base, s)
        print(f"GRAD2 alone (module 3 off), source at (1, 1) m, noise seed {s}: headings "
              f"at 1-5 s {heads} deg, walked {walked:.2f} m, stable {stable:.2f}")
    n = len(d["evaluator"]["environments"]) * len(seeds)
    print(f"mirrored reflexes on {INTO_GOAL.name}, noise seeds {seeds} ({n} runs a set)")
    print("reflex (left half; the right mirrored) | in reach | training: reached, collided"
          " | sources 30 m ahead: collided, walked m")
    for name, links in REFLEXES.items():
        text = with_module(INTO_GOAL, {"12": module_tree(
            lp, -4.0, [(LAYER[c], w) for c, w in links], layer=True)})
        parse_genome(text)
        genome = folder / (name.replace(",", "").replace(" ", "_") + ".genome")
        genome.write_text(text)
        rows = {}
        for envs in ("training", str(far)):
            with tempfile.TemporaryDirectory() as out, \
                    contextlib.redirect_stdout(io.StringIO()):
                sgoce_test([str(genome), "--experiment", str(INTO_GOAL), "--envs", envs,
                            "--out", out, "--seed", *map(str, seeds)])
                rows[envs] = [a for s in seeds for a in json.loads(
                    (Path(out) / f"seed-{s}" / "test.json").read_text())["arenas"]]
        train, ahead = rows["training"], rows[str(far)]
        reach = all(math.dist(LAYER[c], lp.pos) <= REACH for c, _ in links)
        print(f"{name} | {'yes' if reach else 'no'} | "
              f"{sum(a['reached'] and not a['collided'] for a in train)}, "
              f"{sum(a['collided'] for a in train)} | {sum(a['collided'] for a in ahead)}, "
              f"{sum(a['distance'] for a in ahead) / len(ahead):.2f}", flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1001, 1002])
    ap.add_argument("--all", action="store_true", help="every module-0 cell in reach, +-8")
    ap.add_argument("--write-mirrored", type=Path, metavar="DIR")
    ap.add_argument("--reflexes", type=Path, metavar="DIR",
                    help="test the contact reflexes on the into_goal experiment")
    ap.add_argument("--memory-reflex", type=Path, metavar="FILE",
                    help="write the contact reflex with a memory (GRAM3+DRAW)")
    args = ap.parse_args(argv)
    if args.memory_reflex:
        args.memory_reflex.write_text(memory_reflex())
        print(f"wrote {args.memory_reflex}")
        return 0
    if args.reflexes:
        run_reflexes(args.reflexes, args.seeds)
        return 0
    empty = {"evaluator": {"environments": [{"name": "empty", "source": [30.0, 0.0]}],
                           "duration_cycles": 600}}
    d = load(SEPARATE, empty)
    spec = build_experiment(d)
    left = next(p for p in spec.setup.precursors if p.name == "precursor.antenna.left")
    home = (left.pos[0], left.pos[1] - 20.0)
    probes = {k: [(CELLS[c], w) for c, w in v] for k, v in NAMED.items()}
    if args.all:
        net = spec.develop(parse_genome(with_module(SEPARATE, {"12": OFF, "13": OFF}))).network
        motor = {int(i): m for m, i in zip(net.motor_names, net.motor_index, strict=True)}
        for i in np.nonzero(net.module[:len(net.tau)] == 0)[0]:
            xy = tuple(float(v) for v in net.positions[i])
            if math.dist(xy, home) <= REACH - 0.01:
                for w in (8.0, -8.0):
                    probes[f"{motor.get(int(i), f'cell {i}')} {xy[0]:+.2f},{xy[1]:+.2f} "
                           f"{w:+.0f}"] = [(xy, w)]
    print(f"left half on, right half off; {len(probes)} probes x noise seeds {args.seeds}")
    print("probe | in reach | per seed: headings at 1-5 s (deg, + left), walked m, stable")
    base = walk(d, parse_genome(with_module(SEPARATE, {"12": OFF, "13": OFF})), args.seeds[0])
    print(f"module off | - | {base[0]}, {base[1]:.2f} m, {base[2]:.2f}")
    for name, links in probes.items():
        g = parse_genome(with_module(SEPARATE, {"12": module_tree(left, 4.0, links),
                                                "13": OFF}))
        reach = all(math.dist(xy, home) <= REACH for xy, _ in links)
        runs = [walk(d, g, s) for s in args.seeds]
        print(f"{name} | {'yes' if reach else 'no'} | "
              + "; ".join(f"{h}, {m:.2f} m, {s:.2f}" for h, m, s in runs), flush=True)
    if args.write_mirrored:
        args.write_mirrored.mkdir(parents=True, exist_ok=True)
        circ = build_experiment(load(CIRCLES))
        lp = next(p for p in circ.setup.precursors if p.name == "precursor.antenna.left")
        for name in NAMED:
            text = with_module(CIRCLES, {"12": module_tree(lp, -4.0, probes[name])})
            parse_genome(text)
            out = args.write_mirrored / (name.replace(",", "").replace(" ", "_") + ".genome")
            out.write_text(text)
        print(f"wrote {len(NAMED)} mirrored modules under {args.write_mirrored}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
