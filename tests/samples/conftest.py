"""Shared fixtures of the sample tests: one planner worker for all runs."""

import pytest

from interpreter.preplan import PlannerPool


@pytest.fixture(scope="session")
def pool():
    """A planner worker process shared by every sample run (built once per cell)."""
    p = PlannerPool()
    yield p
    p.close()


@pytest.fixture(autouse=True)
def _overrun_slack(monkeypatch):
    """Give the simulated robot a few seconds (not 0.5 s) to confirm a trajectory.

    At ``time_scale`` 0 a trajectory must be confirmed within the overrun slack alone;
    on a machine shared with other test runs the event loop can be late by more than
    0.5 s. The overrun rule itself is tested in ``tests/reliability``.
    """
    monkeypatch.setattr("interpreter.interpreter.OVERRUN_SLACK_S", 5.0)
