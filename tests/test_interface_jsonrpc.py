"""JSON-RPC 2.0 spec behaviour and per-method validation, over a real websocket on 127.0.0.1."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import pytest
from interface_service import EYE, RunningInterface
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect


@pytest.fixture(scope="module")
def iface() -> Iterator[RunningInterface]:
    ri = RunningInterface(max_message_bytes=64 * 1024)
    yield ri
    ri.close()


@pytest.fixture
def ws(iface: RunningInterface) -> Iterator[ClientConnection]:
    with connect(iface.ws_url + "/") as c:
        yield c


def rpc(ws: ClientConnection, raw: str | dict[str, Any] | list[Any], timeout: float = 5.0) -> Any:
    ws.send(raw if isinstance(raw, str) else json.dumps(raw))
    return json.loads(ws.recv(timeout=timeout))


def call(ws: ClientConnection, method: str, params: Any = None, rid: Any = 1) -> dict[str, Any]:
    msg: dict[str, Any] = {"jsonrpc": "2.0", "id": rid, "method": method}
    if params is not None:
        msg["params"] = params
    reply: dict[str, Any] = rpc(ws, msg)
    return reply


def test_get_state_result(ws: ClientConnection) -> None:
    r = call(ws, "get_state")
    assert r["jsonrpc"] == "2.0" and r["id"] == 1
    res = r["result"]
    assert len(res["q"]) == 7 and len(res["O_T_EE"]) == 16 and res["mode"] == "idle"


def test_parse_error(ws: ClientConnection) -> None:
    r = rpc(ws, '{"jsonrpc": "2.0", "method": "get_state", "id": 1')
    assert r["error"]["code"] == -32700 and r["id"] is None


def test_nan_literal_is_a_parse_error(ws: ClientConnection) -> None:
    r = rpc(ws, '{"jsonrpc":"2.0","id":1,"method":"grasp","params":{"width":NaN,"speed":0.1,"force":5}}')
    assert r["error"]["code"] == -32700 and "NaN" in r["error"]["message"]


@pytest.mark.parametrize(
    "raw",
    [
        "1",
        '"get_state"',
        '{"method": "get_state", "id": 1}',
        '{"jsonrpc": "1.0", "method": "get_state", "id": 1}',
        '{"jsonrpc": "2.0", "method": 5, "id": 1}',
        '{"jsonrpc": "2.0", "method": "get_state", "params": 3, "id": 1}',
        '{"jsonrpc": "2.0", "method": "get_state", "id": {"a": 1}}',
        '{"jsonrpc": "2.0", "method": "get_state", "id": 1, "extra": true}',
        "[]",
    ],
)
def test_invalid_request(ws: ClientConnection, raw: str) -> None:
    assert rpc(ws, raw)["error"]["code"] == -32600


def test_unknown_method_lists_valid(ws: ClientConnection) -> None:
    r = call(ws, "__import__('os').system('true')")
    assert r["error"]["code"] == -32601
    assert "get_state" in r["error"]["data"]["valid"]


def test_by_position_refused_clearly(ws: ClientConnection) -> None:
    r = call(ws, "wait_for_task", ["abc"])
    assert r["error"]["code"] == -32602 and "by name" in r["error"]["message"]
    assert call(ws, "get_state", [])["result"]["mode"] == "idle"  # empty array = no params


def test_notification_gets_no_response(ws: ClientConnection) -> None:
    ws.send(json.dumps({"jsonrpc": "2.0", "method": "get_state"}))
    ws.send(json.dumps({"jsonrpc": "2.0", "method": "no_such_method"}))
    assert call(ws, "list_objects", rid="after")["id"] == "after"  # the next reply is ours


def test_batch(ws: ClientConnection) -> None:
    batch = [
        {"jsonrpc": "2.0", "id": 1, "method": "get_state"},
        {"jsonrpc": "2.0", "method": "get_state"},  # notification: no entry
        {"jsonrpc": "2.0", "id": 2, "method": "nope"},
        {"jsonrpc": "2.0", "id": 3, "method": "grasp", "params": {"width": "wide"}},
        7,
    ]
    replies = rpc(ws, batch)
    assert isinstance(replies, list) and len(replies) == 4
    by_id = {r["id"]: r for r in replies if r["id"] is not None}
    assert "result" in by_id[1]
    assert by_id[2]["error"]["code"] == -32601
    assert by_id[3]["error"]["code"] == -32602
    assert next(r for r in replies if r["id"] is None)["error"]["code"] == -32600


def test_batch_of_notifications_gets_nothing(ws: ClientConnection) -> None:
    ws.send(json.dumps([{"jsonrpc": "2.0", "method": "get_state"}] * 3))
    assert call(ws, "get_state", rid=9)["id"] == 9


POSE = list(EYE)
BAD_POSE = [*EYE[:15], 2.0]
ROT_BAD = [2.0, *EYE[1:]]
BAD_INPUTS: list[tuple[str, dict[str, Any], str, str]] = [
    ("get_state", {"verbose": True}, "verbose", "unknown parameter"),
    ("start_task", {}, "skills", "required"),
    ("start_task", {"skills": []}, "skills", "1..64"),
    ("start_task", {"skills": "insertion"}, "skills", "array"),
    ("start_task", {"skills": [{"objects": {}}]}, "skills[0].skill", "required"),
    ("start_task", {"skills": [{"skill": "insertion", "speed": 1}]}, "skills[0].speed", "unknown"),
    ("start_task", {"skills": [{"skill": "dance"}]}, "skills[0].skill", "unknown skill"),
    (
        "start_task",
        {"skills": [{"skill": "move", "objects": {"Goal": "nowhere"}}]},
        "skills[0].objects.Goal",
        "",
    ),
    (
        "start_task",
        {"skills": [{"skill": "move", "parameters": {"speed": 99}}]},
        "skills[0].parameters.speed",
        "",
    ),
    (
        "start_task",
        {"skills": [{"skill": "move", "parameters": {"warp": 1}}]},
        "skills[0].parameters.warp",
        "",
    ),
    ("start_task", {"skills": [{"skill": "move"}], "queue": "yes"}, "queue", "true or false"),
    ("start_task", {"skills": [{"skill": "move", "parameters": {"x": 1e999}}]}, "", ""),
    ("wait_for_task", {}, "task_uuid", "required"),
    ("wait_for_task", {"task_uuid": 5}, "task_uuid", "string"),
    ("wait_for_task", {"task_uuid": "x", "timeout": -1}, "timeout", "range"),
    ("wait_for_task", {"task_uuid": "unknown-task"}, "task_uuid", "unknown task"),
    ("stop_task", {"empty_queue": 1}, "empty_queue", "true or false"),
    ("set_object", {"object": "a"}, "O_T_OB", "required"),
    ("set_object", {"object": "a", "O_T_OB": POSE[:12]}, "O_T_OB", "16"),
    ("set_object", {"object": "a", "O_T_OB": BAD_POSE}, "O_T_OB", "last row"),
    ("set_object", {"object": "a", "O_T_OB": ROT_BAD}, "O_T_OB", "orthonormal"),
    ("set_object", {"object": "a", "O_T_OB": ["1"] * 16}, "O_T_OB", "16 numbers"),
    ("set_object", {"object": "", "O_T_OB": POSE}, "object", "1..128"),
    ("get_object", {"object": "ghost"}, "object", "unknown object"),
    ("get_object", {"object": ["hole"]}, "object", "string"),
    ("grasp", {"width": 0.01, "speed": 0.1}, "force", "required"),
    ("grasp", {"width": -0.01, "speed": 0.1, "force": 10}, "width", "range"),
    ("grasp", {"width": 0.01, "speed": 0, "force": 10}, "speed", "range"),
    ("grasp", {"width": 0.01, "speed": 0.1, "force": 1000}, "force", "range"),
    ("grasp", {"width": True, "speed": 0.1, "force": 10}, "width", "number"),
    ("move_gripper", {"width": 0.02, "speed": 0.1, "force": 3}, "force", "unknown parameter"),
    ("reset_scene", {"seed": 1.5}, "seed", "integer"),
    ("reset_scene", {"overrides": [1]}, "overrides", "object"),
    ("subscribe_telemetry", {"host": "127.0.0.1", "port": 70000}, "port", "range"),
    ("subscribe_telemetry", {"host": "127.0.0.1", "port": 9, "rate": 5000}, "rate", "range"),
    (
        "subscribe_telemetry",
        {"host": "127.0.0.1", "port": 9, "fields": ["q", "secret"]},
        "fields[1]",
        "one of",
    ),
    ("subscribe_telemetry", {"host": "127.0.0.1", "port": 9, "encoding": "xml"}, "encoding", "one of"),
    ("subscribe_telemetry", {"host": "no-such-host.invalid", "port": 9}, "host", "resolve"),
    ("unsubscribe_telemetry", {}, "subscription", "required"),
]


@pytest.mark.parametrize(("method", "params", "field", "text"), BAD_INPUTS)
def test_bad_inputs_name_the_field(
    ws: ClientConnection, method: str, params: dict[str, Any], field: str, text: str
) -> None:
    r = call(ws, method, params)
    err = r.get("error")
    assert err is not None, r
    assert err["code"] in (-32602, -32001, -32700), err
    if err["code"] != -32700:
        assert err["data"]["field"] == field, err
        assert text in err["message"], err
    # the server keeps serving on the same connection
    assert call(ws, "get_state", rid=2)["result"]["mode"] in ("idle", "executing")


def test_valid_ranges_in_error_data(ws: ClientConnection) -> None:
    err = call(ws, "grasp", {"width": 0.5, "speed": 0.1, "force": 10})["error"]
    assert err["data"]["valid"]["max"] == 0.1 and err["data"]["valid"]["unit"] == "m"
    err = call(ws, "get_object", {"object": "ghost"})["error"]
    assert "hole" in err["data"]["valid"]


def test_methods_roundtrip(ws: ClientConnection) -> None:
    assert (
        call(ws, "set_object", {"object": "peg", "O_T_OB": POSE, "grasp_width": 0.01})["result"]["object"]
        == "peg"
    )
    assert call(ws, "get_object", {"object": "peg"})["result"]["grasp_width"] == 0.01
    assert call(ws, "teach_object", {"object": "here", "teach_width": True})["result"]["object"] == "here"
    assert len(call(ws, "list_objects")["result"]["objects"]) >= 3
    assert call(ws, "grasp", {"width": 0.01, "speed": 0.1, "force": 20, "epsilon_outer": 1})["result"][
        "success"
    ]
    assert call(ws, "move_gripper", {"width": 0.05, "speed": 0.1})["result"]["width"] == 0.05
    for m in ("home_gripper", "release_object", "get_scene", "clear_error", "list_skills"):
        assert "result" in call(ws, m), m
    assert call(ws, "lock_brakes")["result"]["locked"] is True
    assert call(ws, "unlock_brakes")["result"]["locked"] is False
    assert call(ws, "reset_scene", {"seed": 3, "overrides": {"clearance": 0.0005}})["result"]["seed"] == 3


def test_task_lifecycle_and_concurrent_calls(ws: ClientConnection) -> None:
    skills = [{"skill": "insertion", "objects": {"Container": "hole"}, "parameters": {"duration": 0.4}}]
    uuid = call(ws, "start_task", {"skills": skills})["result"]["task_uuid"]
    # wait_for_task blocks for 0.4 s on this connection; other calls still answer meanwhile
    ws.send(
        json.dumps({"jsonrpc": "2.0", "id": "wait", "method": "wait_for_task", "params": {"task_uuid": uuid}})
    )
    ws.send(json.dumps({"jsonrpc": "2.0", "id": "state", "method": "get_state"}))
    first = json.loads(ws.recv(timeout=5))
    assert first["id"] == "state" and first["result"]["mode"] == "executing"
    done = json.loads(ws.recv(timeout=5))
    assert done["id"] == "wait" and done["result"]["state"] == "succeeded"
    r = call(ws, "wait_for_task", {"task_uuid": uuid, "timeout": 0})
    assert r["result"]["success"] is True


def test_oversize_message_refused(iface: RunningInterface) -> None:
    with connect(iface.ws_url + "/", max_size=None) as c:
        c.send(json.dumps({"jsonrpc": "2.0", "id": 1, "method": "get_state", "params": {"x": "a" * 100_000}}))
        with pytest.raises(ConnectionClosed) as info:
            c.recv(timeout=5)
        assert info.value.rcvd is not None and info.value.rcvd.code == 1009
    with connect(iface.ws_url + "/") as c:  # and the server still serves
        assert call(c, "get_state")["result"]["mode"] == "idle"


def test_deep_nesting_and_huge_numbers_are_parse_errors(ws: ClientConnection) -> None:
    assert rpc(ws, "[" * 30000 + "]" * 30000)["error"]["code"] in (-32700, -32600)
    big = '{"jsonrpc":"2.0","id":1,"method":"reset_scene","params":{"seed":' + "9" * 5000 + "}}"
    assert rpc(ws, big)["error"]["code"] == -32700


def test_unknown_path_refused(iface: RunningInterface) -> None:
    from websockets.exceptions import InvalidStatus

    with pytest.raises(InvalidStatus) as info, connect(iface.ws_url + "/admin"):
        pass
    assert info.value.response.status_code == 404
