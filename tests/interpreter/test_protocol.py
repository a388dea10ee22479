"""The service protocol's message models and parsers."""

import json

import pytest

from interpreter.protocol import (
    ERROR_CODES,
    MAX_FRAME_BYTES,
    FrameError,
    PerceptionResult,
    Progress,
    Request,
    Response,
    Trajectory,
    dumps,
    error_response,
    parse_request,
    parse_server_frame,
)


def test_request_round_trip():
    r = Request(id="a1", service="robot", method="get_joints", params={"x": 1})
    back = parse_request(dumps(r))
    assert back == r
    assert set(json.loads(dumps(r))) == {"id", "service", "method", "params", "ts"}


def test_contract_error_codes_exist():
    for code in ("bad_message", "unknown_service", "unknown_method", "bad_params", "refused",
                 "internal", "timeout", "disconnected"):
        assert code in ERROR_CODES


def test_response_needs_exactly_one_of_result_and_error():
    with pytest.raises(ValueError):
        Response(id="1")
    with pytest.raises(ValueError):
        Response.model_validate({"id": "1", "result": {}, "error": {"code": "internal", "message": "x"}})
    with pytest.raises(ValueError):
        Response.model_validate({"id": "1", "error": {"code": "no_such_code", "message": "x"}})


def test_error_response_keeps_a_null_id():
    d = json.loads(dumps(error_response(None, "bad_message", "not JSON")))
    assert d["id"] is None and d["error"]["code"] == "bad_message" and "result" not in d


@pytest.mark.parametrize("text, needle", [
    ("{not json", "not valid JSON"),
    ("[1, 2]", "JSON object"),
    ('{"id": "1", "method": "m"}', "service"),
    ('{"id": "1", "service": "s"}', "method"),
    ('{"service": "s", "method": "m"}', "id"),
    ('{"id": "1", "service": "s", "method": "m", "params": [1]}', "params"),
    ('{"id": "1", "service": "s", "method": "m", "extra": 1}', "extra"),
])
def test_bad_requests_name_what_is_wrong(text, needle):
    with pytest.raises(FrameError) as e:
        parse_request(text)
    assert needle in str(e.value)


def test_bad_request_keeps_the_id_when_it_is_readable():
    with pytest.raises(FrameError) as e:
        parse_request('{"id": "r7", "service": "s"}')
    assert e.value.request_id == "r7"
    with pytest.raises(FrameError) as e:
        parse_request('{"id": "r8", "service": "s", "method": ')
    assert e.value.request_id == "r8"


def test_binary_and_oversized_frames_are_refused():
    with pytest.raises(FrameError, match="binary"):
        parse_request(b"{}")
    big = json.dumps({"id": "big", "service": "s", "method": "m", "params": {"x": "a" * MAX_FRAME_BYTES}})
    with pytest.raises(FrameError, match="limit") as e:
        parse_request(big)
    assert e.value.request_id == "big"


def test_server_frames_are_responses_or_progress():
    assert isinstance(parse_server_frame('{"id": "1", "ts": 0, "progress": {"f": 0.5}}'), Progress)
    r = parse_server_frame('{"id": "1", "ts": 0, "result": {"ok": true}}')
    assert isinstance(r, Response) and r.result == {"ok": True}
    with pytest.raises(FrameError):
        parse_server_frame('{"id": "1", "ts": 0}')
    with pytest.raises(FrameError):
        parse_server_frame("garbage")


def test_trajectory_and_perception_formats():
    t = Trajectory.model_validate({"joint_names": ["a"], "points": [
        {"t": 0.0, "positions": [0.0], "velocities": [0.0], "accelerations": [0.0]},
        {"t": 1.5, "positions": [1.0]}]})
    assert t.duration == 1.5
    with pytest.raises(ValueError):
        Trajectory.model_validate({"joint_names": ["a"], "points": []})
    p = PerceptionResult.model_validate({"frame": "world", "timestamp": 1.0, "objects": [{
        "id": "part_a_3", "type": "part_a", "dimensions": [0.1, 0.1, 0.05],
        "shape": {"type": "box", "half_extents": [0.05, 0.05, 0.025]},
        "pose": {"position": [0, 0, 0], "orientation": [1, 0, 0, 0]},
        "symmetry": {"axis": "z", "order": 4}, "mass": 0.2,
        "grasps": [{"id": "g0", "tool": "suction", "pose": {"position": [0, 0, 0.025],
                    "orientation": [0, 1, 0, 0]}, "symmetry": 4}], "meta": {}}]})
    assert p.objects[0].grasps[0].symmetry == 4
    with pytest.raises(ValueError):
        PerceptionResult.model_validate({"frame": "camera", "timestamp": 1.0})


def test_event_frames_parse_and_stop_events_are_named():
    from interpreter.protocol import STOP_EVENTS, Event

    ev = parse_server_frame('{"event": "protective_stop", "service": "robot", "ts": 0, '
                            '"reason": "light curtain"}')
    assert isinstance(ev, Event) and ev.reason == "light curtain"
    assert ev.event in STOP_EVENTS and "protective_stop_cleared" not in STOP_EVENTS
    with pytest.raises(FrameError):
        parse_server_frame('{"event": "coffee_break", "service": "robot"}')
    assert "incomplete" in ERROR_CODES
