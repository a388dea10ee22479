"""Place patterns as a node parameter (docs/language.md §4, *Placing on a pattern*).

:class:`PlacePattern` is the ``pattern`` parameter of ``MoveToObjectPose``: a grid of
slots (a tray, a rack, a grid on a table) relative to a frame of the cell. The slots
taken are kept by the runtime in the variable ``{name}_state``
(:func:`pattern_var`), which the plan of each placement reads and changes like a
pallet's ``{pallet}_state``; :mod:`planner.pattern` makes the slots and the state.
"""

from __future__ import annotations

from typing import Any

from pydantic import Field, model_validator

from interpreter.nodekit import Params
from planner.geometry import FramedPose
from planner.pattern import MAX_SLOTS


def pattern_var(name: str) -> str:
    """Name of the variable holding the slots taken of place pattern ``name``."""
    return f"{name}_state"


class PlacePattern(Params):
    """A grid of slots a part is placed into, the next free one each time."""

    name: str = Field("tray", min_length=1, max_length=64, pattern=r"^[A-Za-z][A-Za-z0-9_]*$",
                      description=(
        "Name of the pattern (letters, digits and `_`). The runtime keeps the slots taken "
        "in the variable `{name}_state`; nodes naming the same pattern fill the same "
        "slots."))
    origin: FramedPose = Field(..., description=(
        "Where a part rests in the first slot (row 1, column 1, layer 1): the centre of the "
        "part's bottom face goes there, its z axis along this pose's z (the part's centre is "
        "half its height above it, whatever its type). In the world or in the frame of a "
        "cell object named by its `frame` (e.g. `tray`, whose frame is the centre of the "
        "tray's box: its top is half the box's height above). The columns run along this "
        "pose's x axis, the rows along its y axis, the layers up its z axis."))
    rows: int = Field(1, ge=1, le=100, description="Number of rows (along the origin's y axis).")
    columns: int = Field(1, ge=1, le=100, description=(
        "Number of columns (along the origin's x axis). Slots are filled row by row: "
        "row 1 column 1, row 1 column 2, …"))
    layers: int = Field(1, ge=1, le=100, description=(
        "Number of layers (up the origin's z axis); a layer is filled before the next."))
    pitch_x: float = Field(0.0, ge=0.0, le=10.0, description=(
        "Distance between the centres of neighbouring columns, metres (above 0 with more "
        "than one column)."))
    pitch_y: float = Field(0.0, ge=0.0, le=10.0, description=(
        "Distance between the centres of neighbouring rows, metres (above 0 with more than "
        "one row)."))
    pitch_z: float = Field(0.0, ge=0.0, le=10.0, description=(
        "Height of a layer, metres (above 0 with more than one layer)."))

    @model_validator(mode="after")
    def _pitches(self) -> PlacePattern:
        for axis, n, what in (("x", self.columns, "columns"), ("y", self.rows, "rows"),
                              ("z", self.layers, "layers")):
            if n > 1 and getattr(self, f"pitch_{axis}") <= 0:
                raise ValueError(f"pitch_{axis} must be above 0 with {n} {what}")
        if self.rows * self.columns * self.layers > MAX_SLOTS:
            raise ValueError(f"at most {MAX_SLOTS} slots (rows × columns × layers)")
        return self

    def to_spec(self, origin_world: Any) -> dict[str, Any]:
        """The planner's form (:func:`planner.pattern.grid`), with the origin in the world."""
        return {"name": self.name, "rows": self.rows, "columns": self.columns,
                "layers": self.layers, "pitch": [self.pitch_x, self.pitch_y, self.pitch_z],
                "origin": origin_world}
