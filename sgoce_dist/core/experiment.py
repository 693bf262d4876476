"""Experiment configurations: TOML text -> validated dict -> content hash.

An experiment file has the sections ``[experiment]`` (name, description),
``[setup]`` (which developmental setup, frozen modules), ``[evolution]`` (the EA's
parameters, budget and seed), ``[development]`` (guard rails, pruning) and
``[evaluator]`` (what a worker computes: ``kind`` = ``sim`` | ``oscillation`` |
``null`` | ``sleep`` | ``robot`` and its parameters), optionally ``[robot]`` (which
evaluations the coordinator also sends to robot endpoints: ``coordinator/robots.py``).
Workers receive experiments as dicts, by content hash, so the dict — not the file — is
the unit of identity: its hash is the sha256 of its canonical msgpack encoding (keys
sorted at every level).

Reading files is I/O and lives in :func:`sgoce_dist.config.load_experiment`.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import msgpack

from .development import Development, develop
from .evolve import EAConfig, Evolver
from .grammar import GRAM1, GRAM2, GrammarError, grammar_by_name, parse_genome
from .operators import GenomeSpec
from .setups import MODULE_SPACING, SETUPS, GenomeTemplate
from .substrate import DevConfig, Setup
from .tree import Genome, Tree, TreeError, parse_tree

SECTIONS = ("experiment", "setup", "evolution", "development", "evaluator", "robot")
REQUIRED = ("experiment", "setup", "evaluator")
ROBOT_EVALUATOR_KEYS = ("duration_cycles", "period_s", "neural_dt", "noise", "leg_tau",
                        "swan_speed", "leg_up")
"""Keys of an ``[evaluator]`` of kind ``robot`` (and of ``[robot.evaluator]``): what a
robot endpoint's trial takes (``robot/trial.py``)."""


class ExperimentError(ValueError):
    """A broken experiment configuration; the message names the offending key."""


def canonical(value: Any, where: str = "") -> Any:
    """Return ``value`` with dict keys sorted recursively; only TOML-like types allowed."""
    if isinstance(value, Mapping):
        out = {}
        for k in sorted(value):
            if not isinstance(k, str):
                raise ExperimentError(f"{where or 'experiment'}: key {k!r} is not a string")
            out[k] = canonical(value[k], f"{where}.{k}" if where else k)
        return out
    if isinstance(value, (list, tuple)):
        return [canonical(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise ExperimentError(f"{where}: unsupported value of type {type(value).__name__}")


def validate_experiment(d: Mapping[str, Any]) -> dict:
    """Check the section structure of an experiment dict and return its canonical form."""
    if not isinstance(d, Mapping):
        raise ExperimentError(f"an experiment must be a table, got {type(d).__name__}")
    unknown = sorted(set(d) - set(SECTIONS))
    if unknown:
        raise ExperimentError(f"unknown section(s) {unknown}; known: {list(SECTIONS)}")
    for sec in REQUIRED:
        if sec not in d:
            raise ExperimentError(f"missing section [{sec}]")
    for sec in d:
        if not isinstance(d[sec], Mapping):
            raise ExperimentError(f"[{sec}] must be a table")
    if "name" not in d["experiment"]:
        raise ExperimentError("[experiment] needs a name")
    if "kind" not in d["evaluator"]:
        raise ExperimentError("[evaluator] needs a kind")
    return canonical(d)


def experiment_hash(d: Mapping[str, Any]) -> str:
    """Content hash of an experiment dict (hex sha256 of canonical msgpack, 128 bits)."""
    packed = msgpack.packb(canonical(d), use_bin_type=True)
    return hashlib.sha256(packed).hexdigest()[:32]


def _merge(into: dict, values: Mapping[str, Any]) -> None:
    """Deep update: tables merge key by key, any other value replaces."""
    for k, v in values.items():
        if isinstance(v, Mapping) and isinstance(into.get(k), dict):
            _merge(into[k], v)
        else:
            into[k] = dict(v) if isinstance(v, Mapping) else v


def with_overrides(experiment: Mapping[str, Any],
                   overrides: Mapping[str, Mapping[str, Any]]) -> dict:
    """A validated copy of ``experiment`` (a parsed one, e.g. a run log's) with
    ``{section: {key: value}}`` overrides merged in as :func:`parse_experiment` merges
    them; ``experiment`` itself is left as it was."""
    d = copy.deepcopy(dict(experiment))
    for sec, values in overrides.items():
        _merge(d.setdefault(sec, {}), values)
    return validate_experiment(d)


def parse_experiment(text: str, read: Callable[[str], str] | None = None,
                     overrides: Mapping[str, Mapping[str, Any]] | None = None,
                     origin: str = "<experiment>") -> dict:
    """Parse and validate experiment TOML text, applying ``{section: {key: value}}`` overrides
    (tables merge key by key: ``{"evaluator": {"body": {"foot_travel": 0.05}}}`` keeps the
    file's other body keys).

    Keys of ``[setup]`` ending in ``_file`` name files (read with ``read``, which the caller
    provides, so this module does no I/O); each is replaced by the file's text under the key
    without the suffix, so the resulting dict is self-contained (a worker never needs the
    experimenter's file system). ``[evolution].initial_genomes_file`` is a list of genome
    files, inlined the same way as ``initial_genomes`` (a list of genome texts).
    """
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ExperimentError(f"{origin}: invalid TOML: {exc}") from exc
    for sec, values in (overrides or {}).items():
        _merge(d.setdefault(sec, {}), values)
    setup = d.get("setup", {})
    for key in [k for k in setup if k.endswith("_file")]:
        if read is None:
            raise ExperimentError(f"{origin}: [setup].{key} names a file but no reader was given")
        setup[key[: -len("_file")]] = read(setup.pop(key))
    evo = d.get("evolution", {})
    if "initial_genomes_file" in evo:
        files = evo.pop("initial_genomes_file")
        if isinstance(files, str) or not isinstance(files, list):
            raise ExperimentError(f"{origin}: [evolution].initial_genomes_file must be a "
                                  f"list of paths, got {files!r}")
        if files and read is None:
            raise ExperimentError(f"{origin}: [evolution].initial_genomes_file names files "
                                  "but no reader was given")
        evo["initial_genomes"] = list(evo.get("initial_genomes", [])) + [read(str(f))
                                                                         for f in files]
    return validate_experiment(d)


# -- building the objects an experiment describes ------------------------------------------
@dataclass(frozen=True, eq=False)
class ExperimentSpec:
    """An experiment dict turned into the core's objects.

    Attributes:
        name: ``[experiment].name``.
        setup: the developmental setup.
        template: its genome template (fixed subprograms, frozen modules filled).
        genome_spec: what the EA varies (evolved subprograms and their grammars).
        ea: the EA's configuration.
        dev: development guard rails and pruning.
        budget: offspring events (``[evolution].budget``).
        seed: run seed (``[evolution].seed``).
        evaluator: the ``[evaluator]`` table, for the worker side.
        hash: the experiment's content hash.
    """

    name: str
    setup: Setup
    template: GenomeTemplate
    genome_spec: GenomeSpec
    ea: EAConfig
    dev: DevConfig
    budget: int
    seed: int
    evaluator: Mapping[str, Any]
    hash: str

    def develop(self, genome: Genome) -> Development:
        """Develop ``genome`` on this experiment's setup."""
        return develop(genome, self.setup, self.dev)


_RUN_KEYS = ("budget", "seed")
FROZEN_GRAMMARS = {"locomotion": GRAM1, "goal_seeking": GRAM2}
"""The grammar each frozen module was evolved under (checked when an experiment is built)."""


def frozen_hashes(d: Mapping[str, Any]) -> dict[str, str]:
    """sha256 of each frozen module's tree text, by ``[setup]`` key (for the run log)."""
    spec = build_experiment(d)
    return {role: hashlib.sha256(spec.template.fixed[i].to_text().encode()).hexdigest()
            for i in spec.template.frozen for role in [spec.template.role(i)]}


def _frozen_tree(text: str, key: str, index: int) -> Tree:
    """A frozen module given as tree text, or as genome text (``k: TREE`` lines)."""
    if ":" in text.split("(")[0]:
        try:
            return parse_genome(text).subprograms[index]
        except (IndexError, TreeError) as exc:
            raise ExperimentError(f"[setup].{key}: no subprogram {index}: {exc}") from exc
    try:
        return parse_tree(text)
    except TreeError as exc:
        raise ExperimentError(f"[setup].{key}: {exc}") from exc


def _with_initial(spec: GenomeSpec, texts: Any) -> GenomeSpec:
    """``spec`` with ``[evolution].initial_genomes`` (genome texts) parsed and checked."""
    if isinstance(texts, str) or not isinstance(texts, (list, tuple)):
        raise ExperimentError(f"[evolution].initial_genomes must be a list of genome texts, "
                              f"got {type(texts).__name__}")
    grammars = dict(spec.evolved)
    genomes = []
    for i, text in enumerate(texts):
        try:
            genomes.append(parse_genome(str(text), grammars))
        except TreeError as exc:
            raise ExperimentError(f"[evolution].initial_genomes[{i}]: {exc}") from exc
    try:
        return dataclasses.replace(spec, initial=tuple(genomes))
    except TreeError as exc:
        raise ExperimentError(f"[evolution].initial_genomes: {exc}") from exc


def build_experiment(d: Mapping[str, Any]) -> ExperimentSpec:
    """Build the core objects of an experiment dict (see module docstring).

    ``[setup]``: ``builder`` names a function of :data:`sgoce_dist.core.setups.SETUPS`;
    ``grammar`` optionally replaces the evolved grammar (e.g. ``"FREE256"``, locomotion
    only); other keys are the builder's frozen modules (``locomotion``, ``goal_seeking``:
    tree text, or genome text with ``<key>_index`` naming the subprogram to take).
    """
    d = validate_experiment(d)
    setup_d = dict(d["setup"])
    builder_name = setup_d.pop("builder", None)
    if builder_name not in SETUPS:
        raise ExperimentError(f"[setup].builder = {builder_name!r}; known: {sorted(SETUPS)}")
    kwargs: dict[str, Any] = {}
    if "grammar" in setup_d:
        try:
            kwargs["grammar"] = grammar_by_name(str(setup_d.pop("grammar")))
        except ValueError as exc:
            raise ExperimentError(f"[setup].grammar: {exc}") from exc
    # the avoidance module's shape (setups.py)
    for flag in ("mirrored", "separate", "into_goal", "recurrent"):
        if flag in setup_d:
            value = setup_d.pop(flag)
            if not isinstance(value, bool):
                raise ExperimentError(f"[setup].{flag} must be true or false, got {value!r}")
            kwargs[flag] = value
    if "reach" in setup_d:  # the avoidance module's longest GROW2
        value = setup_d.pop("reach")
        if isinstance(value, bool) or not isinstance(value, int | float) or not (
                0 < value <= MODULE_SPACING):
            raise ExperimentError(f"[setup].reach must be a number in (0, "
                                  f"{MODULE_SPACING:g}], got {value!r}")
        kwargs["reach"] = float(value)
    for key in [k for k in setup_d if not k.endswith("_index")]:
        index = int(setup_d.pop(f"{key}_index", 6))
        kwargs[key] = _frozen_tree(str(setup_d.pop(key)), key, index)
        grammar = FROZEN_GRAMMARS.get(key)
        if grammar is not None:
            try:
                grammar.annotate(kwargs[key])
            except GrammarError as exc:
                raise ExperimentError(f"[setup].{key}: the frozen module is not a "
                                      f"{grammar.name} program: {exc}") from exc
    if setup_d:
        raise ExperimentError(f"[setup]: unused key(s) {sorted(setup_d)}")
    try:
        setup, template = SETUPS[builder_name](**kwargs)
    except TypeError as exc:
        raise ExperimentError(f"[setup]: builder {builder_name!r}: {exc}") from exc
    missing = [i for i in template.frozen if template.fixed[i] is None]
    if missing:
        raise ExperimentError(f"[setup]: frozen subprogram(s) {missing} not given "
                              f"({', '.join(template.role(i) for i in missing)})")
    evo = dict(d.get("evolution", {}))
    run = {k: evo.pop(k) for k in _RUN_KEYS if k in evo}
    genome_spec = _with_initial(template.genome_spec(), evo.pop("initial_genomes", []))
    unknown = sorted(set(evo) - set(EAConfig.__dataclass_fields__))
    if unknown:
        known = sorted({*EAConfig.__dataclass_fields__, *_RUN_KEYS, "initial_genomes"})
        raise ExperimentError(f"[evolution]: unknown key(s) {unknown}; known: {known}")
    try:
        ea = EAConfig.from_dict(evo)
        dev = DevConfig(**d.get("development", {}))
    except (TypeError, ValueError) as exc:
        raise ExperimentError(f"[evolution]/[development]: {exc}") from exc
    budget, seed = run.get("budget", 1000), run.get("seed", 0)
    if not (isinstance(budget, int) and budget >= 0 and isinstance(seed, int) and seed >= 0):
        raise ExperimentError(f"[evolution]: budget and seed must be integers >= 0, got "
                              f"budget={budget!r}, seed={seed!r}")
    return ExperimentSpec(
        name=str(d["experiment"]["name"]), setup=setup, template=template,
        genome_spec=genome_spec, ea=ea, dev=dev,
        budget=budget, seed=seed, evaluator=d["evaluator"], hash=experiment_hash(d))


def evolver_from_experiment(experiment: Mapping[str, Any], *, seed: int, budget: int,
                            mode: str = "ordered", window: int = 0) -> Evolver:
    """The :class:`Evolver` of an experiment dict (the coordinator's factory).

    ``mode`` is ``"ordered"`` or ``"unordered"``; ``window`` > 0 overrides
    ``[evolution].window``.
    """
    if mode not in ("ordered", "unordered"):
        raise ExperimentError(f"mode must be 'ordered' or 'unordered', got {mode!r}")
    spec = build_experiment(experiment)
    changes: dict[str, Any] = {"ordered": mode == "ordered"}
    if window:
        changes["window"] = int(window)
    ea = EAConfig.from_dict({**spec.ea.to_dict(), **changes})
    return Evolver(ea, spec.genome_spec, seed, budget)
