"""Hypothesis strategies for programs — random and mutated — and the check each must pass.

Used by ``test_rel_fuzz.py`` (≥ 10,000 cases) and ``benchmarks/soak.py`` (``--cases``).
The check: the loader and the compiler never raise and never hang, a compiler
fault (``E_INTERNAL``) never appears, and every error about a node names it.
"""

from __future__ import annotations

import copy
import json
import math
import random
import signal
from pathlib import Path
from typing import Any

from hypothesis import strategies as st
from pydantic import ValidationError

from interpreter.compiler import compile_program
from interpreter.program import parse_program
from interpreter.registry import catalog

SAMPLES = Path(__file__).resolve().parents[2] / "samples" / "programs"

CATALOG = catalog()
TYPES = [t["type"] for t in CATALOG["node_types"]]
PARAM_NAMES = sorted({p for t in CATALOG["node_types"]
                      for p in t["params_schema"].get("properties", {})})
PORTS = sorted({p["name"] for t in CATALOG["node_types"] for p in t["ports"]}
               | {"done", "body", "bogus", "PlanFailure", ""})
IDS = ["entry", "exit", "a", "b", "c", "d", "e", "main", "", "a/b"]
ROUTINES = ["main", "sub", "pick", "", "main "]
VARIABLES = ["n", "count", "jps", "camera_perception", "robot_trajectory", "x", "_h", "1a"]

#: Diagnostic codes about one node: each must name it.
NODE_CODES = {"E_UNKNOWN_NODE_TYPE", "E_BAD_PARAM", "E_BAD_EXPRESSION", "E_UNKNOWN_PORT",
              "E_PORT_TWICE", "E_UNWIRED_PORT", "E_DUPLICATE_NODE_ID", "E_NODE_NOT_ALLOWED",
              "E_WRONG_ENTRY", "E_MULTIPLE_ENTRIES", "E_EXCEPTION_PATH",
              "W_UNREACHABLE_NODE"}

EXPRESSIONS = ["n + 1", "n > 3", "count", "len(camera_perception['objects'])",
               "__import__('os')", "().__class__", "1/0", "9**9**9", "{", "", " ",
               "'a' * 10**9", "[x for x in range(10)]", "lambda: 0", "n if n else 1",
               "{n}", "done {n} of {count}", "x" * 1200]
CELLS = ["ur5_bin"] * 6 + ["panda_table", "nope", "", "../cells", "/etc/hostname", 3, None]
FORMATS = ["kilobot.program/1"] * 8 + ["kilobot.program/2", "", None]
NUMBERS = [0, 1, -1, 0.5, 1e9, 3600, 3601, 1023, 1024, 10**6, 2**70, -2**70, math.nan,
           math.inf, -math.inf, 1e-300, True, False]


def _scalar(r: random.Random) -> Any:
    k = r.randrange(6)
    if k == 0:
        return None
    if k == 1:
        return r.random() < 0.5
    if k == 2:
        return r.choice(NUMBERS)
    if k == 3:
        return r.uniform(-1e3, 1e3)
    if k == 4:
        return "".join(r.choice("ab_{}'\\/.:\x00é 1") for _ in range(r.randrange(7)))
    return r.choice(IDS + VARIABLES + PORTS)


def json_value(r: random.Random, depth: int = 0) -> Any:
    """A random JSON-like value (NaN, infinities and huge integers included)."""
    k = r.randrange(8) if depth < 3 else 0
    if k == 6:
        return [json_value(r, depth + 1) for _ in range(r.randrange(4))]
    if k == 7:
        return {str(_scalar(r)) if r.random() < 0.2 else r.choice(PARAM_NAMES + VARIABLES):
                json_value(r, depth + 1) for _ in range(r.randrange(4))}
    return _scalar(r)


def param_value(r: random.Random) -> Any:
    """A parameter value: plausible, hostile or random."""
    k = r.randrange(7)
    if k == 0:
        return r.choice(EXPRESSIONS)
    if k == 1:
        return r.choice(VARIABLES + ROUTINES + TYPES[:5])
    if k == 2:
        return [r.uniform(-4, 4) for _ in range(r.randrange(5, 8))]
    if k == 3:
        return r.choice(NUMBERS)
    if k == 4:
        return {"position": [r.uniform(-2, 2) for _ in range(3)],
                "orientation": [r.uniform(-1, 1) for _ in range(r.choice([3, 4, 4, 4]))]}
    if k == 5:
        return {"kind": r.choice(["joint", "linear", "planned", "warp"]),
                "speed": r.uniform(-1, 2)}
    return json_value(r)


def gen_node(r: random.Random) -> dict:
    """One node: a catalog type (or junk), params drawn from plausible and hostile values."""
    n: dict[str, Any] = {"id": r.choice(IDS),
                         "type": r.choice(TYPES) if r.random() < 0.9 else _scalar(r)}
    if r.random() < 0.85:
        n["params"] = {r.choice(PARAM_NAMES + ["bogus"]): param_value(r)
                       for _ in range(r.randrange(5))}
    else:
        n["params"] = json_value(r)
    if r.random() < 0.3:
        n["position"] = json_value(r)
    return n


def gen_edge(r: random.Random) -> dict:
    """One edge between ids of the pool (so dangling and duplicate edges happen)."""
    e: dict[str, Any] = {"from": r.choice(IDS), "port": r.choice(PORTS), "to": r.choice(IDS)}
    if r.random() < 0.15:
        e[r.choice(["exception", "from", "port", "to"])] = _scalar(r)
    return e


def gen_routine(r: random.Random) -> dict:
    """A routine of a few nodes and edges, usually starting with an entry."""
    kind = r.choice(["routine", "routine", "plan", "bogus"])
    body = [gen_node(r) for _ in range(r.randrange(7))]
    if r.random() < 0.8:
        body.insert(0, {"id": "entry",
                        "type": "PlanRoutineEntry" if kind == "plan" else "RoutineEntry"})
    return {"name": r.choice(ROUTINES), "kind": kind, "nodes": body,
            "edges": [gen_edge(r) for _ in range(r.randrange(9))]}


def gen_program(r: random.Random) -> Any:
    """A program document built from the catalog, with random faults everywhere."""
    if r.random() < 0.05:
        return json_value(r)
    doc: dict[str, Any] = {
        "format": r.choice(FORMATS),
        "name": _scalar(r) if r.random() < 0.2 else "fuzz",
        "cell": r.choice(CELLS),
        "variables": {r.choice(VARIABLES): json_value(r) for _ in range(r.randrange(4))},
        "routines": [gen_routine(r) for _ in range(r.randrange(1, 4))],
    }
    if r.random() < 0.1:
        del doc[r.choice(list(doc))]
    return doc


def _load_samples() -> list[Any]:
    return [json.loads(p.read_text(encoding="utf-8")) for p in sorted(SAMPLES.glob("*.json"))]


SAMPLE_DOCS = _load_samples()


def _containers(v: Any, path=()):
    yield path, v
    if isinstance(v, dict):
        for k, x in v.items():
            yield from _containers(x, (*path, k))
    elif isinstance(v, list):
        for i, x in enumerate(v):
            yield from _containers(x, (*path, i))


def mutate(r: random.Random, doc: Any) -> Any:
    """``doc`` (copied) with 1-4 random mutations: delete, replace, duplicate, retype."""
    doc = copy.deepcopy(doc)
    for _ in range(r.randint(1, 4)):
        spots = [(p, v) for p, v in _containers(doc) if p]
        if not spots:
            break
        path, value = r.choice(spots)
        parent = doc
        for k in path[:-1]:
            parent = parent[k]
        key = path[-1]
        op = r.randrange(6)
        if op == 0:
            del parent[key]
        elif op == 1:
            parent[key] = param_value(r)
        elif op == 2 and isinstance(parent, list):
            parent.insert(key, copy.deepcopy(value))
        elif op == 3 and isinstance(value, str):
            parent[key] = r.choice(TYPES + IDS + PORTS + VARIABLES)
        elif op == 4 and isinstance(value, (int, float)) and not isinstance(value, bool):
            parent[key] = r.choice([-value, value * 1e12, math.nan, 0, str(value)])
        else:
            parent[key] = json_value(r)
    return doc


def gen_mutated(r: random.Random) -> Any:
    """A shipped sample program with random mutations."""
    return mutate(r, r.choice(SAMPLE_DOCS))


#: Hypothesis strategies: hypothesis draws the seed, the generators above build (cheap, so
#: that 10,000 cases fit in a CI minute; a failure is reproduced from the seed it prints).
seeds = st.integers(0, 2**63)
random_programs = seeds.map(lambda k: gen_program(random.Random(k)))
mutated_programs = seeds.map(lambda k: gen_mutated(random.Random(k)))


class Hang(Exception):
    """A compile that did not finish within the hang limit."""


HANG_LIMIT_S = 10


def _alarm(_sig, _frame):
    raise Hang(f"compile did not finish within {HANG_LIMIT_S} s")


def check_program(doc: Any) -> dict:
    """Load and compile ``doc``; raise AssertionError / Hang on a crash, hang or vague error.

    Returns ``{"ok": bool, "errors": int}``.
    """
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, HANG_LIMIT_S)
    try:
        try:
            parse_program(doc)
        except ValidationError:
            pass
        result = compile_program(doc)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    internal = [str(d) for d in result.diagnostics if d.code == "E_INTERNAL"]
    assert not internal, internal
    for d in result.diagnostics:
        assert d.code and d.message.strip(), d
        if d.code in NODE_CODES:
            assert d.node, f"{d.code} names no node: {d}"
    if result.ok:
        assert result.program is not None
    else:
        assert result.errors and result.program is None
    return {"ok": result.ok, "errors": len(result.errors)}
