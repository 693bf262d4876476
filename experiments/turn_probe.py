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
"""

from __future__ import annotations

import argparse
import math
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
BASE = {SEPARATE: ROOT / "champions/obstacle_separate_seed1.genome",
        CIRCLES: ROOT / "champions/obstacle_circles_seed0.genome"}
OFF = "SIMULT3[SETBIAS(b=-4.0) DEFTAU SIMULT4[NOLINK NOLINK NOLINK NOLINK]]"
REACH = 2.0
"""The largest r of a GROW2 under the default instruction ranges."""
CELLS = {"UP.R1": (2.5, 1.5), "UP.R2": (2.5, 0.0), "UP.R3": (2.5, -1.5),
         "UP.L1": (-2.5, 1.5), "UP.L2": (-2.5, 0.0), "L2 inner": (-0.36, -0.08),
         "L3 outer": (-1.45, -0.95), "L3 inner": (-0.75, -1.0), "R3 inner": (0.75, -1.0)}
"""Module-0 cells by position (LOCO1's, after pruning; ``--all`` lists them all)."""
NAMED = {"hold R1": [("UP.R1", -8.0)], "hold R2": [("UP.R2", -8.0)],
         "hold L1": [("UP.L1", -8.0)], "hold L2": [("UP.L2", -8.0)],
         "lift L2": [("UP.L2", 8.0)],
         "L2 inner -8": [("L2 inner", -8.0)], "L3 outer +8": [("L3 outer", 8.0)],
         "L2 inner -8, L3 outer +8": [("L2 inner", -8.0), ("L3 outer", 8.0)],
         "L2 inner -8, L3 inner -8": [("L2 inner", -8.0), ("L3 inner", -8.0)],
         "R3 inner +3.64": [("R3 inner", 3.64)],
         "hold R1 R2": [("UP.R1", -8.0), ("UP.R2", -8.0)],
         "hold R1 R2, L2 inner -8": [("UP.R1", -8.0), ("UP.R2", -8.0), ("L2 inner", -8.0)]}


def load(path: Path, overrides: dict | None = None) -> dict:
    return parse_experiment(path.read_text(), read=lambda p: (path.parent / p).read_text(),
                            overrides=overrides)


def module_tree(precursor, bias: float, links: list[tuple[tuple[float, float], float]]) -> str:
    """A GRAM3 neuron with ``GROW2`` links aimed at module-0 points (its module is 2)."""
    out = []
    for (x, y), w in links:
        a, r = aim(precursor, (x, y + 20.0))
        out.append(f"GROW2(a={a!r},r={r!r},w={w!r})")
    out += ["NOLINK"] * (4 - len(out))
    return f"SIMULT3[SETBIAS(b={bias!r}) DEFTAU SIMULT4[{' '.join(out)}]]"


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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1001, 1002])
    ap.add_argument("--all", action="store_true", help="every module-0 cell in reach, +-8")
    ap.add_argument("--write-mirrored", type=Path, metavar="DIR")
    args = ap.parse_args(argv)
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
