"""Placing on a pattern (MoveToObjectPose `pattern`, docs/language.md §4): every field is
checked with an error naming it, and a loop of N picks puts N parts into N distinct slots
with no SetVariable and no counter — executed, and planned ahead by the pre-planner."""

from __future__ import annotations

import asyncio
import math

import numpy as np
import pytest

from app.runner import Run
from app.sim import load_scene
from interpreter.compiler import compile_program
from interpreter.preplan import PlannerPool, PlanningInterpreter
from planner.cell import load_cell
from planner.geometry import FramedPose, Pose
from planner.spheres import fit_shape
from tests.interpreter.progs import P, R

TRAY = {"name": "tray", "origin": {"position": [-0.15, -0.07, 0.05], "orientation": [1, 0, 0, 0],
                                   "frame": "tray"},
        "rows": 2, "columns": 3, "pitch_x": 0.1, "pitch_y": 0.12}
UP = {"position": [0, 0, 0.1], "orientation": [1, 0, 0, 0]}


def program(pattern: dict, picks: int) -> dict:
    """Capture once, then `picks` times: pick a part, put it on the pattern, let go."""
    main = R("main", [
        "e:RoutineEntry", ("cap", "Capture", {"srv_id": "camera"}),
        ("rep", "Repeat", {"times": picks}), ("pp", "RoutineInvoke", {"routine": "pick_place"}),
        "x:RoutineExit"],
        ["e.next>cap", "cap.ok>rep", "cap.no_objects>x", "rep.body>pp", "pp.done>rep",
         "rep.done>x"])
    pick_place = R("pick_place", [
        "e:PlanRoutineEntry",
        ("grasp", "MoveToPick", {"trajectory_config": {"kind": "planned"}}),
        ("suck", "SetDigitalOutput", {"port": 1, "value": True}),
        ("lift", "RelativeMove", {"offset": UP, "frame": "world"}),
        ("put", "MoveToObjectPose", {"pattern": pattern}),
        "place:PlaceObject",
        ("off", "SetDigitalOutput", {"port": 1, "value": False}),
        ("up", "RelativeMove", {"offset": UP, "frame": "world"}),
        ("x", "RoutineExit", {"name": "done"})],
        ["e.next>grasp", "grasp.next>suck", "suck.next>lift", "lift.next>put", "put.next>place",
         "place.next>off", "off.next>up", "up.next>x"], kind="plan")
    return P(main, pick_place)


def put_params(params: dict) -> dict:
    """The program with the parameters of MoveToObjectPose `put` replaced by ``params``."""
    prog = program(TRAY, 1)
    node = next(n for n in prog["routines"][1]["nodes"] if n["id"] == "put")
    node["params"] = params
    return prog


def problems(prog: dict) -> list[tuple[str, str, str]]:
    r = compile_program(prog)
    return [(d.code, d.node, d.message) for d in r.diagnostics if d.severity == "error"]


# -- every field checked, naming it ----------------------------------------------------------


def test_the_tray_pattern_compiles_without_diagnostics():
    r = compile_program(program(TRAY, 4))
    assert r.ok and r.diagnostics == [], [str(d) for d in r.diagnostics]


@pytest.mark.parametrize(("change", "field"), [
    ({"rows": 0}, "pattern.rows"),
    ({"columns": 101}, "pattern.columns"),
    ({"layers": 0}, "pattern.layers"),
    ({"pitch_x": -0.1}, "pattern.pitch_x"),
    ({"pitch_y": "wide"}, "pattern.pitch_y"),
    ({"pitch_z": 11}, "pattern.pitch_z"),
    ({"name": "1tray"}, "pattern.name"),
    ({"name": ""}, "pattern.name"),
    ({"origin": {"position": [0, 0], "orientation": [1, 0, 0, 0]}}, "pattern.origin.position"),
    ({"origin": {"position": [0, 0, 0], "orientation": [2, 0, 0, 0]}},
     "pattern.origin.orientation"),
    ({"spacing": 0.1}, "pattern.spacing"),
])
def test_a_bad_field_is_an_error_naming_it(change, field):
    got = problems(put_params({"pattern": {**TRAY, **change}}))
    assert [(c, n) for c, n, _ in got] == [("E_BAD_PARAM", "put")], got
    assert field in got[0][2], got


def test_origin_is_required():
    pat = {k: v for k, v in TRAY.items() if k != "origin"}
    (code, node, msg), = problems(put_params({"pattern": pat}))
    assert (code, node) == ("E_BAD_PARAM", "put") and "pattern.origin" in msg and "required" in msg


@pytest.mark.parametrize(("change", "pitch"), [
    ({"columns": 3, "pitch_x": 0}, "pitch_x"), ({"rows": 2, "pitch_y": 0}, "pitch_y"),
    ({"layers": 2}, "pitch_z")])
def test_several_slots_along_an_axis_need_a_pitch(change, pitch):
    (code, node, msg), = problems(put_params({"pattern": {**TRAY, **change}}))
    assert (code, node) == ("E_BAD_PARAM", "put") and f"{pitch} must be above 0" in msg, msg


def test_a_frame_the_cell_does_not_have_is_named():
    origin = {**TRAY["origin"], "frame": "shelf"}
    (code, node, msg), = problems(put_params({"pattern": {**TRAY, "origin": origin}}))
    assert (code, node) == ("E_BAD_PARAM", "put")
    assert "pattern.origin.frame" in msg and "'shelf'" in msg and "tray" in msg


def test_a_pattern_named_like_a_pallet_is_refused():
    prog = put_params({"pattern": {**TRAY, "name": "pallet", "origin": {
        "position": [0, 0, 0], "orientation": [1, 0, 0, 0]}}})
    prog["cell"] = "ur10_palletizing"
    got = [p for p in problems(prog) if p[1] == "put"]
    assert got and "pattern.name" in got[0][2] and "pallet" in got[0][2], got


def test_a_pattern_and_another_target_are_refused():
    (code, node, msg), = problems(put_params({"pattern": TRAY, "target_var": "t"}))
    assert (code, node) == ("E_BAD_PARAM", "put")
    assert "give one of `target`, `target_var` or `pattern`" in msg, msg


# -- slots ------------------------------------------------------------------------------------


def test_slots_go_row_by_row_from_the_origin_in_its_frame():
    from planner.pattern import grid

    cell = load_cell("ur5_bin")
    T_tray = cell.frames()["tray"].matrix()
    origin = Pose.from_matrix(T_tray @ FramedPose.model_validate(TRAY["origin"]).matrix())
    g = grid({"name": "tray", "rows": 2, "columns": 3, "layers": 2, "pitch": [0.1, 0.12, 0.05],
              "origin": origin}, "put.pattern")
    assert g.slots == 12
    assert [g.where(k) for k in (1, 3, 4, 6, 7, 12)] == [
        (1, 1, 1), (1, 3, 1), (2, 1, 1), (2, 3, 1), (1, 1, 2), (2, 3, 2)]
    o = origin.matrix()[:3, 3]
    assert np.allclose(g.slot_pose(1)[:3, 3], o)
    assert np.allclose(g.slot_pose(3)[:3, 3], o + [0.2, 0, 0])
    assert np.allclose(g.slot_pose(4)[:3, 3], o + [0, 0.12, 0])
    assert np.allclose(g.slot_pose(12)[:3, 3], o + [0.2, 0.12, 0.05])


# -- runs -------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def pool():
    p = PlannerPool()
    yield p
    p.close()


def few_parts(n_a: int, n_b: int):
    base = load_scene("bin_parts")
    for t in base.object_types:  # fitted once, not inside a plan's time budget
        fit_shape(t.name, 0, t.shape, np.eye(4))
    spawn = base.spawns[0]
    counts = {"part_a": n_a, "part_b": n_b}
    objs = [c.model_copy(update={"count": counts[c.type]}) for c in spawn.objects]
    return base.model_copy(update={"spawns": [spawn.model_copy(update={"objects": objs})]})


def run(prog: dict, pool: PlannerPool, *, preplan: bool, scene) -> tuple[dict, Run]:
    r = compile_program(prog)
    assert r.ok, [str(d) for d in r.diagnostics]

    class Interp(PlanningInterpreter):
        def __init__(self, *a, **kw):
            super().__init__(*a, **{"pool": pool, "time_budget_s": 60.0, **kw})

    async def go():
        the_run = Run(r.program, scene=scene, time_scale=0.0, preplan=preplan,
                      interpreter_cls=Interp, max_steps=5_000)
        await the_run.start()
        return await the_run.wait(), the_run

    return asyncio.run(go())


@pytest.mark.parametrize("preplan", [True, False], ids=["preplan", "no-preplan"])
def test_a_loop_of_picks_fills_distinct_slots_without_a_counter(pool, preplan):
    picks = 4
    result, the_run = run(program(TRAY, picks), pool, preplan=preplan, scene=few_parts(3, 3))
    assert result["status"] == "finished", result["error"]
    assert result["objects"]["placed"] == picks
    state = result["variables"]["tray_state"]
    assert [t["slot"] for t in state["taken"]] == [1, 2, 3, 4]
    assert [(t["row"], t["column"]) for t in state["taken"]] == [(1, 1), (1, 2), (1, 3), (2, 1)]
    assert state["free"] == 2 and state["slots"] == 6
    # the parts really lie in those slots of the simulated world, each on the tray
    cell = load_cell("ur5_bin")
    T_tray = cell.frames()["tray"].matrix()
    placed = {o["id"]: o for o in the_run.world.snapshot()["objects"] if o["placed"]}
    assert len(placed) == picks
    for t in state["taken"]:
        (oid,) = t["objects"]
        p = np.asarray(placed[oid]["pose"]["position"])
        slot = np.asarray(t["pose"]["position"])
        assert np.linalg.norm(p[:2] - slot[:2]) < 0.01, (oid, p, slot)
        in_tray = np.linalg.inv(T_tray) @ np.append(p, 1.0)
        assert abs(in_tray[0]) < 0.2 and abs(in_tray[1]) < 0.15
        assert 0.05 < in_tray[2] < 0.05 + 0.03, in_tray  # resting on the tray's top
    xy = [tuple(np.round(np.asarray(placed[t["objects"][0]]["pose"]["position"][:2]), 2))
          for t in state["taken"]]
    assert len(set(xy)) == picks
    plans = result["plans"]
    assert len(plans) == picks and all(p["result"] == "ok" for p in plans)
    if preplan:
        # the invocations after the first were planned ahead, for the next slot, and used
        ahead = [p for p in plans[1:] if p["preplanned"]]
        assert ahead and all(p["hit"] for p in ahead), plans
    else:
        assert not any(p["preplanned"] for p in plans)


def test_another_arm_tool_and_part_fill_a_grid_on_its_table(pool):
    """The pattern holds for any cell: a Panda (7 joints, numeric IK) with its parallel-jaw
    hand takes pegs (cylinders) from its tray and stands them in a 2 × 2 grid on the table,
    given in the table's frame (origin on its top face)."""
    grid = {"name": "grid", "origin": {"position": [0.0, 0.25, 0.02], "orientation": [1, 0, 0, 0],
                                       "frame": "table"},
            "rows": 2, "columns": 2, "pitch_x": 0.08, "pitch_y": 0.08}
    prog = program(grid, 3)
    prog["cell"] = "panda_table"
    base = load_scene("tray_pegs")
    spawn = base.spawns[0]
    objs = [c.model_copy(update={"count": 3}) for c in spawn.objects]
    scene = base.model_copy(update={"spawns": [spawn.model_copy(update={"objects": objs})]})
    result, the_run = run(prog, pool, preplan=True, scene=scene)
    assert result["status"] == "finished", result["error"]
    assert result["objects"] == {"picked": 3, "placed": 3}
    state = result["variables"]["grid_state"]
    assert [(t["row"], t["column"]) for t in state["taken"]] == [(1, 1), (1, 2), (2, 1)]
    assert state["free"] == 1
    T_table = load_cell("panda_table").frames()["table"].matrix()
    placed = {o["id"]: o for o in the_run.world.snapshot()["objects"] if o["placed"]}
    for t in state["taken"]:
        (oid,) = t["objects"]
        p = np.asarray(placed[oid]["pose"]["position"])
        assert np.linalg.norm(p[:2] - np.asarray(t["pose"]["position"][:2])) < 0.01, (oid, p)
        on_table = np.linalg.inv(T_table) @ np.append(p, 1.0)
        assert on_table[2] == pytest.approx(0.02 + 0.03, abs=0.005)  # standing on the table top


def test_a_full_pattern_fails_naming_the_node_and_the_pattern(pool):
    small = {**TRAY, "rows": 1, "columns": 2}
    result, _ = run(program(small, 3), pool, preplan=True, scene=few_parts(2, 2))
    assert result["status"] == "failed"
    assert result["objects"]["placed"] == 2
    err = result["error"]
    assert err["code"] == "E_UNHANDLED_EXCEPTION" and err["node"] == "pp", err
    last = result["plans"][-1]
    assert last["failure"]["node"] == "put" and last["failure"]["constraint"] == "no_slot"
    assert "pattern 'tray' is full: all 2 slots are taken" in last["failure"]["message"]
    assert "'put'" in last["failure"]["message"]
    assert math.isclose(result["variables"]["tray_state"]["free"], 0)


def test_the_slots_taken_are_a_plan_input_read_from_the_pattern_variable():
    from interpreter.planning import plan_state, state_updates
    from interpreter.variables import initial_variables

    cell = load_cell("ur5_bin")
    v = initial_variables(cell, {}, jps=list(cell.robot.home))
    assert plan_state(v, cell, set(), {"tray"}).patterns == {}  # unset: an empty pattern
    taken = {"pattern": "tray", "rows": 2, "columns": 3, "layers": 1, "slots": 6, "free": 5,
             "taken": [{"slot": 1, "row": 1, "column": 1, "layer": 1, "objects": ["a"],
                        "pose": {"position": [0, 0, 0], "orientation": [1, 0, 0, 0]}}]}
    v["tray_state"] = taken
    st = plan_state(v, cell, set(), {"tray"})
    assert st.patterns == {"tray": taken}
    assert state_updates(st)["tray_state"] == taken
    v["tray_state"] = None  # set to null by the program: the pattern starts again
    assert plan_state(v, cell, set(), {"tray"}).patterns == {}


def test_a_pattern_variable_that_holds_something_else_fails_the_plan_naming_it(pool):
    prog = program(TRAY, 1)
    main = prog["routines"][0]
    main["nodes"].append({"id": "spoil", "type": "SetVariable",
                          "params": {"var": "tray_state", "value": "5"}})
    for e in main["edges"]:
        if e["from"] == "rep" and e["port"] == "body":
            e["to"] = "spoil"
    main["edges"].append({"from": "spoil", "port": "next", "to": "pp"})
    result, _ = run(prog, pool, preplan=False, scene=few_parts(1, 0))
    assert result["status"] == "failed" and result["objects"]["placed"] == 0
    failure = result["plans"][-1]["failure"]
    assert failure["node"] == "put" and failure["constraint"] == "bad_input", failure
    assert "tray_state: expected a pattern state (a dict), got int" in failure["message"]
