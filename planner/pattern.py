"""Place patterns: a grid of slots (a tray, a rack, a grid on a table) filled one part at a time.

A pattern is ``rows`` × ``columns`` (× ``layers``) slots. Slot 1 is at ``origin``,
the world pose of the surface a part rests on there (the part goes with the centre of
its bottom face on it, its z axis along the origin's); columns run along the origin's x axis
``pitch_x`` apart, rows along its y axis ``pitch_y`` apart, layers up its z axis
``pitch_z`` apart. Slots are numbered row by row, layer by layer:
slot ``k`` (1-based) is ``column = (k-1) % columns + 1``,
``row = (k-1) // columns % rows + 1``, ``layer = (k-1) // (rows·columns) + 1``.

Which slots are taken is plan state, like a pallet's ``{pallet}_state``
(:mod:`planner.pallet`): the dict a ``MoveToObjectPose`` onto the pattern reads
from :attr:`planner.solve.PlanState.patterns` and changes in its ``state_after``,
so an execution and the pre-planner's walk ahead take the same slots::

    {"pattern": "tray", "rows": 2, "columns": 3, "layers": 1, "slots": 6, "free": 4,
     "taken": [{"slot": 1, "row": 1, "column": 1, "layer": 1,
                "objects": ["part_b_3"], "pose": {"position", "orientation"}}, ...]}

``pose`` is the world pose of that slot (where the part rests). A slot is taken when a
part is moved into it; the free slots are offered in order, the first one the planner
can reach is used.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from planner.actions import ActionError, as_matrix
from planner.geometry import Pose, translation

#: Most slots of one pattern.
MAX_SLOTS = 10_000

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class Grid:
    """A place pattern in the world: its name, size, pitches and first slot's pose (where a
    part rests)."""

    name: str
    rows: int
    columns: int
    layers: int
    pitch: tuple[float, float, float]
    T_world_origin: np.ndarray

    @property
    def slots(self) -> int:
        """Number of slots."""
        return self.rows * self.columns * self.layers

    def where(self, k: int) -> tuple[int, int, int]:
        """``(row, column, layer)`` of slot ``k`` (all 1-based)."""
        i = k - 1
        per_layer = self.rows * self.columns
        return (i % per_layer) // self.columns + 1, i % self.columns + 1, i // per_layer + 1

    def slot_pose(self, k: int) -> np.ndarray:
        """World pose (4x4) of slot ``k`` (1-based): where a part's bottom face rests."""
        row, col, layer = self.where(k)
        px, py, pz = self.pitch
        return self.T_world_origin @ translation((col - 1) * px, (row - 1) * py, (layer - 1) * pz)


def grid(spec: dict, where: str) -> Grid:
    """The :class:`Grid` of a pattern given as a dict: ``name``, ``rows``, ``columns``,
    ``layers``, ``pitch`` ([x, y, z], metres) and ``origin`` (world pose).

    Raises :class:`planner.actions.ActionError` naming ``where`` and the field.
    """
    if not isinstance(spec, dict):
        raise ActionError(f"{where}: expected a pattern (a dict), got {type(spec).__name__}")
    name = spec.get("name")
    if not (isinstance(name, str) and _NAME.match(name)):
        raise ActionError(f"{where}.name: expected a name of letters, digits and _ starting "
                          f"with a letter, got {name!r}")
    sizes = []
    for key in ("rows", "columns", "layers"):
        v = spec.get(key, 1)
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ActionError(f"{where}.{key}: expected a whole number >= 1, got {v!r}")
        sizes.append(v)
    rows, columns, layers = sizes
    if rows * columns * layers > MAX_SLOTS:
        raise ActionError(f"{where}: {rows} × {columns} × {layers} slots; at most {MAX_SLOTS}")
    pitch = spec.get("pitch", (0.0, 0.0, 0.0))
    try:
        px, py, pz = (float(v) for v in pitch)
    except (TypeError, ValueError):
        raise ActionError(f"{where}.pitch: expected 3 distances in metres, got {pitch!r}") from None
    for axis, v, n, what in (("x", px, columns, "columns"), ("y", py, rows, "rows"),
                             ("z", pz, layers, "layers")):
        if not math.isfinite(v) or v < 0:
            raise ActionError(f"{where}.pitch_{axis}: expected a distance >= 0 metres, got {v!r}")
        if n > 1 and v <= 0:
            raise ActionError(f"{where}.pitch_{axis}: {n} {what} need a distance above 0 "
                              "between them")
    T = as_matrix(spec.get("origin"), f"{where}.origin")
    return Grid(name, rows, columns, layers, (px, py, pz), T)


def new_state(g: Grid) -> dict:
    """The state of an empty pattern."""
    return {"pattern": g.name, "rows": g.rows, "columns": g.columns, "layers": g.layers,
            "slots": g.slots, "free": g.slots, "taken": []}


def check_state(state: dict, g: Grid, where: str) -> None:
    """Raise :class:`planner.actions.ActionError` naming ``where`` when ``state`` is not the
    state of pattern ``g`` (malformed, or of a pattern of another size)."""
    if not isinstance(state, dict):
        raise ActionError(f"{where}: expected a pattern state (a dict), got "
                          f"{type(state).__name__}")
    taken = state.get("taken")
    if not isinstance(taken, list):
        raise ActionError(f"{where}.taken: expected a list of taken slots")
    size = tuple(state.get(k) for k in ("rows", "columns", "layers"))
    if size != (g.rows, g.columns, g.layers):
        raise ActionError(f"{where}: pattern {g.name!r} was started as {size[0]} × {size[1]} × "
                          f"{size[2]} slots; this node gives it {g.rows} × {g.columns} × "
                          f"{g.layers} (give every node of one pattern the same size)")
    for i, t in enumerate(taken):
        k = t.get("slot") if isinstance(t, dict) else None
        if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= g.slots:
            raise ActionError(f"{where}.taken.{i}.slot: expected a slot 1..{g.slots}, got {k!r}")


def free_slots(state: dict, g: Grid) -> list[int]:
    """The free slots of ``state`` (1-based), in order."""
    used = {t["slot"] for t in state["taken"]}
    return [k for k in range(1, g.slots + 1) if k not in used]


def take(state: dict, g: Grid, k: int, objects: list[str]) -> dict:
    """A new state with slot ``k`` taken by ``objects`` (``state`` is not changed)."""
    row, col, layer = g.where(k)
    entry = {"slot": k, "row": row, "column": col, "layer": layer, "objects": list(objects),
             "pose": Pose.from_matrix(g.slot_pose(k)).model_dump(mode="json")}
    taken = [*state["taken"], entry]
    return {**state, "taken": taken, "free": g.slots - len(taken)}
