"""Loading experiment files from disk (the I/O half of :mod:`sgoce_dist.core.experiment`)."""

from __future__ import annotations

import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .core.experiment import (
    ExperimentError,
    build_experiment,
    parse_experiment,
    validate_experiment,
)


def load_experiment(path: str | Path,
                    overrides: Mapping[str, Mapping[str, Any]] | None = None) -> dict:
    """Read an experiment TOML file into a validated, self-contained dict.

    Files referenced from ``[setup]`` (``*_file`` keys) and
    ``[evolution].initial_genomes_file`` are resolved against the
    experiment file's directory and inlined.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ExperimentError(f"experiment file not found: {path}") from None

    def read(rel: str) -> str:
        ref = (path.parent / rel).resolve()
        try:
            return ref.read_text()
        except FileNotFoundError:
            raise ExperimentError(f"{path}: names a missing file {ref}") from None

    return parse_experiment(text, read, overrides, origin=str(path))


def parse_sets(items: Sequence[str]) -> dict[str, dict[str, Any]]:
    """``--set SECTION.KEY[.SUBKEY]=VALUE`` items as experiment overrides; VALUE is read as
    a TOML value (``0.5``, ``true``, ``"x"``, ``[1, 2]``), else taken as a bare string.

    Raises ExperimentError naming a malformed item.
    """
    out: dict[str, dict[str, Any]] = {}
    for item in items:
        path, sep, raw = item.partition("=")
        keys = path.strip().split(".")
        if not sep or len(keys) < 2 or not all(k.strip() for k in keys):
            raise ExperimentError(f"--set {item!r}: expected SECTION.KEY=VALUE "
                                  "(e.g. evaluator.profile=reference)")
        try:
            value = tomllib.loads(f"v = {raw.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw.strip()
        node = out.setdefault(keys[0].strip(), {})
        for k in keys[1:-1]:
            node = node.setdefault(k.strip(), {})
            if not isinstance(node, dict):
                raise ExperimentError(f"--set {item!r}: {k} is set as a value and a table")
        node[keys[-1].strip()] = value
    return out


def add_initial_genomes(experiment: Mapping[str, Any], paths: Sequence[str | Path] = (),
                        texts: Sequence[str] = ()) -> dict:
    """``experiment`` with the genome files ``paths`` and then the genome ``texts``
    appended to ``[evolution].initial_genomes`` (inlined, checked against the
    experiment's genome spec: a genome of another setup is refused with the subprogram
    that differs)."""
    read = []
    for p in map(Path, paths):
        try:
            read.append(p.read_text())
        except FileNotFoundError:
            raise ExperimentError(f"initial genome file not found: {p}") from None
    d = {sec: dict(v) for sec, v in experiment.items()}
    evo = d.setdefault("evolution", {})
    evo["initial_genomes"] = list(evo.get("initial_genomes", [])) + read + list(texts)
    d = validate_experiment(d)
    build_experiment(d)  # parse and check the genomes now, with a clear error
    return d
