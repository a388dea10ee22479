"""Compact builders for test programs, and a runner of them (not a test module).

``R("main", ["e:RoutineEntry", ("s", "SetVariable", {...}), "x:RoutineExit"],
["e.next>s", "s.next>x"])`` — edges are ``from.port>to``; ``from.port!>to`` marks the
edge as an exception.
"""

from __future__ import annotations

import asyncio
from typing import Any

from interpreter.compiler import compile_program


def R(name: str, nodes: list, edges: list[str], kind: str = "routine") -> dict[str, Any]:
    ns = []
    for n in nodes:
        if isinstance(n, dict):
            ns.append(n)
        elif isinstance(n, str):
            nid, typ = n.split(":")
            ns.append({"id": nid, "type": typ})
        else:
            nid, typ, *params = n
            ns.append({"id": nid, "type": typ, "params": params[0] if params else {}})
    es = []
    for e in edges:
        exc = "!>" in e
        left, to = e.split("!>" if exc else ">")
        frm, port = left.rsplit(".", 1)
        d = {"from": frm, "port": port, "to": to}
        if exc:
            d["exception"] = True
        es.append(d)
    return {"name": name, "kind": kind, "nodes": ns, "edges": es}


def P(*routines: dict, variables: dict | None = None, cell: str = "ur5_bin") -> dict[str, Any]:
    return {"format": "kilobot.program/1", "name": "test", "cell": cell,
            "variables": variables or {}, "routines": list(routines)}


def main(nodes: list, edges: list[str], variables: dict | None = None, **kw) -> dict[str, Any]:
    """A one-routine program."""
    return P(R("main", nodes, edges), variables=variables, **kw)


def compiled(program: dict, **kw):
    """Compile and assert there is no error; returns the backend program."""
    r = compile_program(program, **kw)
    assert r.ok, [str(d) for d in r.diagnostics]
    return r.program


def codes(program: Any, **kw) -> list[tuple[str, str | None, str | None]]:
    """``(code, routine, node)`` of every diagnostic."""
    return [(d.code, d.routine, d.node) for d in compile_program(program, **kw).diagnostics]


def run_planned(program: Any, pool: Any, *, preplan: bool, seed: int, time_scale: float = 0.0,
                scene: str = "bin_parts", **kw) -> tuple[dict, list, Any]:
    """Run a compiled program with the planning interpreter on ``pool`` against the simulated
    scene; ``(run result, every event, the Run)``."""
    from app.runner import Run
    from interpreter.preplan import PlanningInterpreter

    async def go():
        r = Run(program, scene=scene, seed=seed, time_scale=time_scale, preplan=preplan,
                interpreter_cls=PlanningInterpreter.using(pool), **kw)
        q = r.subscribe()
        await r.start()
        res = await r.wait()
        events = []
        while not q.empty():
            events.append(q.get_nowait())
        return res, events, r
    return asyncio.run(go())
