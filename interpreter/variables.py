"""The global variable map (docs/language.md §3): built-ins, user variables, read-only rules.

The map itself is a plain ``dict`` (speed matters: the interpreter reads and
writes it on every node). This module knows which names are built-in for a
cell, builds their initial values, and provides the
:data:`AVAILABLE_UPON_EXECUTION` marker the pre-planner stores for values only
a real execution can produce.
"""

from __future__ import annotations

import copy
from typing import Any

#: Built-in names every cell has (besides ``{srv_id}_perception`` and ``{pallet}_state``).
FIXED_BUILTINS = ("jps", "active_tool", "static_env", "picked_objects", "placed_objects")

#: Prefix of variables the compiler creates for sugar nodes (hidden from users and results).
HIDDEN_PREFIX = "__"


class AvailableUponExecution:
    """Marker value: known only once the real program gets here (paper §5.2).

    The pre-planner stores it in its shadow variable map for service responses;
    a node whose ``simulate`` reads it raises :class:`CannotSimulate`.
    """

    _instance: AvailableUponExecution | None = None

    def __new__(cls) -> AvailableUponExecution:
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "AvailableUponExecution"

    def __deepcopy__(self, memo: dict) -> AvailableUponExecution:
        return self

    def __reduce__(self):
        return (AvailableUponExecution, ())


#: The one marker instance.
AVAILABLE_UPON_EXECUTION = AvailableUponExecution()


class CannotSimulate(Exception):
    """Raised by ``simulate`` when the node reads a value only execution can produce."""

    def __init__(self, variable: str, message: str = ""):
        super().__init__(message or f"{variable!r} is available upon execution only")
        self.variable = variable


def check_simulable(variables: dict[str, Any], names) -> None:
    """Raise :class:`CannotSimulate` if any of ``names`` holds the marker (or holds it inside)."""
    for n in names:
        v = variables.get(n)
        if v is AVAILABLE_UPON_EXECUTION:
            raise CannotSimulate(n)


def perception_var(srv_id: str) -> str:
    """Name of the variable holding the last response of perception service ``srv_id``."""
    return f"{srv_id}_perception"


def pallet_var(pallet: str) -> str:
    """Name of the variable holding the palletization state of ``pallet``."""
    return f"{pallet}_state"


def builtin_names(cell: Any | None) -> frozenset[str]:
    """Every built-in variable name for ``cell`` (a :class:`planner.cell.Cell`, or None)."""
    names = set(FIXED_BUILTINS)
    if cell is None:
        names.add(perception_var("camera"))
        return frozenset(names)
    names.add(perception_var(cell.camera.id))
    names.update(pallet_var(p.name) for p in cell.pallets)
    return frozenset(names)


def static_env(cell: Any) -> dict[str, Any]:
    """Read-only summary of the cell: robot, tools, static geometry, camera, devices, and
    ``frames`` (name → world pose of each named frame, see :meth:`planner.cell.Cell.frames`)."""
    data = cell.model_dump(mode="json", exclude={"source", "description"})
    return {
        "cell": cell.name,
        "robot": data["robot"],
        "tools": data["tools"],
        "obstacles": [o.model_dump(mode="json") for o in cell.all_obstacles()],
        "bins": data["bins"],
        "pallets": data["pallets"],
        "conveyors": data["conveyors"],
        "camera": data["camera"],
        "devices": data["devices"],
        "frames": {n: p.model_dump(mode="json") for n, p in cell.frames().items()},
    }


def initial_variables(cell: Any | None, user: dict[str, Any], jps: list[float] | None = None
                      ) -> dict[str, Any]:
    """The variable map at the start of a run: built-ins first, then the user's initial values."""
    v: dict[str, Any] = {
        "jps": list(jps) if jps is not None else None,
        "active_tool": 0,
        "static_env": static_env(cell) if cell is not None else {},
        "picked_objects": [],
        "placed_objects": [],
    }
    if cell is not None:
        from planner.pallet import new_state

        v[perception_var(cell.camera.id)] = None
        for p in cell.pallets:
            # pattern, placed boxes, free slots (docs/language.md §3): an empty pallet
            v[pallet_var(p.name)] = new_state(p)
    else:
        v[perception_var("camera")] = None
    v.update(copy.deepcopy(user))
    return v


def user_view(variables: dict[str, Any], builtins: frozenset[str]) -> dict[str, Any]:
    """The user variables of a map (no built-ins, no hidden compiler variables)."""
    return {k: v for k, v in variables.items()
            if k not in builtins and not k.startswith(HIDDEN_PREFIX)}
