"""gRPC: generated client against mios.v1.Agent on a real port, Call, StreamState, reflection."""

from __future__ import annotations

import json
from collections.abc import Iterator

import grpc
import pytest
from grpc_reflection.v1alpha import reflection_pb2, reflection_pb2_grpc
from interface_service import RunningInterface

from mios.interface.pb import agent_pb2, agent_pb2_grpc


@pytest.fixture(scope="module")
def iface() -> Iterator[RunningInterface]:
    ri = RunningInterface()
    yield ri
    ri.close()


@pytest.fixture
def stub(iface: RunningInterface) -> Iterator[agent_pb2_grpc.AgentStub]:
    with grpc.insecure_channel(iface.grpc_target) as ch:
        yield agent_pb2_grpc.AgentStub(ch)


def test_get_state(stub: agent_pb2_grpc.AgentStub) -> None:
    s = stub.GetState(agent_pb2.GetStateRequest(), timeout=5)
    assert len(s.q) == 7 and len(s.O_T_EE) == 16 and s.mode == "idle" and s.task_uuid == ""


def test_task_via_typed_rpcs(stub: agent_pb2_grpc.AgentStub) -> None:
    skill = agent_pb2.SkillSpec(
        skill="insertion",
        name="ins",
        objects={"Container": "hole", "Approach": "hole_approach"},
        parameters_json=json.dumps({"duration": 0.1, "f_push": 4}),
    )
    uuid = stub.StartTask(agent_pb2.StartTaskRequest(skills=[skill]), timeout=5).task_uuid
    r = stub.WaitForTask(agent_pb2.WaitForTaskRequest(task_uuid=uuid, timeout=5), timeout=10)
    assert r.success and r.state == "succeeded" and "time" in r.cost
    assert json.loads(r.result_json)["skills"][0]["name"] == "ins"
    assert stub.StopTask(agent_pb2.StopTaskRequest(), timeout=5).stopped is False


def test_typed_errors_carry_status_and_details(stub: agent_pb2_grpc.AgentStub) -> None:
    bad = agent_pb2.SkillSpec(skill="insertion", parameters_json=json.dumps({"f_push": 99}))
    with pytest.raises(grpc.RpcError) as info:
        stub.StartTask(agent_pb2.StartTaskRequest(skills=[bad]), timeout=5)
    err = info.value
    assert err.code() == grpc.StatusCode.INVALID_ARGUMENT  # type: ignore[attr-defined]
    assert "skills[0].parameters.f_push" in err.details()  # type: ignore[attr-defined]
    meta = dict(err.trailing_metadata())  # type: ignore[attr-defined]
    assert json.loads(meta["mios-error"])["data"]["field"] == "skills[0].parameters.f_push"
    with pytest.raises(grpc.RpcError) as info:
        stub.WaitForTask(agent_pb2.WaitForTaskRequest(task_uuid="nope"), timeout=5)
    assert info.value.code() == grpc.StatusCode.FAILED_PRECONDITION  # type: ignore[attr-defined]
    with pytest.raises(grpc.RpcError) as info:
        stub.StartTask(
            agent_pb2.StartTaskRequest(skills=[agent_pb2.SkillSpec(skill="move", parameters_json="{")])
        )
    assert info.value.code() == grpc.StatusCode.INVALID_ARGUMENT  # type: ignore[attr-defined]


def test_call_serves_the_whole_table(stub: agent_pb2_grpc.AgentStub) -> None:
    r = stub.Call(agent_pb2.CallRequest(method="list_skills"), timeout=5)
    assert "insertion" in {s["skill"] for s in json.loads(r.result_json)["skills"]}
    r = stub.Call(
        agent_pb2.CallRequest(method="grasp", params_json='{"width": 0.01, "speed": 0.1, "force": 5}')
    )
    assert json.loads(r.result_json)["success"] is True
    r = stub.Call(agent_pb2.CallRequest(method="grasp", params_json='{"width": "x"}'))
    err = json.loads(r.error_json)
    assert r.result_json == "" and err["code"] == -32602 and err["data"]["field"] == "width"
    assert json.loads(stub.Call(agent_pb2.CallRequest(method="nope")).error_json)["code"] == -32601
    assert (
        json.loads(stub.Call(agent_pb2.CallRequest(method="get_state", params_json="[1")).error_json)["code"]
        == -32700
    )


def test_stream_state_rate(stub: agent_pb2_grpc.AgentStub) -> None:
    frames = list(stub.StreamState(agent_pb2.StreamStateRequest(rate=100, duration=0.5), timeout=5))
    assert 40 <= len(frames) <= 55
    assert frames[-1].time > frames[0].time
    with pytest.raises(grpc.RpcError) as info:
        list(stub.StreamState(agent_pb2.StreamStateRequest(rate=5000), timeout=5))
    assert info.value.code() == grpc.StatusCode.INVALID_ARGUMENT  # type: ignore[attr-defined]


def test_reflection_lists_agent(iface: RunningInterface) -> None:
    with grpc.insecure_channel(iface.grpc_target) as ch:
        refl = reflection_pb2_grpc.ServerReflectionStub(ch)
        req = reflection_pb2.ServerReflectionRequest(list_services="")
        reply = next(iter(refl.ServerReflectionInfo(iter([req]), timeout=5)))
        names = {s.name for s in reply.list_services_response.service}
    assert "mios.v1.Agent" in names


def test_cancelled_wait_does_not_touch_the_task(
    iface: RunningInterface, stub: agent_pb2_grpc.AgentStub
) -> None:
    skill = agent_pb2.SkillSpec(skill="move", objects={"Goal": "hole"}, parameters_json='{"duration": 0.4}')
    uuid = stub.StartTask(agent_pb2.StartTaskRequest(skills=[skill]), timeout=5).task_uuid
    with pytest.raises(grpc.RpcError) as info:  # the client gives up after 0.1 s
        stub.WaitForTask(agent_pb2.WaitForTaskRequest(task_uuid=uuid), timeout=0.1)
    assert info.value.code() == grpc.StatusCode.DEADLINE_EXCEEDED  # type: ignore[attr-defined]
    assert iface.service.tasks[uuid]["state"] == "running"
    r = stub.WaitForTask(agent_pb2.WaitForTaskRequest(task_uuid=uuid, timeout=5), timeout=10)
    assert r.state == "succeeded"
