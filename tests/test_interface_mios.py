"""The MIOS wire format at /mios/core, driven the way the public MIOS Python client drives it
(one websocket connection per call, ``{"method", "request"}``, GenericTask context layout)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import pytest
from interface_service import RunningInterface
from websockets.sync.client import connect


@pytest.fixture(scope="module")
def iface() -> Iterator[RunningInterface]:
    ri = RunningInterface()
    yield ri
    ri.close()


def call_method(iface: RunningInterface, method: str, payload: Any = None) -> Any:
    """Like MIOS's ws_client.call_method: a fresh connection to /mios/core per call."""
    with connect(iface.ws_url + "/mios/core") as ws:
        ws.send(json.dumps({"method": method, "request": payload}))
        return json.loads(ws.recv(timeout=10))


def start_task(iface: RunningInterface, task: str, parameters: Any, queue: bool = False) -> Any:
    return call_method(iface, "start_task", {"task": task, "parameters": parameters, "queue": queue})


def generic_task(skills: list[tuple[str, str, dict[str, Any]]], queue: bool = False) -> dict[str, Any]:
    return {
        "parameters": {
            "skill_names": [s[0] for s in skills],
            "skill_types": [s[1] for s in skills],
            "as_queue": queue,
        },
        "skills": {s[0]: s[2] for s in skills},
    }


def test_generic_task_runs_with_aliases(iface: RunningInterface) -> None:
    insertion_ctx = {
        "skill": {
            "objects": {"Container": "hole", "Approach": "hole_approach", "Insertable": "peg"},
            "time_max": 7,
            "p0": {"DeltaX": [0, 0, 0, 0, 0, 0]},
            "p2": {"f_push": 5.0},
        },
        "control": {"control_mode": 0},
        "user": {"env_X": [0.01] * 6},
    }
    move_ctx = {
        "skill": {"objects": {"GoalPose": "hole_approach"}, "speed": 0.2},
        "control": {"control_mode": 0},
    }
    params = generic_task(
        [("approach", "MoveToPoseCart", move_ctx), ("insertion", "Insertion", insertion_ctx)]
    )
    r = start_task(iface, "GenericTask", params)
    assert r["result"]["result"] is True and r["result"]["error"] == ""
    uuid = r["result"]["task_uuid"]
    ignored = r["result"]["ignored"]
    assert "parameters.skills.insertion.control" in ignored
    assert "parameters.skills.insertion.skill.objects.Insertable" in ignored
    assert "parameters.skills.insertion.skill.p2.f_push" not in ignored  # became parameter f_push
    task = iface.service.tasks[uuid]
    assert [s["skill"] for s in task["skills"]] == ["move", "insertion"]
    assert task["skills"][0]["objects"] == {"Goal": "hole_approach"}
    assert task["skills"][1]["parameters"] == {"f_push": 5.0}

    done = call_method(iface, "wait_for_task", {"task_uuid": uuid})
    tr = done["result"]["task_result"]
    assert done["result"]["result"] is True and tr["success"] is True
    assert set(tr["skill_results"]) == {"approach", "insertion"}
    assert "time" in tr["skill_results"]["insertion"]["cost"]


def test_stop_task_with_mios_flags(iface: RunningInterface) -> None:
    params = generic_task(
        [("m", "MoveToPoseJoint", {"skill": {"objects": {"goal_pose": "hole"}, "duration": 5}})]
    )
    uuid = start_task(iface, "GenericTask", params)["result"]["task_uuid"]
    r = call_method(iface, "stop_task", {"raise_exception": False, "recover": False, "empty_queue": False})
    assert r["result"]["stopped"] is True
    assert (
        call_method(iface, "wait_for_task", {"task_uuid": uuid})["result"]["task_result"]["state"]
        == "stopped"
    )


def test_gripper_teach_and_state_calls(iface: RunningInterface) -> None:
    assert call_method(iface, "grasp", {"width": 0, "speed": 1, "force": 100})["result"]["success"]
    assert (
        call_method(iface, "teach_object", {"object": "taught", "teach_width": True})["result"]["result"]
        is True
    )
    width = call_method(iface, "get_state")["result"]["gripper_width"]
    r = call_method(iface, "move_gripper", {"speed": 1, "force": 100, "width": width + 0.005})
    assert r["result"]["width"] == pytest.approx(0.005)
    state = call_method(iface, "get_state")["result"]
    assert state["current_task"] == "IdleTask" and len(state["q"]) == 7


def test_errors_are_result_null_with_a_message(iface: RunningInterface) -> None:
    r = call_method(iface, "grasp", {"width": 0.5, "speed": 1, "force": 100})
    assert r["result"] is None and "width" in r["error"] and "valid" in r["error"]
    r = start_task(iface, "FancyTask", {})
    assert r["result"] is None and "GenericTask" in r["error"]
    r = start_task(iface, "GenericTask", generic_task([("x", "Teleport", {"skill": {}})]))
    assert r["result"] is None and "unknown skill" in r["error"]
    r = call_method(iface, "no_such_method")
    assert r["result"] is None and "method not found" in r["error"]
    with connect(iface.ws_url + "/mios/core") as ws:
        ws.send("{not json")
        assert json.loads(ws.recv(timeout=5))["error"].startswith("parse error")
        ws.send(json.dumps({"method": "get_state", "request": None}))
        assert json.loads(ws.recv(timeout=5))["result"]["mode"] == "idle"


def test_native_skills_pass_through(iface: RunningInterface) -> None:
    r = call_method(iface, "start_task", {"skills": [{"skill": "move", "objects": {"Goal": "hole"}}]})
    uuid = r["result"]["task_uuid"]
    assert call_method(iface, "wait_for_task", {"task_uuid": uuid, "timeout": 5})["result"]["success"]
