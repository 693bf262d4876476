"""Experiment configurations: TOML text -> validated dict -> content hash.

An experiment file has the sections ``[experiment]`` (name, description),
``[setup]`` (which developmental setup, frozen modules), ``[evolution]`` (the EA's
parameters, budget and seed), ``[development]`` (guard rails, pruning) and
``[evaluator]`` (what a worker computes: ``kind`` = ``sim`` | ``oscillation`` |
``null`` | ``sleep`` and its parameters). Workers receive experiments as dicts, by
content hash, so the dict — not the file — is the unit of identity: its hash is the
sha256 of its canonical msgpack encoding (keys sorted at every level).

Reading files is I/O and lives in :func:`sgoce_dist.config.load_experiment`.
"""

from __future__ import annotations

import hashlib
import tomllib
from collections.abc import Callable, Mapping
from typing import Any

import msgpack

SECTIONS = ("experiment", "setup", "evolution", "development", "evaluator")
REQUIRED = ("experiment", "setup", "evaluator")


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


def parse_experiment(text: str, read: Callable[[str], str] | None = None,
                     overrides: Mapping[str, Mapping[str, Any]] | None = None,
                     origin: str = "<experiment>") -> dict:
    """Parse and validate experiment TOML text, applying ``{section: {key: value}}`` overrides.

    Keys of ``[setup]`` ending in ``_file`` name files (read with ``read``, which the caller
    provides, so this module does no I/O); each is replaced by the file's text under the key
    without the suffix, so the resulting dict is self-contained (a worker never needs the
    experimenter's file system).
    """
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ExperimentError(f"{origin}: invalid TOML: {exc}") from exc
    for sec, values in (overrides or {}).items():
        d.setdefault(sec, {}).update(values)
    setup = d.get("setup", {})
    for key in [k for k in setup if k.endswith("_file")]:
        if read is None:
            raise ExperimentError(f"{origin}: [setup].{key} names a file but no reader was given")
        setup[key[: -len("_file")]] = read(setup.pop(key))
    return validate_experiment(d)
