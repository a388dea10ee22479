"""The program file (docs/language.md §1): pydantic models of the frontend graph, load and save.

Loading keeps editor-only fields (``position``, ``label``, ``comment``,
``collapsed`` of nodes, ``notes`` and ``groups`` of routines) and unknown keys — at the top level and on routines, nodes and
edges — so a file saved by a newer editor survives a round trip. Behaviour
never depends on them. Checking beyond the shape of the file is the
compiler's job (:func:`interpreter.compiler.compile_program`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Final, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

FORMAT: Final = "kilobot.program/1"

DEFAULT_PLAN_BUDGET_S = 10.0
"""Time the planner may take for one invocation of a plan-routine that sets no
``plan_budget_s``, seconds (a safety stop: the search is bounded by candidate limits)."""

MAX_PLAN_BUDGET_S = 3600.0
"""Largest ``plan_budget_s`` a plan-routine may set, seconds."""


class ProgramError(ValueError):
    """A program file that cannot be read (not JSON, or not shaped like a program)."""


class _Open(BaseModel):
    model_config = ConfigDict(extra="allow", populate_by_name=True)


class Node(_Open):
    """One node of a routine."""

    id: str = Field(..., min_length=1, description="Unique id of the node within its routine.")
    type: str = Field(..., min_length=1, description="Node type, a name from the catalog.")
    params: dict[str, Any] = Field(
        default_factory=dict,
        description="Parameters, checked against the node type's schema; omitted ones default.",
    )
    position: tuple[float, float] | None = Field(
        None, description="Editor only: position of the node on the canvas."
    )
    label: str | None = Field(None, description="Editor only: text shown instead of the type.")
    comment: str | None = Field(None, description="Editor only: a note attached to the node.")
    collapsed: bool | None = Field(None, description="Editor only: drawn folded.")


class Edge(_Open):
    """An edge from a named out-port of one node to the in-port of another."""

    from_: str = Field(..., alias="from", description="Id of the node the edge leaves.")
    port: str = Field(..., description="Out-port of that node.")
    to: str = Field(..., description="Id of the node the edge enters.")
    exception: bool = Field(
        False, description="Marks this branch as an exception: ignored while planning."
    )


class Note(_Open):
    """Editor only: a note on a routine's canvas."""

    id: str = Field(..., min_length=1, description="Unique id of the note within its routine.")
    text: str = Field("", description="The note's text.")
    position: tuple[float, float] = Field((0.0, 0.0), description="Top-left corner on the canvas.")
    size: tuple[float, float] | None = Field(None, description="Width and height on the canvas.")


class Group(_Open):
    """Editor only: a labelled frame around some nodes of a routine."""

    id: str = Field(..., min_length=1, description="Unique id of the group within its routine.")
    label: str = Field("", description="The group's title.")
    nodes: list[str] = Field(default_factory=list, description="Ids of the nodes it frames.")


class Routine(_Open):
    """A routine: one entry, nodes and edges. ``kind: plan`` makes it a plan-routine."""

    name: str = Field(..., min_length=1, description="Routine name; `main` is where runs start.")
    kind: Literal["routine", "plan"] = Field(
        "routine", description="`routine`, or `plan` for a plan-routine planned as a whole."
    )
    plan_budget_s: float | None = Field(
        None, gt=0, le=MAX_PLAN_BUDGET_S, description=(
            "Plan-routines only: the time the planner may take for one invocation, seconds "
            f"(default {DEFAULT_PLAN_BUDGET_S:g} s). A plan not found within it fails: the "
            "invoking node leaves through PlanFailure with a reason naming the budget."))
    nodes: list[Node] = Field(default_factory=list, description="The nodes of the routine.")
    edges: list[Edge] = Field(default_factory=list, description="The edges between its nodes.")
    notes: list[Note] | None = Field(
        None, description="Editor only: notes on the canvas; they never change behaviour.")
    groups: list[Group] | None = Field(
        None, description="Editor only: labelled frames around nodes; they never change behaviour.")


class Program(_Open):
    """A program file: format version, cell, user variables and routines."""

    format: Literal["kilobot.program/1"] = Field(
        FORMAT, description="File format and version."
    )
    name: str = Field("untitled", description="Program name.")
    cell: str = Field(..., description=(
        "Name of a cell (a file of the shipped samples/cells/, the workspace's cells/ or a "
        "KILOBOT_SAMPLES folder's cells/), or a path to a cell file."))
    variables: dict[str, Any] = Field(
        default_factory=dict, description="User variables and their initial values."
    )
    routines: list[Routine] = Field(..., description="The routines; one is called `main`.")

    def routine(self, name: str) -> Routine | None:
        """The routine called ``name``, or None."""
        for r in self.routines:
            if r.name == name:
                return r
        return None


def parse_program(data: Any) -> Program:
    """Validate a JSON value as a program; raises :class:`pydantic.ValidationError`."""
    return Program.model_validate(data)


def read_program_json(path: str | Path) -> Any:
    """The JSON value of a program file; :class:`ProgramError` when unreadable or not JSON."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ProgramError(f"{p}: cannot read: {e}") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise ProgramError(f"{p}: not JSON: {e.msg} at line {e.lineno}, column {e.colno}") from None


def load_program(path: str | Path) -> Program:
    """Load and validate a program file; :class:`ProgramError` names the file and the problem."""
    data = read_program_json(path)
    try:
        return parse_program(data)
    except ValidationError as e:
        raise ProgramError(f"{path}: not a program: {e}") from None


def program_to_json(program: Program) -> dict[str, Any]:
    """The JSON value of a program, editor-only fields and unknown keys included.

    The format version is always written, also when it was left to its default.
    """
    data = program.model_dump(mode="json", by_alias=True, exclude_unset=True)
    return {"format": program.format, **{k: v for k, v in data.items() if k != "format"}}


def save_program(program: Program, path: str | Path) -> None:
    """Write a program file (UTF-8, indented)."""
    text = json.dumps(program_to_json(program), indent=2, ensure_ascii=False) + "\n"
    Path(path).write_text(text, encoding="utf-8")
