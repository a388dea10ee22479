"""The planner's state from the program's variables: one object, one place."""

from __future__ import annotations

from interpreter.planning import plan_state
from interpreter.variables import perception_var
from planner.cell import load_cell
from planner.solve.backend import RealBackend

BOX = {"type": "box", "half_extents": [0.05, 0.05, 0.05]}


def _obj(oid: str, x: float) -> dict:
    return {"id": oid, "type": "part_a", "shape": BOX,
            "pose": {"position": [x, 0.5, 0.1], "orientation": [1, 0, 0, 0]}, "grasps": []}


def test_a_placed_object_seen_again_is_where_the_camera_sees_it_and_held_ones_stay_held():
    moved = _obj("a", 0.3)            # placed at x = -0.2, then carried on by a belt
    held = {**_obj("h", 0.0), "tool": 0, "T_tcp_obj": [[1, 0, 0, 0], [0, 1, 0, 0],
                                                         [0, 0, 1, 0.05], [0, 0, 0, 1]]}
    variables = {
        "jps": [0.0, -1.57, 1.57, -1.57, -1.57, 0.0], "active_tool": 0,
        "picked_objects": [held], "placed_objects": [_obj("a", -0.2), _obj("b", -0.4)],
        perception_var("camera"): {"frame": "world", "objects": [moved, _obj("h", 0.0),
                                                                  _obj("c", 0.1)]},
    }
    st = plan_state(variables, load_cell("ur5_bin"), {"camera"})
    assert [o["id"] for o in st.perception["camera"]["objects"]] == ["a", "c"]
    assert [o["id"] for o in st.placed] == ["b"]
    assert [o["id"] for o in st.picked] == ["h"]
    # the collision world of that state has each object once (it refused duplicates before)
    ids = [o["id"] for o in st.perception["camera"]["objects"]] + [o["id"] for o in st.placed]
    assert len(ids) == len(set(ids))


def test_the_world_of_such_a_state_is_built(ur5):
    moved = _obj("a", 0.3)
    variables = {"jps": list(ur5.home), "active_tool": 0, "picked_objects": [],
                 "placed_objects": [_obj("a", -0.2)],
                 perception_var("camera"): {"frame": "world", "objects": [moved]}}
    st = plan_state(variables, load_cell("ur5_bin"), {"camera"})
    world = RealBackend(ur5).world_for(st)
    assert world is not None
