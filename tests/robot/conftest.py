import pytest

from tests.coordinator.helpers import Procs


@pytest.fixture
def procs():
    p = Procs()
    try:
        yield p
    finally:
        p.cleanup()
