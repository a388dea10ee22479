"""The fields of the models a node's parameters nest (a trajectory, a pose, pick filters) are
titled in words too, as the editor's form shows them."""

from __future__ import annotations

from interpreter.nodekit import param_title
from interpreter.registry import catalog


def nested_titles() -> dict[tuple[str, str, str], str]:
    out = {}
    for t in catalog()["node_types"]:
        for model, d in t["params_schema"].get("$defs", {}).items():
            for name, prop in d.get("properties", {}).items():
                out[(t["type"], model, name)] = prop.get("title", "")
    return out


def test_nested_fields_are_titled_by_the_node_kit():
    titles = nested_titles()
    assert titles[("MoveJoint", "TrajectoryConfig", "max_planning_s")] == "Max planning (s)"
    assert titles[("MoveJoint", "TrajectoryConfig", "singularity_check")] == "Singularity check"
    for (typ, model, name), title in titles.items():
        assert title == param_title(name), (typ, model, name, title)


def test_functor_arguments_are_titled_by_the_node_kit():
    for f in catalog()["functors"]:
        for name, prop in f["args_schema"].get("properties", {}).items():
            assert prop.get("title") == param_title(name), (f["name"], name, prop.get("title"))
