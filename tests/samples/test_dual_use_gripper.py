"""Dual-use gripper: the planner picks the tool per object; the matching output is switched."""

import pytest

from tests.samples.helpers import run_sample, warm_sphere_cache

SCENE = "bin_mixed"
TOOL_OF = {"plate": 0, "peg": 1}  # suction (DO1) holds plates, the jaw (DO2) holds pegs
PORT_OF = {0: 1, 1: 2}


@pytest.fixture(scope="module", autouse=True)
def _warm():
    warm_sphere_cache(SCENE)


@pytest.mark.parametrize("preplan", [False, True], ids=["no_preplan", "preplan"])
def test_each_object_is_picked_with_the_only_tool_that_holds_it(pool, preplan):
    o = run_sample("dual_use_gripper", preplan=preplan, scene=SCENE, pool=pool)
    assert o.result["status"] == "finished", o.result["error"]
    assert o.result["variables"] == {"plates": 5, "pegs": 8}
    picks = []
    for _, steps in o.plans:
        d = dict(steps)
        option = d["which"].option
        pick = d[f"{option}_reach"]
        assert len(pick.objects) == 1
        picks.append((pick.objects[0], option, pick.tool, pick.outputs))
    assert len(picks) == 13
    for oid, option, tool, outputs in picks:
        kind = oid.rsplit("_", 1)[0]
        assert tool == TOOL_OF[kind] and option == ("suction" if tool == 0 else "jaw")
        assert outputs == [PORT_OF[tool]]
    # the simulated gripper: each object was held through its tool's output, and only it
    on = [(port, att) for port, value, att, _ in o.outputs if value]
    assert [a for _, a in on] == [[p[0]] for p in picks]
    for (port, _held), (oid, _, tool, _) in zip(on, picks, strict=True):
        assert port == PORT_OF[tool], (oid, port)
    released = sorted(i for port, value, _, rel in o.outputs if not value for i in rel)
    assert released == sorted(p[0] for p in picks)
    print(f"\ndual-use gripper ({'pre-planning' if preplan else 'no pre-planning'}): "
          f"5 plates by suction (DO1), 8 pegs by the jaw (DO2), "
          f"{o.result['robot']['motion_s']:.1f} s of robot motion")
