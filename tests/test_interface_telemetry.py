"""UDP telemetry measured by real subscribers on 127.0.0.1: rate, loss, leases, several subscribers."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest
from interface_service import RunningInterface

from mios.interface.client import RemoteError, RpcClient
from mios.telemetry.client import LossCounter, TelemetryClient
from mios.telemetry.frame import decode_frame


@pytest.fixture(scope="module")
def iface() -> Iterator[RunningInterface]:
    ri = RunningInterface()
    yield ri
    ri.close()


class Sink:
    """A UDP socket collecting datagrams (arrival wall time + decoded frame) in a thread."""

    def __init__(self, encoding: str = "json") -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.port = self.sock.getsockname()[1]
        self.encoding = encoding
        self.frames: list[tuple[float, dict[str, Any]]] = []
        self.running = True
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while self.running:
            try:
                data = self.sock.recv(65536)
            except TimeoutError:
                continue
            self.frames.append((time.perf_counter(), decode_frame(data, self.encoding)))

    def close(self) -> None:
        self.running = False
        self.thread.join(1)
        self.sock.close()


def arrival_rate(sink: Sink) -> float:
    """Frames per second over the arrival window: the sender's rate, not the test's sleep (the
    calls around a sleep take their own time, which a loaded 2-core machine stretches)."""
    t = [a for a, _ in sink.frames]
    return (len(t) - 1) / (t[-1] - t[0])


def subscribe(c: RpcClient, sink: Sink, **kw: Any) -> str:
    params = {"host": "127.0.0.1", "port": sink.port, **kw}
    return str(c.call("subscribe_telemetry", params)["subscription"])


def test_rate_and_loss_200hz(iface: RunningInterface) -> None:
    sink = Sink()
    with RpcClient(iface.ws_url) as c:
        sub = subscribe(c, sink, rate=200, fields=["q", "mode"], lease=5)
        time.sleep(1.0)
        c.call("unsubscribe_telemetry", {"subscription": sub})
    time.sleep(0.05)
    sink.close()
    frames = [f for _, f in sink.frames]
    rate = arrival_rate(sink)
    assert 150 <= len(frames) <= 220 and 180 <= rate <= 220, (len(frames), rate)
    seqs = [f["seq"] for f in frames]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))  # contiguous: no loss, no reordering
    assert set(frames[0]) == {"subscription", "seq", "time", "q", "mode"} and len(frames[0]["q"]) == 7


def test_lease_expiry_stops_datagrams(iface: RunningInterface) -> None:
    sink = Sink()
    with RpcClient(iface.ws_url) as c:
        subscribe(c, sink, rate=100, lease=0.3)
    time.sleep(0.6)
    n = len(sink.frames)
    time.sleep(0.3)
    sink.close()
    assert 20 <= n <= 36, n
    assert len(sink.frames) == n  # nothing after the lease ran out


def test_renewal_keeps_id_and_updates_rate(iface: RunningInterface) -> None:
    sink = Sink()
    with RpcClient(iface.ws_url) as c:
        a = subscribe(c, sink, rate=50, lease=0.4)
        time.sleep(0.3)
        b = subscribe(c, sink, rate=100, lease=0.4)  # renew
        time.sleep(0.3)
        assert a == b
        assert c.call("unsubscribe_telemetry", {"subscription": a})["ok"] is True
        assert c.call("unsubscribe_telemetry", {"subscription": a})["ok"] is False
    sink.close()
    seqs = [f["seq"] for _, f in sink.frames]
    assert seqs == list(range(1, len(seqs) + 1))
    assert 35 <= len(seqs) <= 55, len(seqs)


def test_several_subscribers_and_protobuf(iface: RunningInterface) -> None:
    sinks = [Sink(), Sink(), Sink("protobuf")]
    with RpcClient(iface.ws_url) as c:
        ids = [
            subscribe(c, s, rate=r, lease=2, encoding=s.encoding)
            for s, r in zip(sinks, (100, 250, 100), strict=True)
        ]
        time.sleep(0.5)
        for i in ids:
            c.call("unsubscribe_telemetry", {"subscription": i})
    for s in sinks:
        s.close()
    assert len(set(ids)) == 3
    counts = [len(s.frames) for s in sinks]
    rates = [arrival_rate(s) for s in sinks]
    assert 30 <= counts[0] <= 70 and 80 <= counts[1] <= 175 and 30 <= counts[2] <= 70, counts
    assert 85 <= rates[0] <= 115 and 215 <= rates[1] <= 285 and 85 <= rates[2] <= 115, rates
    pb = sinks[2].frames[0][1]
    assert pb["subscription"] == ids[2] and len(pb["O_T_EE"]) == 16 and pb["mode"] == "idle"


def test_telemetry_client_measures_loss(iface: RunningInterface) -> None:
    frames: list[dict[str, Any]] = []
    client = TelemetryClient(iface.ws_url, rate=100, fields=["time", "gripper_width"], lease=1.0)
    loss = client.run(0.4, frames.append)
    assert loss.received == len(frames) >= 30 and loss.lost == 0
    assert set(frames[0]) == {"subscription", "seq", "time", "gripper_width"}


def test_loss_counter() -> None:
    lc = LossCounter()
    for s in (1, 2, 5, 4, 6):
        lc.add(s)
    assert lc.received == 5 and lc.lost == 1 and lc.out_of_order == 1


def test_subscription_limits(iface: RunningInterface) -> None:
    with RpcClient(iface.ws_url) as c, pytest.raises(RemoteError) as info:
        c.call("subscribe_telemetry", {"host": "127.0.0.1", "port": 9, "rate": 1001})
    assert info.value.remote["field"] == "rate" and info.value.remote["valid"]["max"] == 1000.0
