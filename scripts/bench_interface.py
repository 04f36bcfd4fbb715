"""Benchmark the command interface with the in-memory test service (tests/interface_service.py).

    .venv/bin/python scripts/bench_interface.py [--n 2000] [--telemetry-s 3] [--uvloop]

The server (interface + a bare ``websockets`` echo server as the floor) runs in a child process;
this process is the client. Reports get_state round-trip p50/p99 over websocket (JSON-RPC),
the echo floor, gRPC GetState and gRPC Call, sequential and pipelined calls/s, and UDP telemetry
at 1 kHz to 4 subscribers with loss %.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import selectors
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))


async def _serve(use_uvloop: bool) -> None:
    from interface_service import InMemoryService
    from websockets.asyncio.server import ServerConnection, serve

    from mios.config import DaemonConfig
    from mios.interface.server import start_interface

    async def echo(ws: ServerConnection) -> None:
        async for m in ws:
            await ws.send(m)

    handle = await start_interface(InMemoryService(), DaemonConfig(port_base=0))
    async with serve(echo, "127.0.0.1", 0, compression=None) as echo_server:
        echo_port = next(iter(echo_server.sockets)).getsockname()[1]
        ports = {"ws": handle.ws_port, "grpc": handle.grpc_port, "echo": echo_port}
        print(json.dumps(ports), flush=True)
        await asyncio.get_running_loop().run_in_executor(
            None, sys.stdin.read
        )  # until the parent closes stdin
    await handle.close()


def _stats(samples: list[float]) -> str:
    a = np.array(samples) * 1e3
    p50, p99 = np.percentile(a, 50), np.percentile(a, 99)
    return f"p50 {p50:6.3f} ms  p99 {p99:6.3f} ms  ({1e3 / a.mean():7.0f} calls/s)"


def _time(fn: Any, n: int) -> list[float]:
    for _ in range(min(200, n)):
        fn()
    out = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


def bench_ws(ports: dict[str, int], n: int) -> None:
    from websockets.sync.client import connect

    req = json.dumps({"jsonrpc": "2.0", "id": 1, "method": "get_state"})
    with connect(f"ws://127.0.0.1:{ports['echo']}", compression=None) as ws:

        def echo() -> None:
            ws.send(req)
            ws.recv()

        print(f"ws echo floor        {_stats(_time(echo, n))}")
    with connect(f"ws://127.0.0.1:{ports['ws']}/", compression=None) as ws:

        def get_state() -> None:
            ws.send(req)
            if '"result"' not in ws.recv():
                raise RuntimeError("get_state failed")

        print(f"ws get_state         {_stats(_time(get_state, n))}")
        t = time.perf_counter()
        for i in range(n):
            ws.send(json.dumps({"jsonrpc": "2.0", "id": i, "method": "get_state"}))
        for _ in range(n):
            ws.recv()
        print(
            f"ws pipelined         {n / (time.perf_counter() - t):7.0f} calls/s (32 in flight per connection)"
        )


def bench_grpc(ports: dict[str, int], n: int) -> None:
    import grpc

    from mios.interface.pb import agent_pb2, agent_pb2_grpc

    with grpc.insecure_channel(f"127.0.0.1:{ports['grpc']}") as ch:
        stub = agent_pb2_grpc.AgentStub(ch)
        req = agent_pb2.GetStateRequest()
        print(f"grpc GetState        {_stats(_time(lambda: stub.GetState(req), n))}")
        call = agent_pb2.CallRequest(method="get_state")
        print(f"grpc Call(get_state) {_stats(_time(lambda: stub.Call(call), n))}")


def bench_telemetry(
    ports: dict[str, int], seconds: float, subscribers: int = 4, rate: float = 1000.0
) -> None:
    from mios.interface.client import RpcClient

    sel = selectors.DefaultSelector()
    socks = []
    for _ in range(subscribers):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        s.bind(("127.0.0.1", 0))
        s.setblocking(False)
        sel.register(s, selectors.EVENT_READ)
        socks.append(s)
    seqs: dict[int, list[int]] = {i: [] for i in range(subscribers)}
    times: dict[int, list[float]] = {i: [] for i in range(subscribers)}
    index = {s.fileno(): i for i, s in enumerate(socks)}
    with RpcClient(f"ws://127.0.0.1:{ports['ws']}") as c:
        subs = [
            c.call(
                "subscribe_telemetry",
                {"host": "127.0.0.1", "port": s.getsockname()[1], "rate": rate, "lease": seconds + 5},
            )["subscription"]
            for s in socks
        ]
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            for key, _ in sel.select(0.05):
                sock = key.fileobj
                if not isinstance(sock, socket.socket):
                    continue
                while True:
                    try:
                        data = sock.recv(65536)
                    except BlockingIOError:
                        break
                    i = index[sock.fileno()]
                    seqs[i].append(json.loads(data)["seq"])
                    times[i].append(time.perf_counter())
        elapsed = time.perf_counter() - t0
        for sub in subs:
            c.call("unsubscribe_telemetry", {"subscription": sub})
    for s in socks:
        s.close()
    total_rx = total_lost = 0
    for i, q in seqs.items():
        if not q:
            print(f"telemetry sub {i}: nothing received")
            continue
        expected = q[-1] - q[0] + 1
        lost = expected - len(set(q))
        total_rx += len(q)
        total_lost += lost
        span = times[i][-1] - times[i][0]
        print(f"telemetry sub {i}: {(len(q) - 1) / span:7.1f} Hz received, lost {lost} of {expected}")
    pct = 100 * total_lost / max(1, total_rx + total_lost)
    print(f"telemetry {subscribers} x {rate:.0f} Hz for {elapsed:.1f} s: loss {pct:.3f} %")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--telemetry-s", type=float, default=3.0)
    ap.add_argument("--uvloop", action="store_true", help="run the server on uvloop")
    ap.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.serve:
        if args.uvloop:
            import uvloop

            uvloop.install()
        asyncio.run(_serve(args.uvloop))
        return
    cmd = [sys.executable, __file__, "--serve"] + (["--uvloop"] if args.uvloop else [])
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
    try:
        if proc.stdout is None or proc.stdin is None:
            raise RuntimeError("no pipes to the server process")
        ports = json.loads(proc.stdout.readline())
        print(f"server: {'uvloop' if args.uvloop else 'asyncio'} loop, {os.cpu_count()} cpus, n={args.n}")
        bench_ws(ports, args.n)
        bench_grpc(ports, args.n)
        bench_telemetry(ports, args.telemetry_s)
    finally:
        if proc.stdin is not None:
            proc.stdin.close()
        proc.wait(10)


if __name__ == "__main__":
    main()
