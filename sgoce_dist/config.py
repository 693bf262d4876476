"""Loading experiment files from disk (the I/O half of :mod:`sgoce_dist.core.experiment`)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .core.experiment import ExperimentError, parse_experiment


def load_experiment(path: str | Path,
                    overrides: Mapping[str, Mapping[str, Any]] | None = None) -> dict:
    """Read an experiment TOML file into a validated, self-contained dict.

    Files referenced from ``[setup]`` (``*_file`` keys) are resolved against the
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
            raise ExperimentError(f"{path}: [setup] names a missing file {ref}") from None

    return parse_experiment(text, read, overrides, origin=str(path))
