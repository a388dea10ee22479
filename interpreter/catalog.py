"""The node catalog's models: what :meth:`interpreter.registry.Registry.catalog` returns.

The catalog is the contract served at ``GET /api/catalog`` (the editor's palette,
parameter forms and help come from it); these models describe it for the OpenAPI
document and the editor's generated types. The catalog is built once per process and
served as cached bytes, so it is not validated per request: the test suite validates the
real catalog against :class:`Catalog` (every key present, no key undeclared).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, WithJsonSchema

JsonSchema = Annotated[dict[str, Any], WithJsonSchema(
    {"type": "object", "additionalProperties": True, "x-ts-type": "JsonSchema"})]
"""A JSON schema (a pydantic model's ``model_json_schema()``); the editor types it as
``JsonSchema`` (``x-ts-type``)."""


class _Exact(BaseModel):
    model_config = ConfigDict(extra="forbid")


class CatalogPort(_Exact):
    """An out-port of a node type."""

    name: str = Field(..., description="Port name, as edges name it.")
    exception: bool = Field(..., description="An exception port: it may stay unwired.")


class NodeTypeInfo(_Exact):
    """One node type of the catalog."""

    type: str = Field(..., description="Type name used in program files.")
    family: str = Field(..., description="Family: control, variables, services, motion…")
    title: str = Field(..., description="Title shown in the palette.")
    doc: str = Field(..., description="What the node does, for people.")
    ports: list[CatalogPort] = Field(..., description="Static out-ports, in order.")
    dynamic_ports: Literal["routine_exits", "options"] | None = Field(..., description=(
        "Out-ports taken from the parameters: `routine_exits` (the invoked routine's exits), "
        "`options` (a PlannerSelect's options); None: only the static ones."))
    params_schema: JsonSchema = Field(..., description="JSON schema of the parameters.")
    allowed_in: Literal["any", "plan", "routine", "entry"] = Field(..., description=(
        "Where the node may be: `any`, `plan` (plan-routines only), `routine` (ordinary "
        "routines only), `entry` (the entry of a routine)."))
    sugar: bool = Field(..., description="Replaced by primitives when compiled.")
    motion: bool = Field(..., description="A motion node (planned inside plan-routines).")


class FunctorInfo(_Exact):
    """One registered functor (called by FunctorVariableMutation or FunctorBranch)."""

    name: str = Field(..., description="Functor name, as nodes name it.")
    kind: Literal["mutation", "predicate"] = Field(..., description=(
        "`mutation` (returns new variable values) or `predicate` (returns true or false)."))
    doc: str = Field(..., description="What the functor does, for people.")
    args_schema: JsonSchema = Field(..., description="JSON schema of its arguments.")


class Catalog(_Exact):
    """The node catalog: families, node types and functors."""

    version: int = Field(..., description="Version of the catalog's format.")
    families: list[str] = Field(..., description="Family names in palette order.")
    node_types: list[NodeTypeInfo] = Field(..., description="Every node type.")
    functors: list[FunctorInfo] = Field(..., description="Every functor.")
