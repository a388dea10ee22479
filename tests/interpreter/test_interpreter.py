"""Interpreter semantics against a small scripted stand-in for the service registry."""

import asyncio

import pytest

from interpreter.compiler import compile_program
from interpreter.events import EventBus
from interpreter.interpreter import Interpreter
from interpreter.rpc import ServiceError, ServiceTimeout
from tests.interpreter.progs import P, R, compiled, main
from tests.wait_helpers import next_event


class Services:
    """Scripted services: ``script[(srv, method)]`` is a dict result, an exception, or a
    callable ``(params) -> result``; ``delay`` seconds before answering (only the methods
    in ``delayed``, if given). Records calls."""

    def __init__(self, script=None, delay=0.0, delayed=None):
        self.script = {("robot", "get_joints"): {"positions": [0.0] * 6}, **(script or {})}
        self.delay = delay
        self.delayed = delayed
        self.calls = []

    async def call(self, srv_id, method, params, timeout_s=10.0):
        self.calls.append((srv_id, method, params))
        if self.delay and (self.delayed is None or method in self.delayed):
            if self.delay > timeout_s:
                await asyncio.sleep(timeout_s)
                raise ServiceTimeout("timeout", f"no answer in {timeout_s} s", srv_id, method)
            await asyncio.sleep(self.delay)
        r = self.script.get((srv_id, method))
        if r is None:
            raise ServiceError("unknown_method", f"{method} not scripted", srv_id, method)
        if isinstance(r, Exception):
            raise r
        return r(params) if callable(r) else r


def run(program, services=None, **kw):
    it = Interpreter(program, services or Services(), **kw)
    return asyncio.run(it.run()), it


def events_of(program, services=None, **kw):
    async def go():
        it = Interpreter(program, services or Services(), **kw)
        q = it.bus.subscribe()
        out = await it.run()
        evs = []
        while not q.empty():
            evs.append(q.get_nowait())
        return out, evs

    return asyncio.run(go())


def test_routines_exits_and_branches():
    m = R("main", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": "classify"}),
                   ("big", "SetVariable", {"var": "r", "value": "'big'"}),
                   ("small", "SetVariable", {"var": "r", "value": "'small'"}), "x:RoutineExit"],
          ["e.next>i", "i.big>big", "i.small>small", "big.next>x", "small.next>x"])
    c = R("classify", ["e:RoutineEntry", ("b", "Branch", {"condition": "v > 10"}),
                       ("B", "RoutineExit", {"name": "big"}),
                       ("S", "RoutineExit", {"name": "small"})],
          ["e.next>b", "b.true>B", "b.false>S"])
    out, _ = run(compiled(P(m, c, variables={"v": 42})))
    assert out.status == "finished" and out.variables["r"] == "big"
    out, _ = run(compiled(P(m, c, variables={"v": 3})))
    assert out.variables["r"] == "small"


def test_counters_and_counter_branch():
    p = main(["e:RoutineEntry", ("r", "ResetCounter", {"counter_var": "n"}),
              ("c", "CounterBranch", {"counter_var": "n", "limit": "lim * 2"}),
              ("i", "IncreaseCounter", {"counter_var": "n", "step": 1}), "x:RoutineExit"],
             ["e.next>r", "r.next>c", "c.below>i", "i.next>c", "c.reached>x"],
             variables={"n": 99, "lim": 3})
    out, _ = run(compiled(p))
    assert out.variables["n"] == 6


def test_repeat_counts_and_restarts_when_entered_again():
    inner = ["e:RoutineEntry", ("outer", "Repeat", {"times": 3}),
             ("inner", "Repeat", {"times": 2}), ("inc", "IncreaseCounter", {"counter_var": "k"}),
             "x:RoutineExit"]
    edges = ["e.next>outer", "outer.body>inner", "inner.body>inc", "inc.next>inner",
             "inner.done>outer", "outer.done>x"]
    out, _ = run(compiled(main(inner, edges, variables={"k": 0})))
    assert out.variables == {"k": 6}  # the hidden loop counters are not user variables


def test_repeat_zero_times():
    p = main(["e:RoutineEntry", ("r", "Repeat", {"times": 0}),
              ("inc", "IncreaseCounter", {"counter_var": "k"}), "x:RoutineExit"],
             ["e.next>r", "r.body>inc", "inc.next>r", "r.done>x"], variables={"k": 0})
    assert run(compiled(p))[0].variables["k"] == 0


def _call_prog(**params):
    return main(["e:RoutineEntry", ("c", "CallService", {"srv_id": "robot", "method": "m",
                                                         "response_save_var": "resp", **params}),
                 ("ok", "SetVariable", {"var": "port", "value": "'ok'"}),
                 ("er", "SetVariable", {"var": "port", "value": "'error'"}),
                 ("to", "SetVariable", {"var": "port", "value": "'timeout'"}), "x:RoutineExit"],
                ["e.next>c", "c.ok>ok", "c.error>er", "c.timeout>to", "ok.next>x", "er.next>x",
                 "to.next>x"])


def test_call_service_ports_ok_error_timeout():
    prog = compiled(_call_prog(request={"a": 1}))
    out, _ = run(prog, Services({("robot", "m"): {"value": 7}}))
    assert out.variables["port"] == "ok" and out.variables["resp"] == {"value": 7}
    out, _ = run(prog, Services({("robot", "m"): ServiceError("refused", "no", "robot", "m")}))
    assert out.variables["port"] == "error"
    prog = compiled(_call_prog(timeout_s=0.05))
    out, _ = run(prog, Services({("robot", "m"): {}}, delay=1.0))
    assert out.variables["port"] == "timeout"


def test_call_service_request_var():
    p = main(["e:RoutineEntry", ("c", "CallService", {"srv_id": "robot", "method": "echo",
                                                      "request_var": "req",
                                                      "response_save_var": "resp"}),
              "x:RoutineExit"], ["e.next>c", "c.ok>x"], variables={"req": {"q": [1, 2]}})
    svc = Services({("robot", "echo"): lambda params: {"got": params}})
    out, _ = run(compiled(p), svc)
    assert out.variables["resp"] == {"got": {"q": [1, 2]}}


def test_unhandled_exception_fails_naming_node_and_exception():
    p = main(["e:RoutineEntry", ("c", "CallService", {"srv_id": "robot", "method": "nope"}),
              "x:RoutineExit"], ["e.next>c", "c.ok>x"])
    out, _ = run(compiled(p))
    assert out.status == "failed"
    e = out.error
    assert (e.code, e.routine, e.node) == ("E_UNHANDLED_EXCEPTION", "main", "c")
    assert "error" in e.message and "unknown_method" in e.message


def test_unhandled_sugar_exception_names_frontend_node():
    p = main(["e:RoutineEntry", ("f", "DetectObjectFalling", {"port": 1}), "x:RoutineExit"],
             ["e.next>f", "f.ok>x"])
    svc = Services({("robot", "get_digital_input"): {"port": 1, "value": False}})
    out, _ = run(compiled(p), svc)
    assert (out.status, out.error.node) == ("failed", "f") and "dropped" in out.error.message
    svc = Services({("robot", "get_digital_input"): {"port": 1, "value": True}})
    assert run(compiled(p), svc)[0].status == "finished"


def test_capture_ok_and_no_objects():
    p = main(["e:RoutineEntry", ("cap", "Capture"),
              ("n", "SetVariable", {"var": "n", "value": "len(camera_perception['objects'])"}),
              ("none", "SetVariable", {"var": "n", "value": "-1"}), "x:RoutineExit"],
             ["e.next>cap", "cap.ok>n", "cap.no_objects>none", "n.next>x", "none.next>x"])
    objs = {"frame": "world", "timestamp": 0.0, "objects": [{"id": "a"}, {"id": "b"}]}
    out, it = run(compiled(p), Services({("camera", "capture"): objs}))
    assert out.variables["n"] == 2 and it.vars["camera_perception"] == objs
    out, _ = run(compiled(p), Services({("camera", "capture"): {"objects": []}}))
    assert out.variables["n"] == -1


def test_digital_io_sugar():
    p = main(["e:RoutineEntry", ("o", "SetDigitalOutput", {"port": 2, "value": True}),
              ("c", "CheckDigitalInput", {"port": 2, "expected": True}),
              ("t", "SetVariable", {"var": "r", "value": "1"}),
              ("f", "SetVariable", {"var": "r", "value": "0"}), "x:RoutineExit"],
             ["e.next>o", "o.next>c", "c.true>t", "c.false>f", "t.next>x", "f.next>x"])
    svc = Services({("robot", "set_digital_output"): {},
                    ("robot", "get_digital_input"): {"port": 2, "value": True}})
    out, _ = run(compiled(p), svc)
    assert out.variables["r"] == 1
    assert ("robot", "set_digital_output", {"port": 2, "value": True}) in svc.calls


def test_stop_node_statuses():
    p = main(["e:RoutineEntry", ("s", "Stop", {"status": "failed", "message": "bad part"})],
             ["e.next>s"])
    out, _ = run(compiled(p))
    assert out.status == "failed" and out.error.code == "E_STOP" and "bad part" in out.error.message
    p = main(["e:RoutineEntry", ("s", "Stop")], ["e.next>s"])
    assert run(compiled(p))[0].status == "finished"


def test_runtime_expression_error_names_node():
    p = main(["e:RoutineEntry", ("s", "SetVariable", {"var": "r", "value": "1 / z"}),
              "x:RoutineExit"], ["e.next>s", "s.next>x"], variables={"z": 0})
    out, _ = run(compiled(p))
    assert (out.error.code, out.error.node) == ("E_EXPRESSION", "s")
    assert "division by zero" in out.error.message


def _forever():
    return main(["e:RoutineEntry", ("i", "IncreaseCounter", {"counter_var": "n"}),
                 ("w", "Wait", {"seconds": 0.0})], ["e.next>i", "i.next>w", "w.next>i"],
                variables={"n": 0})


def test_step_limit():
    out, _ = run(compiled(_forever()), max_steps=101)
    assert out.status == "failed" and out.error.code == "E_STEP_LIMIT"
    assert out.steps == 101


def test_tight_loop_yields_so_stop_works():
    p = main(["e:RoutineEntry", ("i", "IncreaseCounter", {"counter_var": "n"})],
             ["e.next>i", "i.next>i"], variables={"n": 0})

    async def go():
        bus = EventBus("run")
        q = bus.subscribe()
        it = Interpreter(compiled(p), Services(), bus=bus)
        task = asyncio.create_task(it.run())
        # this task gets its turn again only if the loop yields: then n is counting
        await next_event(q, "variable_changed", where=lambda ev: ev.value >= 2)
        it.stop()
        return await asyncio.wait_for(task, 60)

    out = asyncio.run(go())
    assert out.status == "stopped" and out.variables["n"] > 0


def test_stop_interrupts_wait_and_pending_call():
    # an hour-long Wait and call: only an interrupted one ends within the 60 s safety net
    wait = main(["e:RoutineEntry", ("w", "Wait", {"seconds": 3600}), "x:RoutineExit"],
                ["e.next>w", "w.next>x"])
    call = main(["e:RoutineEntry", ("c", "CallService", {"srv_id": "robot", "method": "slow",
                                                         "timeout_s": 3600}), "x:RoutineExit"],
                ["e.next>c", "c.ok>x"])

    async def go(prog, svc, node):
        bus = EventBus("run")
        q = bus.subscribe()
        it = Interpreter(compiled(prog), svc, bus=bus)
        task = asyncio.create_task(it.run())
        # entered, the node runs until it awaits (the Wait, the answer): this task's turn
        await next_event(q, "node_entered", node)
        it.stop()
        out = await asyncio.wait_for(task, 60)
        left = [ev.node for ev in [q.get_nowait() for _ in range(q.qsize())]
                if ev is not None and ev.type == "node_left"]
        assert node not in left, f"{node} was left through a port, not interrupted"
        return out

    assert asyncio.run(go(wait, Services(), "w")).status == "stopped"
    slow = Services({("robot", "slow"): {}}, delay=3600, delayed={"slow"})
    assert asyncio.run(go(call, slow, "c")).status == "stopped"
    assert ("robot", "slow", {}) in slow.calls


def test_pause_step_resume():
    async def go():
        bus = EventBus("run")
        q = bus.subscribe()
        it = Interpreter(compiled(_forever()), Services(), bus=bus)
        it.pause()
        task = asyncio.create_task(it.run())
        await asyncio.sleep(0.05)  # time passes: paused before the first node, nothing runs
        assert it.steps <= 1 and it.vars["n"] == 0
        for node in ("e", "i", "w", "i"):  # a step runs one node, which it then leaves
            it.step()
            await next_event(q, "node_left", node)
        assert it.vars["n"] == 2
        paused_at = it.steps
        await asyncio.sleep(0.05)  # time passes: a paused program stays where it is
        assert it.steps == paused_at
        it.resume()
        await next_event(q, "variable_changed", where=lambda ev: ev.value > 2)
        assert it.vars["n"] > 2
        it.stop()
        return await asyncio.wait_for(task, 60)

    assert asyncio.run(go()).status == "stopped"


def test_events_sequence_and_ports():
    p = main(["e:RoutineEntry", ("b", "If", {"condition": "v == 1"}),
              ("s", "SetVariable", {"var": "w", "value": "v + 1"}),
              ("l", "Log", {"message": "w is {w}", "level": "warning"}), "x:RoutineExit"],
             ["e.next>b", "b.true>s", "b.false>x", "s.next>l", "l.next>x"], variables={"v": 1})
    out, evs = events_of(compiled(p))
    kinds = [(e.type, getattr(e, "node", None), getattr(e, "port", None)) for e in evs]
    assert kinds[:4] == [("node_entered", "e", None), ("node_left", "e", "next"),
                         ("node_entered", "b", None), ("node_left", "b", "true")]
    assert ("variable_changed", None, None) in kinds
    log = next(e for e in evs if e.type == "log")
    assert (log.message, log.level, log.node) == ("w is 2", "warning", "l")
    assert evs[-1].type == "run_ended" and evs[-1].status == "finished"
    assert [e.seq for e in evs] == list(range(1, len(evs) + 1))
    assert all(e.run_id == "run" for e in evs)
    assert all(b.t >= a.t for a, b in zip(evs, evs[1:], strict=False))


def test_slow_subscriber_drops_oldest_and_never_blocks():
    p = main(["e:RoutineEntry", ("r", "Repeat", {"times": 500}),
              ("i", "IncreaseCounter", {"counter_var": "n"}), "x:RoutineExit"],
             ["e.next>r", "r.body>i", "i.next>r", "r.done>x"], variables={"n": 0})

    async def go():
        bus = EventBus("r1")
        small = bus.subscribe(maxsize=10)
        it = Interpreter(compiled(p), Services(), bus=bus)
        out = await it.run()
        return out, small

    out, q = asyncio.run(go())
    assert out.status == "finished" and out.variables["n"] == 500
    assert q.qsize() == 10 and q.dropped > 1000
    items = [q.get_nowait() for _ in range(10)]
    assert items[-1].type == "run_ended"  # newest kept, oldest dropped


def test_builtins_initialised():
    p = main(["e:RoutineEntry", "x:RoutineExit"], ["e.next>x"])
    _, it = run(compiled(p), Services({("robot", "get_joints"): {"positions": [1.0] * 6}}))
    assert it.vars["jps"] == [1.0] * 6 and it.vars["active_tool"] == 0
    assert it.vars["static_env"]["cell"] == "ur5_bin"
    assert it.vars["picked_objects"] == [] and it.vars["camera_perception"] is None


def test_robot_unavailable_fails_cleanly():
    p = main(["e:RoutineEntry", "x:RoutineExit"], ["e.next>x"])
    svc = Services({("robot", "get_joints"): ServiceError("disconnected", "gone", "robot", "")})
    out, _ = run(compiled(p), svc)
    assert out.status == "failed" and out.error.code == "E_SERVICE"
    # cleanly: before the first node, saying why, and nothing more was asked of the robot
    assert out.steps == 0 and out.error.node is None
    assert "cannot read the robot's joints" in out.error.message and "gone" in out.error.message
    assert svc.calls == [("robot", "get_joints", {})]


def test_interpreter_runs_once():
    p = compiled(main(["e:RoutineEntry", "x:RoutineExit"], ["e.next>x"]))
    it = Interpreter(p, Services())
    asyncio.run(it.run())
    with pytest.raises(RuntimeError):
        asyncio.run(it.run())


def test_compile_errors_block_backend():
    r = compile_program(main(["e:RoutineEntry"], ["e.next>nowhere"]))
    assert not r.ok and r.program is None
