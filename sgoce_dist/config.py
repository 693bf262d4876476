"""Loading experiment files from disk (the I/O half of :mod:`sgoce_dist.core.experiment`)."""

from __future__ import annotations

from collections.abc import Mapping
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


def add_initial_genomes(experiment: Mapping[str, Any], paths: list[str | Path]) -> dict:
    """``experiment`` with the genome files ``paths`` appended to
    ``[evolution].initial_genomes`` (inlined, checked against the experiment's genome
    spec: a genome of another setup is refused with the subprogram that differs)."""
    texts = []
    for p in map(Path, paths):
        try:
            texts.append(p.read_text())
        except FileNotFoundError:
            raise ExperimentError(f"initial genome file not found: {p}") from None
    d = {sec: dict(v) for sec, v in experiment.items()}
    evo = d.setdefault("evolution", {})
    evo["initial_genomes"] = list(evo.get("initial_genomes", [])) + texts
    d = validate_experiment(d)
    build_experiment(d)  # parse and check the genomes now, with a clear error
    return d
