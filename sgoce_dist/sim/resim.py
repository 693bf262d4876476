"""Re-simulation of one logged evaluation, with the body's poses recorded (monitor, replay).

``resimulate(experiment, genome, seed)`` runs exactly the worker's computation
(:func:`sgoce_dist.sim.runner.simulate_genomes`, aggregated as
:func:`~sgoce_dist.sim.runner.evaluate_genomes` does, failures and non-finite numbers
turned into ``failed`` / ``-inf`` as the worker's ``safe`` wrapper does), so its fitness is
bit-identical to the logged one, and additionally records, after every control cycle,
the world poses of the torso, hips, feet and antenna tips.

How poses are recorded without touching the evaluation: the evaluation's own code runs
with an ``observer`` (:func:`sgoce_dist.sim.evaluate.evaluate_batch`) that copies
``xpos``/``xquat``/``site_xpos`` after every cycle; it only reads the state, so the numbers
are unchanged (tests/sim/test_resim.py checks this against ``evaluate_genome``).

The result is msgpack-ready (lists, scalars and little-endian float64 bytes) so that a
process without MuJoCo (the coordinator) can receive and draw it with numpy alone; see
``sgoce_dist.coordinator.viz_data`` for the decoder.
"""

from __future__ import annotations

import math
import platform
from collections.abc import Mapping
from typing import Any

import mujoco
import numpy as np

from sgoce_dist.core.eatypes import normalise_result
from sgoce_dist.core.runner import experiment_spec
from sgoce_dist.core.tree import Genome
from sgoce_dist.sim.environment import Circle, Environment
from sgoce_dist.sim.model import LEGS
from sgoce_dist.sim.runner import aggregate, sim_plan, simulate_genomes
from sgoce_dist.wireforms import POSE_ROW, encode_poses

FORMAT = "sgoce-resim/1"


class PoseRecorder:
    """Observer of an evaluation: the world poses of each MjData after every cycle."""

    def __init__(self) -> None:
        self.runs: list[list[np.ndarray]] = []   # one list of frames per MjData seen
        self._by_data: dict[int, list[np.ndarray]] = {}
        self._ids: dict[int, tuple[np.ndarray, int, np.ndarray]] = {}

    def __call__(self, d: Any) -> None:
        frames = self._by_data.get(id(d))
        if frames is None:
            frames = self._by_data[id(d)] = []
            self.runs.append(frames)
        model = d.model
        key = id(model)
        if key not in self._ids:
            bodies = np.array([model.body(f"leg.{leg}").id for leg in LEGS]
                              + [model.body(f"foot.{leg}").id for leg in LEGS], np.int64)
            sites = np.array([model.site(f"tip.{s}").id for s in ("left", "right")], np.int64)
            self._ids[key] = (bodies, model.body("torso").id, sites)
        bodies, torso, sites = self._ids[key]
        frames.append(np.concatenate([d.xpos[torso], d.xquat[torso], d.xpos[bodies].ravel(),
                                      d.site_xpos[sites].ravel()]))


def _poses(frames: list[np.ndarray]) -> dict:
    return encode_poses(np.stack(frames) if frames else np.zeros((0, POSE_ROW)))


def _env_wire(env: Environment) -> dict:
    obstacles = []
    for ob in env.obstacles:
        if isinstance(ob, Circle):
            obstacles.append({"circle": [ob.x, ob.y, ob.radius]})
        else:
            obstacles.append({"polygon": [list(map(float, v)) for v in ob.vertices]})
    return {"name": env.name, "obstacles": obstacles,
            "sources": [[s.x, s.y] for s in env.sources], "start": list(env.start)}


def versions() -> dict:
    """Library versions that a re-simulation's numbers depend on."""
    import sgoce_dist

    return {"python": platform.python_version(), "numpy": np.__version__,
            "mujoco": mujoco.__version__,
            "sgoce_dist": getattr(sgoce_dist, "__version__", "?"),
            "machine": platform.machine()}


def resimulate(experiment: Mapping[str, Any], genome: Genome | Mapping, seed: int,
               poses: bool = True) -> dict:
    """Re-run one evaluation as a worker does; msgpack-ready result (module docstring).

    Keys: ``fitness``, ``terms``, ``failed``, ``reason`` (as the worker reports them),
    ``envs`` (per environment and ``repeats`` noise seed, environment-major, the first
    repeat on ``seed`` itself: ``trace`` = ``Trace.to_wire()``, ``poses``, obstacles,
    sources), ``network`` (``NetworkSpec.to_wire()`` or None), ``body`` (torso half
    sizes, foot radius, leg names), ``dt``, ``versions``.
    """
    g = genome if isinstance(genome, Genome) else Genome.from_wire(dict(genome))
    out: dict[str, Any] = {"format": FORMAT, "seed": int(seed), "envs": [], "network": None,
                           "versions": versions(), "legs": list(LEGS)}
    plan = None
    try:
        spec, plan = experiment_spec(experiment), sim_plan(experiment)
        out["network"] = spec.develop(g).network.to_wire()
        rec = PoseRecorder() if poses else None
        results = simulate_genomes(experiment, [g], [int(seed)], rec)[0]
        r = aggregate(experiment, results)
        fitness, terms = float(r.fitness), {str(k): float(v) for k, v in r.terms.items()}
        failed, reason = bool(r.failed), str(r.reason)[:1000]
        # one entry per environment and repeat (environment-major; repeat 0 = ``seed``)
        envs = [env for env in plan.arenas(int(seed)) for _ in range(plan.repeats)]
        for i, (env, sr) in enumerate(zip(envs, results, strict=True)):
            e = {**_env_wire(env), "total": float(sr.total), "failed": bool(sr.failed),
                 "reason": sr.reason, "trace": sr.trace.to_wire()}
            if rec is not None and i < len(rec.runs):  # start + one frame per cycle
                e["poses"] = _poses(rec.runs[i][:sr.trace.cycles + 1])
            out["envs"].append(e)
    except Exception as exc:  # as the worker's safe(): the evaluation fails
        fitness, terms, failed = -math.inf, {}, True
        reason = f"{type(exc).__name__}: {exc}"[:1000]
    # the worker's rule, the same function: failures and non-finite numbers are -inf
    out.update(normalise_result(fitness, terms, failed, reason))
    if plan is not None:
        body = plan.config.body
        out["body"] = {"torso_half": [s / 2 for s in body.torso_size],
                       "foot_radius": body.foot_radius, "legs": list(LEGS)}
        out["dt"] = plan.config.control_dt
    return out


def trace_of(env_result: Mapping) -> Any:
    """The :class:`~sgoce_dist.sim.trace.Trace` of one ``envs`` entry (for the figures)."""
    from sgoce_dist.sim.trace import Trace

    return Trace.from_wire(dict(env_result["trace"]))


def environment_of(experiment: Mapping[str, Any], index: int = 0, seed: int = 0
                   ) -> Environment:
    """The experiment's ``index``-th environment in the evaluation with seed ``seed``
    (arenas drawn per evaluation differ by seed; for the trajectory figure)."""
    return sim_plan(experiment).arenas(int(seed))[index]


def serve(requests: Any, results: Any) -> None:
    """Child-process loop: ``requests.get()`` -> ``resimulate`` -> ``results.put()``.

    A request is ``{"key": ..., "experiment": ..., "genome": wire, "seed": int}``; None
    stops the loop. Replies are ``{"key": ..., "result": resimulate(...)}`` or
    ``{"key": ..., "error": text}``.
    """
    while True:
        req = requests.get()
        if req is None:
            return
        try:
            res = resimulate(req["experiment"], req["genome"], int(req["seed"]))
            results.put({"key": req.get("key"), "result": res})
        except Exception as exc:  # never let the child die on one request
            results.put({"key": req.get("key"), "error": f"{type(exc).__name__}: {exc}"})
