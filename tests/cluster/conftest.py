"""Fixtures of the cluster tests (the coordinator tests' process tracker)."""

from ..coordinator.conftest import procs  # noqa: F401
