"""The robots of the shipped cells, each loaded once per test process (not a test module).

A :class:`planner.robot.Robot` is immutable (every kinematics call makes its own
``pin.Data``), so the tests that only read a shipped cell's robot share one object: the
session fixtures of ``tests/conftest.py`` (``ur5``, ``ur10``, ``panda``, ``shipped_robot``)
hand it out, and module-level code (a ``parametrize`` list, a hypothesis strategy) that
needs it before any fixture runs calls :func:`shipped_robot` itself. A test that changes a
robot, or tests loading itself, calls :func:`planner.robot.load_robot`.

Cells are loaded by their shipped file, never by name: at collection time the suite's own
empty workspace is not set yet, and a cell of the same name in the workspace of whoever
runs the tests must not be picked instead.
"""

from __future__ import annotations

import functools

from planner.cell import Cell, load_cell, samples_dir
from planner.robot import Robot, load_robot


def shipped_cell(name: str) -> Cell:
    """The shipped cell ``samples/cells/<name>.yaml`` (a new object each call)."""
    return load_cell(samples_dir() / "cells" / f"{name}.yaml")


@functools.cache
def shipped_robot(name: str) -> Robot:
    """The robot of shipped cell ``name``, loaded on first use; the same object after."""
    return load_robot(shipped_cell(name))
