"""Token on every transport, client disconnect mid-wait_for_task, several daemons side by side."""

from __future__ import annotations

import json
import socket
import time
from collections.abc import Iterator

import grpc
import pytest
from interface_service import RunningInterface
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from mios.interface.pb import agent_pb2, agent_pb2_grpc

TOKEN = "s3cret-token-123"


@pytest.fixture(scope="module")
def iface() -> Iterator[RunningInterface]:
    ri = RunningInterface(token=TOKEN)
    yield ri
    ri.close()


def get_state_ws(url: str, **kw: object) -> dict[str, object]:
    with connect(url, **kw) as ws:  # type: ignore[arg-type]
        ws.send(json.dumps({"jsonrpc": "2.0", "id": 1, "method": "get_state"}))
        reply: dict[str, object] = json.loads(ws.recv(timeout=5))
        return reply


@pytest.mark.parametrize("path", ["/", "/mios/core"])
def test_ws_refused_without_or_with_wrong_token(iface: RunningInterface, path: str) -> None:
    for kw in ({}, {"additional_headers": {"Authorization": "Bearer wrong-token"}}):
        with pytest.raises(InvalidStatus) as info:
            get_state_ws(iface.ws_url + path, **kw)
        assert info.value.response.status_code == 401
        assert b"token" in (info.value.response.body or b"")


def test_ws_accepts_header_or_query_token(iface: RunningInterface) -> None:
    hdr = {"Authorization": f"Bearer {TOKEN}"}
    assert "result" in get_state_ws(iface.ws_url + "/", additional_headers=hdr)
    assert "result" in get_state_ws(iface.ws_url + f"/?token={TOKEN}")


def test_grpc_refused_without_token(iface: RunningInterface) -> None:
    with grpc.insecure_channel(iface.grpc_target) as ch:
        stub = agent_pb2_grpc.AgentStub(ch)
        for md in ((), (("authorization", "Bearer nope"),)):
            with pytest.raises(grpc.RpcError) as info:
                stub.GetState(agent_pb2.GetStateRequest(), metadata=md, timeout=5)
            assert info.value.code() == grpc.StatusCode.UNAUTHENTICATED  # type: ignore[attr-defined]
        with pytest.raises(grpc.RpcError) as info:  # streaming RPCs and Call too
            list(stub.StreamState(agent_pb2.StreamStateRequest(rate=10, duration=0.1), timeout=5))
        assert info.value.code() == grpc.StatusCode.UNAUTHENTICATED  # type: ignore[attr-defined]
        with pytest.raises(grpc.RpcError):
            stub.Call(agent_pb2.CallRequest(method="subscribe_telemetry"), timeout=5)
        ok = stub.GetState(
            agent_pb2.GetStateRequest(), metadata=(("authorization", f"Bearer {TOKEN}"),), timeout=5
        )
        assert ok.mode == "idle"


def test_disconnect_mid_wait_leaves_server_serving(iface: RunningInterface) -> None:
    hdr = {"Authorization": f"Bearer {TOKEN}"}
    with connect(iface.ws_url + "/", additional_headers=hdr) as ws:
        skills = [{"skill": "move", "objects": {"Goal": "hole"}, "parameters": {"duration": 0.3}}]
        ws.send(json.dumps({"jsonrpc": "2.0", "id": 1, "method": "start_task", "params": {"skills": skills}}))
        uuid = json.loads(ws.recv(timeout=5))["result"]["task_uuid"]
        ws.send(
            json.dumps({"jsonrpc": "2.0", "id": 2, "method": "wait_for_task", "params": {"task_uuid": uuid}})
        )
        time.sleep(0.05)
    # abrupt: TCP reset mid-call on a second connection
    raw = socket.create_connection(("127.0.0.1", iface.handle.ws_port))
    raw.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\x00\x00\x00\x00\x00\x00\x00")
    raw.close()
    assert iface.service.tasks[uuid]["state"] == "running"  # the task was not stopped by the disconnect
    with connect(iface.ws_url + "/", additional_headers=hdr) as ws:
        ws.send(
            json.dumps({"jsonrpc": "2.0", "id": 3, "method": "wait_for_task", "params": {"task_uuid": uuid}})
        )
        assert json.loads(ws.recv(timeout=5))["result"]["state"] == "succeeded"


def test_three_daemons_side_by_side() -> None:
    daemons = [RunningInterface(name=f"r{i}") for i in range(3)]
    try:
        ports = {d.handle.ws_port for d in daemons} | {d.handle.grpc_port for d in daemons}
        assert len(ports) == 6
        for d in daemons:
            assert d.handle.ready_line().startswith(f"ready {d.config.name} ws://127.0.0.1:")
            assert "result" in get_state_ws(d.ws_url + "/")
    finally:
        for d in daemons:
            d.close()
