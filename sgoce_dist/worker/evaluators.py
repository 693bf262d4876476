"""Evaluators a worker can run, selected by ``experiment["evaluator"]["kind"]``.

``make_evaluator(experiment)`` returns ``f(genome, seed) -> dict`` with keys ``fitness``
(float), ``terms`` (dict name -> float), ``failed`` (bool), ``reason`` (str). ``genome``
is a :class:`~sgoce_dist.core.tree.Genome` or its wire form.

Kinds:
- ``null``: instant; fitness is a deterministic function of the genome's canonical wire
  bytes and the seed (for benchmarks and tests). Options: ``nan_fraction`` (that fraction
  of evaluations, chosen deterministically, return NaN as a diverging simulation would),
  ``fail_fraction`` (raise an exception).
- ``sleep``: like ``null`` but takes ``seconds`` of wall-clock time (simulated remote
  workers); releases the GIL.
- ``cpu``: like ``null`` but burns ``iterations`` of pure-Python arithmetic (holds the GIL;
  for scaling benchmarks).
- ``sim``: ``sgoce_dist.sim.runner.evaluate_genome(experiment, genome, seed)``.
- ``oscillation``: ``sgoce_dist.core.runner.evaluate_genome(experiment, genome, seed)``.
- ``sect``: ``sgoce_dist.robot.training.evaluate_genome(experiment, genome, seed)`` (the
  SECT robot's training model, in lockstep).

A non-finite fitness or term from any evaluator becomes ``failed=True`` with reason
``"non-finite fitness"`` (fitness ``-inf``), and an exception becomes ``failed=True`` with
the exception text: the evaluation is reported, never lost, never a crash.
"""

from __future__ import annotations

import hashlib
import importlib
import math
import struct
import time
from collections.abc import Callable
from typing import Any

import msgpack

from ..core.eatypes import normalise_result

Evaluator = Callable[[Any, int], dict]

#: evaluator kinds that do CPU work in Python (threads would serialise on the GIL)
CPU_KINDS = {"sim", "oscillation", "cpu", "sect"}


def _wire(genome: Any) -> Any:
    return genome.to_wire() if hasattr(genome, "to_wire") else genome


def _genome_obj(genome: Any) -> Any:
    if hasattr(genome, "to_wire"):
        return genome
    from ..core.tree import Genome

    return Genome.from_wire(genome)


def _unit(genome: Any, seed: int, salt: bytes = b"") -> float:
    """A deterministic number in [0, 1) from the genome's wire bytes and the seed.

    The wire form's own key order is used (``Genome.to_wire`` is deterministic and msgpack
    keeps map order), which is much cheaper than canonicalising."""
    h = hashlib.sha256(msgpack.packb(_wire(genome), use_bin_type=True)
                       + struct.pack("<Q", seed & (2**64 - 1)) + salt).digest()
    return int.from_bytes(h[:8], "little") / 2**64


def _null_like(opts: dict, work: Callable[[], None] | None) -> Evaluator:
    nan_fraction = float(opts.get("nan_fraction", 0.0))
    fail_fraction = float(opts.get("fail_fraction", 0.0))

    def evaluate(genome: Any, seed: int) -> dict:
        if work is not None:
            work()
        u = _unit(genome, seed)
        if fail_fraction and _unit(genome, seed, b"fail") < fail_fraction:
            raise RuntimeError("null evaluator: injected failure")
        if nan_fraction and _unit(genome, seed, b"nan") < nan_fraction:
            return {"fitness": math.nan, "terms": {"u": math.nan}, "failed": False, "reason": ""}
        return {"fitness": u, "terms": {"u": u}, "failed": False, "reason": ""}

    return evaluate


def _runner(module: str, experiment: dict) -> Evaluator:
    mod = importlib.import_module(module)  # lazily: the sim needs MuJoCo

    def evaluate(genome: Any, seed: int) -> dict:
        return _as_dict(mod.evaluate_genome(experiment, _genome_obj(genome), seed))

    return evaluate


def _as_dict(r: Any) -> dict:
    if isinstance(r, dict):
        return r
    return {"fitness": float(r.fitness), "terms": dict(r.terms),
            "failed": bool(getattr(r, "failed", False)), "reason": str(getattr(r, "reason", ""))}


def make_evaluator(experiment: dict) -> Evaluator:
    """Build the evaluator the experiment names (see module docstring)."""
    opts = dict(experiment.get("evaluator", {}) or {})
    kind = opts.get("kind", "sim")
    if kind == "null":
        raw = _null_like(opts, None)
    elif kind == "sleep":
        seconds = float(opts.get("seconds", 0.01))
        raw = _null_like(opts, lambda: time.sleep(seconds))
    elif kind == "cpu":
        iterations = int(opts.get("iterations", 200_000))

        def burn() -> None:
            x = 0
            for i in range(iterations):
                x = (x * 31 + i) & 0xFFFFFFFF

        raw = _null_like(opts, burn)
    elif kind == "sim":
        raw = _runner("sgoce_dist.sim.runner", experiment)
    elif kind == "oscillation":
        raw = _runner("sgoce_dist.core.runner", experiment)
    elif kind == "sect":
        raw = _runner("sgoce_dist.robot.training", experiment)
    else:
        raise ValueError(f"unknown evaluator kind {kind!r} (null, sleep, cpu, sim, oscillation, "
                         "sect)")
    return safe(raw)


def _normalise(r: Any) -> dict:
    """One evaluator result as a checked dict (:func:`~sgoce_dist.core.eatypes.normalise_result`,
    the rule replay applies too)."""
    return normalise_result(r["fitness"], r.get("terms", {}), bool(r.get("failed", False)),
                            str(r.get("reason", "")))


def _crashed(e: Exception) -> dict:
    return {"fitness": -math.inf, "terms": {}, "failed": True,
            "reason": f"{type(e).__name__}: {e}"[:1000]}


def safe(raw: Evaluator) -> Evaluator:
    """Wrap an evaluator: exceptions and non-finite numbers become failed results."""

    def evaluate(genome: Any, seed: int) -> dict:
        try:
            return _normalise(raw(genome, seed))
        except Exception as e:  # the evaluation fails, the worker does not
            return _crashed(e)

    return evaluate


BatchEvaluator = Callable[[list, list], list]


def make_batch_evaluator(experiment: dict) -> BatchEvaluator:
    """``f(genomes, seeds) -> [result dict]``: several evaluations in one call.

    The ``sim`` kind evaluates a batch together (one batched CTRNN, one MjData each:
    about twice the throughput of one at a time, with identical results); other kinds
    loop. If a batch raises, its genomes are evaluated one by one, so one bad genome
    fails alone.
    """
    one = make_evaluator(experiment)
    if (experiment.get("evaluator") or {}).get("kind", "sim") != "sim":
        return lambda genomes, seeds: [one(g, s) for g, s in zip(genomes, seeds, strict=True)]
    mod = importlib.import_module("sgoce_dist.sim.runner")

    def many(genomes: list, seeds: list) -> list:
        try:
            rs = mod.evaluate_genomes(experiment, [_genome_obj(g) for g in genomes], seeds)
            return [_normalise(_as_dict(r)) for r in rs]
        except Exception:
            return [one(g, s) for g, s in zip(genomes, seeds, strict=True)]

    return many


# ---------------------------------------------------------------- process-pool entry point
_POOL_CACHE: dict[str, BatchEvaluator] = {}


def pool_evaluate(config_hash: str, experiment: dict, genomes: list, seeds: list,
                  deadline: float = math.inf) -> tuple:
    """Run in a spawned pool process: evaluate and time a batch of genomes; ``None``
    for results when the batch starts after ``deadline`` (unix s: nobody waits for it)."""
    if time.time() > deadline:
        return None, time.time(), time.time()
    ev = _POOL_CACHE.get(config_hash)
    if ev is None:
        ev = _POOL_CACHE[config_hash] = make_batch_evaluator(experiment)
    t0 = time.time()
    rs = ev(genomes, seeds)
    return rs, t0, time.time()
