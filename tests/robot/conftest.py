from tests.coordinator.conftest import procs  # noqa: F401 (the same process fixture)
