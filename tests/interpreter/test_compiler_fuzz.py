"""Property tests: random and mutated programs always get diagnostics, never an exception.

The example count comes from a hypothesis profile: ``compiler-fuzz`` (default, quick)
or ``compiler-soak`` (``KILOBOT_FUZZ_PROFILE=compiler-soak pytest …`` for a long run).
"""

import asyncio
import copy
import json
import os

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from interpreter.compiler import Diagnostic, compile_program
from interpreter.interpreter import Interpreter
from interpreter.registry import default_registry
from planner.cell import samples_dir

settings.register_profile("compiler-fuzz", max_examples=40, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("compiler-soak", max_examples=int(os.environ.get(
    "KILOBOT_FUZZ_EXAMPLES", "3000")), deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
PROFILE = settings.get_profile(os.environ.get("KILOBOT_FUZZ_PROFILE", "compiler-fuzz"))

SAMPLES = [json.loads(p.read_text()) for p in sorted((samples_dir() / "programs").glob("*.json"))]
TYPES = [c.type for c in default_registry().node_types()] + ["Bogus"]
PORTS = ["next", "true", "false", "ok", "error", "timeout", "body", "done", "below", "reached",
         "no_objects", "dropped", "PlanFailure", "x"]

json_leaf = st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats(allow_nan=True) \
    | st.text(max_size=12)
json_values = st.recursive(json_leaf, lambda c: st.lists(c, max_size=4)
                           | st.dictionaries(st.text(max_size=8), c, max_size=4), max_leaves=20)
param_values = st.sampled_from([0, 1, -1, 3, 2.5, True, "x", "n", "n + 1", "camera", "robot",
                                "main", "sub", "1 +", "__import__('os')", None, [], ["a", "b"],
                                {"a": 1}, "done"])


@st.composite
def random_programs(draw):
    routines = []
    names = draw(st.lists(st.sampled_from(["main", "sub", "pr"]), min_size=1, max_size=3))
    for name in names:
        ids = draw(st.lists(st.sampled_from(list("abcdefg")), min_size=0, max_size=7))
        nodes = []
        for nid in ids:
            params = draw(st.dictionaries(st.sampled_from(
                ["condition", "var", "value", "counter_var", "limit", "times", "routine",
                 "srv_id", "method", "seconds", "name", "options", "message", "port", "status",
                 "functor", "args", "step"]), param_values, max_size=3))
            nodes.append({"id": nid, "type": draw(st.sampled_from(TYPES)), "params": params})
        edges = [{"from": draw(st.sampled_from(ids + ["zz"])), "port": draw(st.sampled_from(PORTS)),
                  "to": draw(st.sampled_from(ids + ["zz"])),
                  "exception": draw(st.booleans())}
                 for _ in range(draw(st.integers(0, 10)))] if ids else []
        routines.append({"name": name, "kind": draw(st.sampled_from(["routine", "plan"])),
                         "nodes": nodes, "edges": edges})
    return {"format": "kilobot.program/1", "cell": "ur5_bin",
            "variables": draw(st.dictionaries(st.sampled_from(["n", "x", "jps"]), param_values,
                                              max_size=2)),
            "routines": routines}


def _paths(v, prefix=()):
    yield prefix
    if isinstance(v, dict):
        for k, x in v.items():
            yield from _paths(x, prefix + (k,))
    elif isinstance(v, list):
        for i, x in enumerate(v):
            yield from _paths(x, prefix + (i,))


@st.composite
def mutated_samples(draw):
    prog = copy.deepcopy(draw(st.sampled_from(SAMPLES)))
    for _ in range(draw(st.integers(1, 4))):
        paths = [p for p in _paths(prog) if p]
        path = draw(st.sampled_from(paths))
        parent = prog
        for k in path[:-1]:
            parent = parent[k]
        key = path[-1]
        action = draw(st.sampled_from(["delete", "replace", "duplicate", "swap_type"]))
        if action == "delete":
            del parent[key]
        elif action == "replace":
            parent[key] = draw(json_values | param_values)
        elif action == "duplicate" and isinstance(parent, list):
            parent.append(copy.deepcopy(parent[key]))
        elif isinstance(parent, dict) and "type" in parent:
            parent["type"] = draw(st.sampled_from(TYPES))
    return prog


def _check(result):
    assert all(isinstance(d, Diagnostic) for d in result.diagnostics)
    internal = [str(d) for d in result.diagnostics if d.code == "E_INTERNAL"]
    assert not internal, internal
    assert result.ok == (result.program is not None)
    json.dumps(result.to_json())


class _Echo:
    async def call(self, srv_id, method, params, timeout_s=10.0):
        if method == "capture":
            return {"frame": "world", "timestamp": 0.0, "objects": [{"id": "o1"}]}
        if method == "get_digital_input":
            return {"port": params.get("port", 0), "value": True}
        return {"positions": [0.0] * 6}


@PROFILE
@given(json_values)
def test_any_json_value(data):
    _check(compile_program(data))


@PROFILE
@given(random_programs())
def test_random_programs(data):
    _check(compile_program(data))


@PROFILE
@given(mutated_samples())
def test_mutated_samples_compile_and_what_compiles_runs(data):
    result = compile_program(data)
    _check(result)
    if result.ok:
        it = Interpreter(result.program, _Echo(), max_steps=300, time_scale=0.0)
        out = asyncio.run(it.run())
        assert out.status in ("finished", "failed")
        if out.status == "failed":
            assert out.error.code != "E_INTERNAL", out.error
