"""The graph cursor: one implementation of control flow for every walk over a program."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from interpreter.cursor import STOPPED, At, Cursor, Unwired
from interpreter.nodekit import Role
from tests.interpreter.progs import P, R, compiled

ROOT = Path(__file__).resolve().parents[2]


def _program():
    """main: e → set → inv(sub) → {done: x_done, other: stop}; sub: e → s → {done | other}."""
    return compiled(P(
        R("main", ["e:RoutineEntry", ("set", "SetVariable", {"var": "n", "value": "1"}),
                   ("inv", "RoutineInvoke", {"routine": "sub"}),
                   ("x", "RoutineExit", {"name": "done"}), "halt:Stop"],
          ["e.next>set", "set.next>inv", "inv.done>x", "inv.other>halt"]),
        R("sub", ["e:RoutineEntry", ("b", "Branch", {"condition": "n > 0"}),
                  ("d", "RoutineExit", {"name": "done"}), ("o", "RoutineExit", {"name": "other"})],
          ["e.next>b", "b.true>d", "b.false>o"]),
        variables={"n": 0}))


class _Seen:
    def __init__(self):
        self.log: list[tuple[str, str]] = []

    def passing(self, node):
        self.log.append(("pass", f"{node.routine}/{node.id}"))

    def returned(self, invoker, port):
        self.log.append(("back", f"{invoker.id}.{port}"))


def test_settle_stops_at_nodes_that_run_and_passes_control_flow_alone():
    prog = _program()
    cur = Cursor(prog, prog.main.entry)
    seen = _Seen()
    assert cur.settle(seen) is At.NODE and cur.node.id == "e"
    cur.take("next")
    assert cur.settle(seen) is At.NODE and cur.node.id == "set"
    cur.take("next")
    # the invocation of an ordinary routine is passed: the cursor is inside `sub`
    assert cur.settle(seen) is At.NODE and (cur.node.routine, cur.node.id) == ("sub", "e")
    assert [n.id for n in cur.stack] == ["inv"] and cur.left
    cur.take("next")
    assert cur.settle(seen) is At.NODE and cur.node.id == "b"
    cur.take("true")
    # the exit returns to the invoking node and leaves it by the exit's name
    assert cur.settle(seen) is At.END and cur.end == "done" and cur.node.id == "x"
    assert cur.stack == []
    assert seen.log == [("pass", "main/inv"), ("pass", "sub/d"), ("back", "inv.done")]


def test_a_stop_node_ends_the_walk_where_it_is():
    prog = _program()
    cur = Cursor(prog, prog.routines["sub"].node("o"), [prog.main.node("inv")], base=0)
    assert cur.settle() is At.END and cur.end == STOPPED and cur.node.id == "halt"


def test_an_exit_at_the_walks_floor_ends_the_walk_without_returning():
    prog = _program()
    inv = prog.main.node("inv")
    cur = Cursor(prog, prog.routines["sub"].node("d"), [inv])  # floor: the stack as given
    assert cur.settle() is At.END and cur.end == "done" and cur.stack == [inv]
    below = Cursor(prog, prog.routines["sub"].node("d"), [inv], base=0)
    assert below.settle() is At.END and below.node.id == "x" and below.stack == []


def test_single_passes_one_control_flow_node_at_a_time():
    prog = _program()
    cur = Cursor(prog, prog.main.node("inv"))
    assert cur.settle(single=True) is At.PASSED and cur.node.routine == "sub"
    assert cur.settle(single=True) is At.NODE


def test_fork_is_independent():
    prog = _program()
    cur = Cursor(prog, prog.main.node("inv"))
    cur.settle()
    other = cur.fork()
    other.take("next")
    other.settle()
    other.take("false")
    assert other.settle() is At.END and other.end == STOPPED
    assert cur.node.id == "e" and [n.id for n in cur.stack] == ["inv"]


def test_a_port_that_leads_nowhere_is_named():
    prog = _program()
    cur = Cursor(prog, prog.main.node("set"))
    with pytest.raises(Unwired) as e:
        cur.take("nope")
    assert (e.value.node.id, e.value.port, e.value.known) == ("set", "nope", False)
    assert cur.node.id == "set"  # the cursor did not move


def test_an_invocation_of_a_plan_routine_is_left_to_the_walk():
    prog = compiled(P(
        R("main", ["e:RoutineEntry", ("inv", "RoutineInvoke", {"routine": "p"}),
                   ("x", "RoutineExit", {"name": "done"})],
          ["e.next>inv", "inv.done>x", "inv.PlanFailure>x"]),
        R("p", ["e:PlanRoutineEntry", ("m", "MoveJoint", {"target": [0, -1.2, 1.2, 0, 1.2, 0]}),
                ("d", "RoutineExit", {"name": "done"})], ["e.next>m", "m.next>d"], kind="plan")))
    cur = Cursor(prog, prog.main.node("inv"))
    assert cur.settle() is At.PLAN and cur.callee().name == "p"
    cur.enter()
    assert cur.node.routine == "p" and cur.settle() is At.NODE


#: Modules allowed to name a control-flow role: the kit declares roles, the node types
#: declare theirs, the registry answers by role, the cursor acts on them, the backend graph
#: marks the nodes that run, and the compiler checks routine shapes and builds invocations
#: and exits.
_ROLE_MODULES = {"interpreter/cursor.py", "interpreter/nodekit.py", "interpreter/registry.py",
                 "interpreter/backend.py",
                 "interpreter/compiler.py", "interpreter/nodes/control.py"}


def _python_files():
    for top in ("interpreter", "app", "planner"):
        yield from sorted((ROOT / top).rglob("*.py"))


def test_only_the_cursor_walks_by_role():
    """No walk dispatches on roles of its own, nor on node-type names."""
    names = {m.name for m in Role}
    for path in _python_files():
        rel = path.relative_to(ROOT).as_posix()
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and node.attr in names
                    and isinstance(node.value, ast.Name) and node.value.id == "Role"):
                assert rel in _ROLE_MODULES, f"{rel}:{node.lineno} dispatches on Role.{node.attr}"
            if (isinstance(node, ast.Compare) and isinstance(node.left, ast.Attribute)
                    and node.left.attr == "type" and rel.startswith("interpreter/")
                    and not rel.startswith("interpreter/nodes/")):
                consts = [c.value for c in node.comparators if isinstance(c, ast.Constant)]
                assert not consts, f"{rel}:{node.lineno} dispatches on a node type name"


def test_node_types_import_the_kit_and_the_registry_imports_no_compiler():
    for path in sorted((ROOT / "interpreter" / "nodes").glob("*.py")):
        src = path.read_text(encoding="utf-8")
        assert "from interpreter.registry" not in src, path.name
        assert "from interpreter.compiler" not in src, path.name
    reg = (ROOT / "interpreter" / "registry.py").read_text(encoding="utf-8")
    kit = (ROOT / "interpreter" / "nodekit.py").read_text(encoding="utf-8")
    assert "from interpreter.compiler" not in reg
    assert "from interpreter.compiler" not in kit and "from interpreter.registry" not in kit
