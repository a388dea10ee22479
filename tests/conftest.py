"""Suite-wide set-up: compile the planner's numba kernels once, before any test.

On a fresh clone the kernels are not in numba's on-disk cache yet; compiling them
takes seconds of CPU. Done here once, every later process (planner workers, CLI
subprocesses) loads them from the cache instead of compiling inside a test's
planning time budget.
"""

import pytest


@pytest.fixture(scope="session", autouse=True)
def _compiled_planner_kernels():
    from interpreter.preplan import _build_planner
    from planner.cell import load_cell

    _build_planner(load_cell("ur5_bin"), 0)
