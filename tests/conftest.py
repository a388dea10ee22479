"""Suite-wide set-up: compile the planner's numba kernels once, before any test.

On a fresh clone the kernels are not in numba's on-disk cache yet; compiling them
takes seconds of CPU. Done here once, every later process (planner workers, CLI
subprocesses) loads them from the cache instead of compiling inside a test's
planning time budget.
"""

import pytest

#: Seconds a simulated robot gets to confirm a trajectory beyond its scaled duration, in tests.
TEST_OVERRUN_SLACK_S = 5.0

#: Seconds the simulated services wait for a silent peer that has calls running, in tests.
TEST_HEARTBEAT_TIMEOUT_S = 5.0


@pytest.fixture(scope="session", autouse=True)
def _own_workspace(tmp_path_factory):
    """Point the default workspace at an empty folder: cells and scenes are looked up in the
    workspace too, and the tests must not see the cells of whoever runs them."""
    import os

    old = os.environ.get("KILOBOT_WORKSPACE")
    os.environ["KILOBOT_WORKSPACE"] = str(tmp_path_factory.mktemp("default_workspace"))
    yield
    if old is None:
        os.environ.pop("KILOBOT_WORKSPACE", None)
    else:
        os.environ["KILOBOT_WORKSPACE"] = old


@pytest.fixture(scope="session", autouse=True)
def _compiled_planner_kernels(_own_workspace):
    from interpreter.preplan import _build_planner
    from planner.cell import load_cell

    _build_planner(load_cell("ur5_bin"), 0)


# One robot per shipped robot model, loaded once for the session (tests/robot_helpers.py):
# for the tests that only read it. A test that changes a robot loads its own.


@pytest.fixture(scope="session")
def shipped_robot():
    """``shipped_robot(cell_name)``: the robot of a shipped cell, loaded once a session."""
    from tests.robot_helpers import shipped_robot

    return shipped_robot


@pytest.fixture(scope="session")
def ur5(shipped_robot):
    """The UR5 of the shipped cell ``ur5_bin`` (suction tool)."""
    return shipped_robot("ur5_bin")


@pytest.fixture(scope="session")
def ur10(shipped_robot):
    """The UR10 of the shipped cell ``ur10_palletizing``."""
    return shipped_robot("ur10_palletizing")


@pytest.fixture(scope="session")
def panda(shipped_robot):
    """The Panda of the shipped cell ``panda_table``."""
    return shipped_robot("panda_table")


@pytest.fixture(autouse=True)
def _overrun_slack(monkeypatch):
    """Give the simulated robot a few seconds (not the shipped 0.5 s) to confirm a trajectory.

    A trajectory must be confirmed within duration × time_scale × 1.2 + the slack. The
    simulated robot shares this 2-core machine with the planner worker and the test itself,
    and its event loop can be late by more than 0.5 s; a fast time scale then reads as an
    overrun. Set for this process and for the processes tests start. The rule itself, with
    the shipped slack, is tested in ``tests/reliability/test_rel_faults.py``.
    """
    monkeypatch.setattr("interpreter.interpreter.OVERRUN_SLACK_S", TEST_OVERRUN_SLACK_S)
    monkeypatch.setenv("KILOBOT_OVERRUN_SLACK_S", str(TEST_OVERRUN_SLACK_S))
    # the same for the services' heartbeat: a test process's event loop on a busy machine can
    # be late by more than 0.3 s; the rule itself is tested in tests/reliability/test_rel_safety.py
    monkeypatch.setattr("app.sim.server.HEARTBEAT_TIMEOUT_S", TEST_HEARTBEAT_TIMEOUT_S)
    monkeypatch.setenv("KILOBOT_HEARTBEAT_TIMEOUT_S", str(TEST_HEARTBEAT_TIMEOUT_S))


@pytest.fixture
def client(tmp_path):
    """The HTTP API of a fresh app (no 3D view, no samples), started."""
    from tests.apiclient import make_client

    with make_client(tmp_path) as c:
        yield c
