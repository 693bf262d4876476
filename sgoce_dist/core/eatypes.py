"""The EA's records: its configuration (:class:`EAConfig`) and the evaluation task and
result exchanged over the ask/tell seam (docs/interfaces.md)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from .tree import Genome


class EvolverError(ValueError):
    """Misuse of the ask/tell seam (unknown or duplicate eval id, bad migrant...)."""


# ------------------------------------------------------------------------------ config
@dataclass(frozen=True)
class EAConfig:
    """Parameters of the EA; defaults are the paper's (§3.3) or ours (docs/ea.md).

    Attributes:
        pop_size: ``N`` individuals per island (ring).
        radius: ``R`` of the neighbourhood law ``p_s = max(R − d, 0)/R²``.
        p_crossover: probability of crossover ``p_c``.
        p_mutation: probability of subtree mutation ``p_m``.
        binom_n, binom_p: the Binomial(n, p) number of parameters to perturb.
        param_sigma: Gaussian σ of a parameter perturbation as a fraction of its range.
        n_islands: number of rings owned by this Evolver.
        migration_interval: ``M`` offspring events integrated on an island between two
            of its emigrations to the next island (0 = never).
        n_migrants: ``k`` migrants per migration.
        window: ``W`` (ordered mode): offspring ``k`` needs results ``0..k−W`` integrated.
        ordered: ordered (reproducible) or unordered integration.
        reevaluate: the probability that an offspring event re-evaluates an individual
            (tournament-selected around the event's position) on the event's noise seed
            instead of breeding; its fitness becomes the mean of its evaluations.
        champion_min_evals: with ``reevaluate > 0`` or ``confirm_top > 0``, an individual
            evaluated at least this many times outranks, as champion, every individual
            evaluated fewer times (``champion_evaluations``).
        prior_evals: tournaments compare each individual's mean of ``n`` evaluations
            shrunk towards the ring's median as if it had this many more evaluations
            scoring the median (0 = the raw means); with ``reevaluate`` one lucky draw
            no longer outranks a mean of many.
        confirm_top: the share of each ring, ranked by mean fitness, that may not stay
            on fewer than ``champion_min_evals`` evaluations: while the ring's best
            ``ceil(confirm_top · N)`` hold such an individual with no re-evaluation in
            flight, an offspring event re-evaluates the best of them instead of
            breeding (0 = never). A lucky first draw is confirmed or leaves the top
            within about ``window`` events.
    """

    pop_size: int = 200
    radius: float = 4
    p_crossover: float = 0.6
    p_mutation: float = 0.2
    binom_n: int = 6
    binom_p: float = 0.5
    param_sigma: float = 0.1
    n_islands: int = 1
    migration_interval: int = 1000
    n_migrants: int = 2
    window: int = 1
    ordered: bool = True
    reevaluate: float = 0.0
    champion_min_evals: int = 2
    prior_evals: float = 0.0
    confirm_top: float = 0.0

    def __post_init__(self) -> None:
        def err(name: str, want: str) -> None:
            raise ValueError(f"EAConfig.{name} must be {want}, got {getattr(self, name)!r}")

        def is_int(v: object) -> bool:
            return isinstance(v, (int, np.integer)) and not isinstance(v, bool)

        for name, lo in (("pop_size", 2), ("binom_n", 0), ("n_islands", 1),
                         ("migration_interval", 0), ("n_migrants", 0), ("window", 1),
                         ("champion_min_evals", 1)):
            v = getattr(self, name)
            if not is_int(v) or v < lo:
                err(name, f"an integer >= {lo}")
        for name in ("p_crossover", "p_mutation", "binom_p"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
                err(name, "a number in [0, 1]")
        v = self.reevaluate
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v < 1.0:
            err("reevaluate", "a number in [0, 1)")
        v = self.confirm_top
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
            err("confirm_top", "a number in [0, 1]")
        v = self.prior_evals
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                math.isfinite(v) and v >= 0):
            err("prior_evals", "a finite number >= 0")
        r = self.radius
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not (
                math.isfinite(r) and r > 0):
            err("radius", "a finite number > 0")
        s = self.param_sigma
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not (
                math.isfinite(s) and s >= 0):
            err("param_sigma", "a finite number >= 0")
        if not isinstance(self.ordered, bool):
            err("ordered", "a bool")
        if self.n_migrants > self.pop_size:
            err("n_migrants", f"<= pop_size ({self.pop_size})")

    @property
    def champion_evaluations(self) -> int:
        """Evaluations an individual needs to outrank, as champion, every individual
        with fewer: ``champion_min_evals`` with re-evaluation or confirmation (a few
        lucky draws do not make a champion once an individual evaluated that often
        exists), else 1."""
        return self.champion_min_evals if self.reevaluate > 0 or self.confirm_top > 0 else 1

    @classmethod
    def from_dict(cls, d: Mapping[str, object]) -> EAConfig:
        """Build from a mapping (e.g. a TOML table); unknown keys are an error."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown EAConfig keys {unknown}; known: {sorted(known)}")
        return cls(**d)  # type: ignore[arg-type]

    def to_dict(self) -> dict:
        """Plain dict (msgpack/TOML-ready); ``from_dict`` inverts it."""
        return asdict(self)


# ------------------------------------------------------------------------- task/result
@dataclass(frozen=True)
class EvalTask:
    """An evaluation request (docs/interfaces.md)."""

    eval_id: int          # global, dense, starts at 0 (initial population first)
    island: int
    genome: Genome
    seed: int             # derived from (run seed, eval_id); seeds the simulation noise


@dataclass(frozen=True)
class EvalResult:
    """An evaluation outcome. ``fitness`` is maximised; ``−inf`` = failed evaluation."""

    fitness: float                      # total; -inf for a failed evaluation
    terms: Mapping[str, float] = field(default_factory=dict)  # named fitness terms
    failed: bool = False
    reason: str = ""

    @classmethod
    def failure(cls, reason: str) -> EvalResult:
        """A failed evaluation (fitness ``−inf``)."""
        return cls(-math.inf, {}, True, reason)

    @property
    def effective_fitness(self) -> float:
        """The fitness the population uses: ``−inf`` if failed, NaN or ``+inf``."""
        f = float(self.fitness)
        if self.failed or math.isnan(f) or f == math.inf:
            return -math.inf
        return f

    def to_dict(self) -> dict:
        """Msgpack-ready form."""
        return {"fitness": float(self.fitness), "terms": dict(self.terms),
                "failed": self.failed, "reason": self.reason}

    @classmethod
    def from_dict(cls, d: Mapping) -> EvalResult:
        """Inverse of :meth:`to_dict`."""
        return cls(float(d["fitness"]), dict(d.get("terms", {})), bool(d.get("failed", False)),
                   str(d.get("reason", "")))


def normalise_result(fitness: float, terms: Mapping, failed: bool, reason: str) -> dict:
    """An evaluation's outcome as every side reports it (worker, replay): a failed result
    has fitness ``-inf`` and a reason (``"failed"`` when none was given); a non-finite
    fitness or term makes it failed with reason ``"non-finite fitness"``; non-finite terms
    are dropped; a successful result has no reason. Strings are capped at 1000 chars."""
    fitness = float(fitness)
    terms = {str(k): float(v) for k, v in dict(terms).items()}
    finite = {k: v for k, v in terms.items() if math.isfinite(v)}
    if failed:
        return {"fitness": -math.inf, "terms": finite, "failed": True,
                "reason": str(reason)[:1000] or "failed"}
    if not math.isfinite(fitness) or len(finite) != len(terms):
        return {"fitness": -math.inf, "terms": finite, "failed": True,
                "reason": "non-finite fitness"}
    return {"fitness": fitness, "terms": terms, "failed": False, "reason": ""}


__all__ = ["EAConfig", "EvalResult", "EvalTask", "EvolverError", "normalise_result"]
