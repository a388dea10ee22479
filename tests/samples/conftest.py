"""Shared fixtures of the sample tests: one planner worker for all runs."""

import pytest

from interpreter.preplan import PlannerPool


@pytest.fixture(scope="session")
def pool():
    """A planner worker process shared by every sample run (built once per cell)."""
    p = PlannerPool()
    yield p
    p.close()

