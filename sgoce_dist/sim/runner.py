"""Worker-side evaluation of genomes in the simulator (the ``sim`` evaluator).

``evaluate_genome(experiment, genome, seed)`` develops the genome on the experiment's
setup and runs the closed loop; ``evaluate_genomes`` does several at once (one batched
CTRNN, one MjData each; results identical to one at a time). The ``[evaluator]`` table:

* ``fitness``: ``locomotion`` | ``speed`` | ``goal`` | ``obstacle`` | ``switch`` (the
  conditional three-phase evaluation, :mod:`sgoce_dist.sim.switch`), with the
  :class:`~sgoce_dist.sim.fitness.FitnessSpec` constants (``epsilon``, ``k``, ...);
* ``duration_cycles`` (default 1000), ``schedule`` = ``[[cycle, c0, c1], ...]``;
* ``environment`` = ``flat`` | ``rough`` (``terrain_seed``, ``terrain_amplitude``), or
  ``environments`` = a list of arena tables (``source``, ``terrain_seed``, ``circles``,
  ``boxes``, ``triangles``, ``polygons``, ``walls``: see ``_env``), scored as their mean;
* ``profile`` = ``fast`` (default) | ``fine`` | ``reference``: the physics settings, and
  ``body_model`` = ``upright`` (default) | ``slung``: the animat
  (:mod:`sgoce_dist.sim.profiles`), both overridden by explicit keys below;
* :class:`~sgoce_dist.sim.evaluate.SimConfig` fields (``noise``, ``neural_dt``, ...) and
  ``body`` = a table of :class:`~sgoce_dist.sim.model.BodyConfig` overrides;
* ``repeats`` (default 1): simulations per environment, each with its own bias-noise seed
  (the first is the evaluation's seed, the others derived from it: :func:`repeat_seeds`),
  combined by ``repeat_score`` = ``mean`` (default) | ``min``: one noisy simulation
  flatters the genome that selection keeps;
* ``arena_mirror`` (default false), ``arena_jitter`` (m, default 0): the ``environments``
  drawn per evaluation from its seed, each mirrored with probability 1/2 and its obstacles
  moved (:mod:`sgoce_dist.sim.arena_draw`); every repeat of an evaluation sees the same
  arenas.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import msgpack
import numpy as np

from sgoce_dist.core.evolve import EvalResult
from sgoce_dist.core.experiment import ExperimentError, canonical
from sgoce_dist.core.runner import experiment_spec
from sgoce_dist.core.tree import Genome
from sgoce_dist.sim.arena_draw import ArenaDraw, drawn_arenas
from sgoce_dist.sim.environment import (
    Circle,
    Environment,
    OdourSource,
    RoughTerrain,
    box,
    polygon,
    triangle,
    walls,
)
from sgoce_dist.sim.evaluate import SimConfig, evaluate_arenas
from sgoce_dist.sim.fitness import FitnessSpec
from sgoce_dist.sim.model import BodyConfig
from sgoce_dist.sim.profiles import apply_profile
from sgoce_dist.sim.schedule import InputSchedule
from sgoce_dist.sim.switch import evaluate_switch
from sgoce_dist.sim.trace import SimResult

_FIT = {f.name for f in dataclasses.fields(FitnessSpec)} - {"name"}
_SIM = {f.name for f in dataclasses.fields(SimConfig)} - {"body"}
_OWN = {"kind", "fitness", "duration_cycles", "schedule", "environment", "environments",
        "terrain_seed", "terrain_amplitude", "body", "profile", "body_model", "repeats",
        "repeat_score", "arena_mirror", "arena_jitter"}
REPEAT_SCORES = ("mean", "min")


@dataclasses.dataclass(frozen=True)
class SimPlan:
    """Everything but the network: environments, schedule, duration, config, fitness,
    how many noise seeds each environment is simulated with (``repeats``) and how
    their totals combine (``repeat_score``), and how the environments are drawn per
    evaluation (``draw``)."""

    envs: tuple[Environment, ...]
    schedule: InputSchedule
    duration: int
    config: SimConfig
    fitness: FitnessSpec
    repeats: int = 1
    repeat_score: str = "mean"
    draw: ArenaDraw = ArenaDraw()

    def arenas(self, seed: int) -> tuple[Environment, ...]:
        """The environments of the evaluation with seed ``seed``."""
        return drawn_arenas(self.envs, seed, self.draw)


def repeat_seeds(seed: int, repeats: int) -> list[int]:
    """The bias-noise seeds of ``repeats`` simulations of one evaluation: ``seed`` itself
    first (so ``repeats = 1`` is the plain evaluation), then 63 bits of
    ``SeedSequence([seed, r])`` for r = 1, 2, ..."""
    out = [int(seed)]
    for r in range(1, repeats):
        lo, hi = np.random.SeedSequence([int(seed), r]).generate_state(2, np.uint32)
        out.append(((int(hi) << 32) | int(lo)) >> 1)
    return out


ENV_KEYS = {"name", "source", "terrain_seed", "terrain_amplitude", "circles", "boxes",
            "triangles", "polygons", "walls"}


def _env(t: Mapping[str, Any], i: int) -> Environment:
    """One arena table: ``source = [x, y]``, ``circles = [[x, y, r], ...]``, ``boxes =
    [[x, y, length, width, angle?], ...]`` (angle in rad), ``triangles = [[x, y, size,
    angle?], ...]`` (equilateral, circumradius ``size``), ``polygons = [[[x, y], ...],
    ...]`` (any simple polygon), ``walls = [half_x, half_y]``, ``terrain_seed``,
    ``terrain_amplitude``, ``name``."""
    unknown = sorted(set(t) - ENV_KEYS)
    if unknown:
        raise ValueError(f"environment {i}: unknown key(s) {unknown}; known: {sorted(ENV_KEYS)}")
    terrain = None
    if "terrain_seed" in t:
        terrain = RoughTerrain(int(t["terrain_seed"]), float(t.get("terrain_amplitude", 0.03)))
    obstacles: list = [Circle(float(x), float(y), float(r)) for x, y, r in t.get("circles", [])]
    obstacles += [box(*map(float, b)) for b in t.get("boxes", [])]
    obstacles += [triangle(*map(float, tr)) for tr in t.get("triangles", [])]
    for poly in t.get("polygons", []):
        obstacles += list(polygon([(float(x), float(y)) for x, y in poly]))
    if "walls" in t:
        obstacles += list(walls(float(t["walls"][0]), float(t["walls"][1])))
    sources = (OdourSource(float(t["source"][0]), float(t["source"][1])),) if "source" in t \
        else ()
    return Environment(terrain=terrain, sources=sources, obstacles=tuple(obstacles),
                       name=str(t.get("name", f"env{i}")))


def plan_from_evaluator(ev: Mapping[str, Any]) -> SimPlan:
    """Build the :class:`SimPlan` of an ``[evaluator]`` table (clear errors on bad keys)."""
    unknown = sorted(set(ev) - _OWN - _FIT - _SIM)
    if unknown:
        raise ExperimentError(f"[evaluator]: unknown key(s) {unknown}")
    try:
        ev = apply_profile(ev)
        fit = FitnessSpec(str(ev.get("fitness", "locomotion")),
                          **{k: ev[k] for k in _FIT if k in ev})
        body = BodyConfig(**ev.get("body", {}))
        cfg = SimConfig(body=body, **{k: ev[k] for k in _SIM if k in ev})
        if "environments" in ev:
            envs = tuple(_env(t, i) for i, t in enumerate(ev["environments"]))
        elif ev.get("environment", "flat") == "rough":
            envs = (_env({"terrain_seed": ev.get("terrain_seed", 0), "name": "rough",
                          "terrain_amplitude": ev.get("terrain_amplitude", 0.03)}, 0),)
        elif ev.get("environment", "flat") == "flat":
            envs = (Environment(),)
        else:
            raise ValueError(f"environment {ev['environment']!r}: expected flat or rough")
        schedule = InputSchedule(tuple((int(c), tuple(float(v) for v in vals))
                                       for c, *vals in ev.get("schedule", [])))
        repeats, how = ev.get("repeats", 1), str(ev.get("repeat_score", "mean"))
        if not isinstance(repeats, int) or isinstance(repeats, bool) or repeats < 1:
            raise ValueError(f"repeats must be an integer >= 1, got {repeats!r}")
        if how not in REPEAT_SCORES:
            raise ValueError(f"repeat_score {how!r}: expected one of {REPEAT_SCORES}")
        draw = ArenaDraw(ev.get("arena_mirror", False), ev.get("arena_jitter", 0.0))
        if draw.active and "environments" not in ev:
            raise ValueError("arena_mirror and arena_jitter draw the environments list; "
                             "this evaluator has none")
        if draw.active and fit.task.phased:
            raise ValueError(f"fitness {fit.name!r} does not draw arenas per evaluation")
    except (TypeError, ValueError, KeyError) as exc:
        raise ExperimentError(f"[evaluator]: {exc}") from exc
    return SimPlan(envs, schedule, int(ev.get("duration_cycles", 1000)), cfg, fit,
                   repeats, how, draw)


@functools.lru_cache(maxsize=16)
def _plan(packed: bytes) -> SimPlan:
    return plan_from_evaluator(msgpack.unpackb(packed, raw=False))


def sim_plan(experiment: Mapping[str, Any]) -> SimPlan:
    """The (cached) :class:`SimPlan` of an experiment dict."""
    return _plan(msgpack.packb(canonical(experiment["evaluator"]), use_bin_type=True))


def _mean(results: Sequence[SimResult], repeats: int = 1, how: str = "mean") -> EvalResult:
    """One evaluation's result from its simulations (environment-major, ``repeats`` per
    environment): terms are means over all; the total is the mean over environments of
    each environment's repeats combined by ``how`` (``mean`` or ``min``). A term only some
    simulations report (a phase of the transient-stimuli stage that one noise seed
    reaches and another does not) is the mean over those that report it."""
    bad = [r for r in results if r.failed]
    if bad:
        return EvalResult(float("-inf"), dict(bad[0].terms), True, bad[0].reason)
    if len(results) == 1:
        return EvalResult(results[0].total, dict(results[0].terms))
    terms = {}
    for k in dict.fromkeys(k for r in results for k in r.terms):
        vals = [r.terms[k] for r in results if k in r.terms]
        terms[k] = sum(vals) / len(vals)
    if repeats == 1:
        terms.update({f"env{i}.total": r.total for i, r in enumerate(results)})
        return EvalResult(sum(r.total for r in results) / len(results), terms)
    per_env = []
    for e in range(len(results) // repeats):
        totals = [r.total for r in results[e * repeats:(e + 1) * repeats]]
        terms.update({f"env{e}.rep{j}.total": t for j, t in enumerate(totals)})
        per_env.append(min(totals) if how == "min" else sum(totals) / repeats)
    return EvalResult(sum(per_env) / len(per_env), terms)


def aggregate(experiment: Mapping[str, Any], results: Sequence[SimResult]) -> EvalResult:
    """One genome's :class:`EvalResult` from its :func:`simulate_genomes` results."""
    plan = sim_plan(experiment)
    return _mean(results, plan.repeats, plan.repeat_score)


def simulate_genomes(experiment: Mapping[str, Any], genomes: Sequence[Genome],
                     seeds: Sequence[int], observer: Callable[[Any], None] | None = None
                     ) -> list[list[SimResult]]:
    """Develop and simulate genomes; per genome, one :class:`SimResult` per environment
    and repeat (environment-major: environment 0's ``repeats`` noise seeds first; the
    first repeat of each uses the genome's own seed; the environments drawn from it,
    :meth:`SimPlan.arenas`). ``observer`` is passed to
    :func:`~sgoce_dist.sim.evaluate.evaluate_arenas`."""
    spec, plan = experiment_spec(experiment), sim_plan(experiment)
    k = plan.repeats
    nets = [spec.develop(g).network for g in genomes for _ in range(k)]
    run_seeds = [s for seed in seeds for s in repeat_seeds(seed, k)]
    if plan.fitness.task.phased:
        per_env = [evaluate_switch(nets, env, plan.duration, run_seeds, plan.config,
                                   plan.fitness, observer) for env in plan.envs]
    else:
        drawn = [plan.arenas(seed) for seed in seeds for _ in range(k)]  # per network
        grid = [[d[e] for d in drawn] for e in range(len(plan.envs))]
        per_env = evaluate_arenas(nets, grid, plan.schedule, plan.duration, run_seeds,
                                  plan.config, plan.fitness, observer)
    return [[per_env[e][i * k + j] for e in range(len(plan.envs)) for j in range(k)]
            for i in range(len(genomes))]


def evaluate_genomes(experiment: Mapping[str, Any], genomes: Sequence[Genome],
                     seeds: Sequence[int]) -> list[EvalResult]:
    """Evaluate several genomes in one batch (same results as one at a time)."""
    return [aggregate(experiment, rs) for rs in simulate_genomes(experiment, genomes, seeds)]


def evaluate_genome(experiment: Mapping[str, Any], genome: Genome, seed: int) -> EvalResult:
    """Develop ``genome`` and evaluate it in the experiment's environment(s)."""
    return evaluate_genomes(experiment, [genome], [seed])[0]


def evaluator_problem(ev: Any) -> str | None:
    """Why the simulator refuses an ``[evaluator]`` table, in one line (None: accepted)."""
    try:
        plan_from_evaluator(ev)
    except Exception as exc:
        return str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return None


def check_main() -> int:
    """``python -m sgoce_dist.sim.runner`` with an ``[evaluator]`` table as JSON on stdin:
    exit 0 if the simulator accepts it, else print why (one line) and exit 2. The
    coordinator runs this in a child process before a run (it never imports MuJoCo)."""
    import json
    import sys

    try:
        problem = evaluator_problem(json.load(sys.stdin))
    except ValueError as exc:
        problem = f"the [evaluator] table is not JSON: {exc}"
    if problem:
        print(problem)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(check_main())
