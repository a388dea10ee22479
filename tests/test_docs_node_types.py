"""docs/node-types.md: its example node type registers, compiles into a program and runs."""

from __future__ import annotations

import asyncio
import re
from pathlib import Path

from interpreter.compiler import compile_program
from interpreter.interpreter import Interpreter
from interpreter.registry import default_registry

DOC = Path(__file__).resolve().parent.parent / "docs" / "node-types.md"


class _Beeper:
    def __init__(self, fail: bool):
        self.fail, self.calls = fail, []

    async def call(self, srv_id, method, params, timeout_s, **kw):
        from interpreter.rpc import ServiceError

        self.calls.append((srv_id, method, params))
        if method == "get_joints":
            return {"positions": [0.0] * 6}
        if self.fail:
            raise ServiceError("refused", "the beeper is broken", srv_id, method)
        return {}


def test_the_example_node_type_registers_compiles_and_runs():
    code = re.search(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), re.S).group(1)
    ns: dict = {}
    exec(compile(code, str(DOC), "exec"), ns)  # noqa: S102 - the documentation's own example
    reg = default_registry().extended(ns["NODE_TYPES"])
    doc = {"format": "kilobot.program/1", "name": "beep", "cell": "ur5_bin", "routines": [{
        "name": "main", "kind": "routine",
        "nodes": [{"id": "e", "type": "RoutineEntry"},
                  {"id": "b", "type": "Beep", "params": {"seconds": 0.5, "srv_id": "vibrator"}},
                  {"id": "ok", "type": "RoutineExit", "params": {"name": "ok"}},
                  {"id": "bad", "type": "RoutineExit", "params": {"name": "bad"}}],
        "edges": [{"from": "e", "port": "next", "to": "b"},
                  {"from": "b", "port": "next", "to": "ok"},
                  {"from": "b", "port": "error", "to": "bad"}]}]}
    result = compile_program(doc, registry=reg)
    assert result.ok, [str(d) for d in result.diagnostics]
    for fail, exit_port in ((False, "ok"), (True, "bad")):
        srv = _Beeper(fail)
        it = Interpreter(result.program, srv, time_scale=0.0)
        out = asyncio.run(it.run())
        assert out.status == "finished"
        assert ("vibrator", "beep", {"seconds": 0.5}) in srv.calls  # a device of the cell
        assert it.stack == [] and it.node.source == exit_port
