"""The node registry: registration checks and the catalog contract."""

from typing import Any

import pytest
from pydantic import BaseModel

from interpreter.nodekit import Functor, NodeType, Port
from interpreter.registry import (
    RegistrationError,
    Registry,
    catalog,
    default_registry,
    node_reference,
)

SPEC_TYPES = {
    "RoutineEntry", "PlanRoutineEntry", "RoutineExit", "RoutineInvoke", "Branch", "If",
    "CounterBranch", "Repeat", "PlannerSelect", "Wait", "Stop", "SetVariable", "IncreaseCounter",
    "ResetCounter", "FunctorVariableMutation", "Log", "CallService", "Capture",
    "SetDigitalOutput", "CheckDigitalInput", "DetectObjectFalling",
}


def test_catalog_contract():
    c = catalog()
    assert c["version"] == 1
    assert c["families"][:3] == ["control", "variables", "services"]
    types = {t["type"]: t for t in c["node_types"]}
    assert SPEC_TYPES <= set(types)
    for t in c["node_types"]:
        assert set(t) >= {"type", "family", "title", "doc", "ports", "dynamic_ports",
                          "params_schema", "allowed_in", "sugar", "motion"}
        assert t["doc"] and t["params_schema"]["type"] == "object"
        assert t["allowed_in"] in ("any", "plan", "routine", "entry")
    cs = types["CallService"]
    assert cs["ports"] == [{"name": "ok", "exception": False}, {"name": "error", "exception": True},
                           {"name": "timeout", "exception": True}]
    assert set(cs["params_schema"]["properties"]) >= {"srv_id", "method", "request_var",
                                                      "response_save_var", "timeout_s"}
    assert types["RoutineInvoke"]["dynamic_ports"] == "routine_exits"
    assert types["PlannerSelect"]["dynamic_ports"] == "options"
    assert types["PlannerSelect"]["allowed_in"] == "plan"
    assert types["Repeat"]["sugar"] and not types["Branch"]["sugar"]
    assert [p["name"] for p in types["Capture"]["ports"]] == ["ok", "no_objects", "error",
                                                              "timeout"]
    assert types["RoutineExit"]["params_schema"]["properties"]["name"]["default"] == "done"


def test_every_parameter_has_a_description():
    for t in catalog()["node_types"]:
        for name, prop in t["params_schema"].get("properties", {}).items():
            assert prop.get("description"), f"{t['type']}.{name} has no description"


def test_registration_reports_all_problems_at_once():
    class P(BaseModel):
        pass

    class NoMethods(NodeType):
        """Doc."""

        type = "NoMethods"
        family = "x"

    class Clash(NodeType):
        """Doc."""

        type = "Clash"
        family = "x"
        ports = (Port("a"), Port("a", exception=True))

        def execute(self, ctx: Any) -> str:
            return "a"

        def simulate(self, variables: dict) -> str:
            return "a"

    class Dup(Clash):
        """Doc."""

        type = "Branch"
        ports = (Port("a"),)

    class Undocumented(Clash):
        type = "Undocumented"
        ports = (Port("a"),)

    class SugarWithoutLower(NodeType):
        """Doc."""

        type = "SugarWithoutLower"
        family = "x"
        sugar = True

    with pytest.raises(RegistrationError) as ei:
        default_registry().extended([NoMethods, Clash, Dup, Undocumented, SugarWithoutLower])
    text = "\n".join(ei.value.problems)
    assert "NoMethods: missing method `execute`" in text
    assert "NoMethods: missing method `simulate`" in text
    assert "Clash: port clash: a" in text
    assert "Branch: duplicate node type" in text
    assert "Undocumented: missing docstring" in text
    assert "SugarWithoutLower: sugar node type without `lower`" in text
    assert "NoMethods" not in default_registry()  # nothing was registered


def test_functor_registration_checks():
    class F(Functor):
        """Doc."""

        name = "assign"  # clashes with the built-in functor

        def __call__(self, variables):
            return {}

    class G(Functor):
        name = "g"

    with pytest.raises(RegistrationError) as ei:
        Registry().extended(functors=[F, F, G])
    text = "\n".join(ei.value.problems)
    assert "functor assign: duplicate name" in text
    assert "functor g: missing `__call__`" in text and "functor g: missing docstring" in text


def test_every_primitive_has_simulate_and_sugar_lowers():
    for cls in default_registry().node_types():
        if cls.sugar:
            assert cls.lower is not NodeType.lower
        else:
            assert cls.simulate is not NodeType.simulate and cls.execute is not NodeType.execute


def test_node_reference_lists_every_type():
    text = node_reference()
    for t in SPEC_TYPES:
        assert f"### {t}" in text
    assert "*error*" in text
