"""Benchmark the real daemon (realtime mode): RPC latency, telemetry loss and the loop's jitter.

    .venv/bin/python scripts/bench_daemon.py [--n 2000] [--telemetry-s 3] [--idle-s 3]

A child process runs the daemon (``Daemon.run``: physics, core loop at 1 kHz wall clock, task
engine, memory, interface on uvloop) plus a bare ``websockets`` echo server on the same event loop
(the floor); this process is the client. Reported, in one run:

- get_state round trip p50/p99 over websocket (JSON-RPC) next to the echo floor, gRPC GetState,
  sequential and pipelined calls/s;
- UDP telemetry at 1 kHz to 4 subscribers: received rate and loss %;
- the core loop's period jitter |period − 1 ms| (p50/p99/max, from ``LoopRunner.period_stats``)
  while idle and while the RPC + telemetry load above runs.

Goals (issue 5): get_state p50 < 0.5 ms, p99 < 2 ms; telemetry loss < 0.1 %; loop p99 jitter
under load ≤ 1.2 × idle.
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
import tempfile
import time
from typing import Any

import numpy as np


# --- the child: daemon + echo server ---------------------------------------------------------------
async def _serve(data_dir: str, in_process: bool) -> None:
    from websockets.asyncio.server import ServerConnection, serve

    from mios.config import DaemonConfig
    from mios.daemon import Daemon

    async def echo(ws: ServerConnection) -> None:
        async for m in ws:
            await ws.send(m)

    daemon = Daemon(
        DaemonConfig(
            name="bench", port_base=0, mode="realtime", data_dir=data_dir, loop_process=not in_process
        )
    )
    ready: asyncio.Future[str] = asyncio.get_running_loop().create_future()
    run = asyncio.create_task(daemon.run(on_ready=ready.set_result))
    await ready
    loop = asyncio.get_running_loop()
    async with serve(echo, "127.0.0.1", 0, compression=None) as echo_server:
        h = daemon.handle
        ports = {
            "ws": h.ws_port,
            "grpc": h.grpc_port,
            "echo": next(iter(echo_server.sockets)).getsockname()[1],
        }
        print(json.dumps(ports), flush=True)
        while True:
            cmd = (await loop.run_in_executor(None, sys.stdin.readline)).strip()
            # the loop's statistics live with the loop: in this process or in the robot process
            if cmd in ("jitter_start", "jitter_stop"):
                record = cmd == "jitter_start"
                svc = daemon.service
                if in_process:
                    reply = await svc.loop_statistics(record=record)
                else:
                    reply = await svc.call("loop_statistics", record=record)
                print("{}" if record else json.dumps(reply["stats"]), flush=True)
            else:
                break
    daemon.request_stop()
    await run


# --- the client ------------------------------------------------------------------------------------
def _pct(samples: list[float]) -> dict[str, float]:
    a = np.array(samples) * 1e3
    return {"p50_ms": float(np.percentile(a, 50)), "p99_ms": float(np.percentile(a, 99)),
            "calls_per_s": float(1e3 / a.mean())}  # fmt: skip


def _line(name: str, s: dict[str, float]) -> str:
    return (
        f"{name:<22} p50 {s['p50_ms']:6.3f} ms  p99 {s['p99_ms']:6.3f} ms  ({s['calls_per_s']:6.0f} calls/s)"
    )


def _time(fn: Any, n: int) -> list[float]:
    for _ in range(min(200, n)):
        fn()
    out = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


def bench_rpc(ports: dict[str, int], n: int) -> dict[str, Any]:
    import grpc
    from websockets.sync.client import connect

    from mios.interface.pb import agent_pb2, agent_pb2_grpc

    out: dict[str, Any] = {}
    req = json.dumps({"jsonrpc": "2.0", "id": 1, "method": "get_state"})
    with connect(f"ws://127.0.0.1:{ports['echo']}", compression=None) as ws:
        out["ws_echo_floor"] = _pct(_time(lambda: (ws.send(req), ws.recv()), n))
    with connect(f"ws://127.0.0.1:{ports['ws']}/", compression=None) as ws:

        def get_state() -> None:
            ws.send(req)
            if '"result"' not in ws.recv():
                raise RuntimeError("get_state failed")

        out["ws_get_state"] = _pct(_time(get_state, n))
        t = time.perf_counter()
        for i in range(n):
            ws.send(json.dumps({"jsonrpc": "2.0", "id": i, "method": "get_state"}))
        for _ in range(n):
            ws.recv()
        out["ws_pipelined_calls_per_s"] = n / (time.perf_counter() - t)
    with grpc.insecure_channel(f"127.0.0.1:{ports['grpc']}") as ch:
        stub = agent_pb2_grpc.AgentStub(ch)
        r = agent_pb2.GetStateRequest()
        out["grpc_get_state"] = _pct(_time(lambda: stub.GetState(r), n))
    return out


def bench_telemetry(ports: dict[str, int], seconds: float, subscribers: int = 4) -> dict[str, Any]:
    from mios.interface.client import RpcClient

    sel = selectors.DefaultSelector()
    socks = []
    for _ in range(subscribers):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        s.bind(("127.0.0.1", 0))
        s.setblocking(False)
        sel.register(s, selectors.EVENT_READ, len(socks))
        socks.append(s)
    seqs: list[list[int]] = [[] for _ in socks]
    with RpcClient(f"ws://127.0.0.1:{ports['ws']}") as c:
        subs = [
            c.call(
                "subscribe_telemetry",
                {"host": "127.0.0.1", "port": s.getsockname()[1], "rate": 1000.0, "lease": seconds + 5},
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
                    seqs[key.data].append(json.loads(data)["seq"])
        elapsed = time.perf_counter() - t0
        for sub in subs:
            c.call("unsubscribe_telemetry", {"subscription": sub})
    for s in socks:
        s.close()
    received = sum(len(q) for q in seqs)
    lost = sum(q[-1] - q[0] + 1 - len(set(q)) for q in seqs if q)
    return {"subscribers": subscribers, "seconds": elapsed, "rate_hz": [len(q) / elapsed for q in seqs],
            "received": received, "lost": lost, "loss_pct": 100 * lost / max(1, received + lost)}  # fmt: skip


def run_one(args: argparse.Namespace, in_process: bool) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="mios-bench-") as data:
        cmd = [sys.executable, __file__, "--serve", data] + (["--in-process"] if in_process else [])
        proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                stderr=subprocess.DEVNULL, text=True)  # fmt: skip
        if proc.stdin is None or proc.stdout is None:
            raise RuntimeError("no pipes to the daemon process")
        stdin, stdout = proc.stdin, proc.stdout

        def ask(cmd: str) -> dict[str, Any]:
            stdin.write(cmd + "\n")
            stdin.flush()
            reply: dict[str, Any] = json.loads(stdout.readline())
            return reply

        try:
            ports = json.loads(stdout.readline())
            time.sleep(1.0)  # let the start-up settle
            ask("jitter_start")
            time.sleep(args.idle_s)
            idle = ask("jitter_stop")
            ask("jitter_start")
            rpc = bench_rpc(ports, args.n)
            tel = bench_telemetry(ports, args.telemetry_s)
            load = ask("jitter_stop")
        finally:
            stdin.close()
            proc.wait(30)
    return {"rpc": rpc, "telemetry": tel, "jitter_idle": idle, "jitter_load": load}


def report(name: str, r: dict[str, Any]) -> dict[str, bool]:
    rpc, tel, idle, load = r["rpc"], r["telemetry"], r["jitter_idle"], r["jitter_load"]
    print(f"--- {name}")
    print(_line("ws echo floor", rpc["ws_echo_floor"]))
    print(_line("ws get_state", rpc["ws_get_state"]))
    print(_line("grpc GetState", rpc["grpc_get_state"]))
    print(f"{'ws pipelined':<22} {rpc['ws_pipelined_calls_per_s']:6.0f} calls/s")
    rates = ", ".join(f"{r:.0f}" for r in tel["rate_hz"])
    print(f"telemetry 4 x 1 kHz    received {rates} Hz; lost {tel['lost']} of "
          f"{tel['received'] + tel['lost']} ({tel['loss_pct']:.3f} %)")  # fmt: skip
    for label, st in (("loop jitter idle", idle), ("loop jitter under load", load)):
        print(f"{label:<22} p50 {st['p50_us']:6.1f} us  p99 {st['p99_us']:7.1f} us  "
              f"max {st['max_us']:8.1f} us  overruns {st['overruns']:.0f} / {st['n']:.0f}")  # fmt: skip
    g = rpc["ws_get_state"]
    return {
        "get_state p50 < 0.5 ms": g["p50_ms"] < 0.5,
        "get_state p99 < 2 ms": g["p99_ms"] < 2.0,
        "telemetry loss < 0.1 %": tel["loss_pct"] < 0.1,
        "loop p99 jitter under load <= 1.2x idle": load["p99_us"] <= 1.2 * idle["p99_us"],
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--telemetry-s", type=float, default=3.0)
    ap.add_argument("--idle-s", type=float, default=3.0)
    ap.add_argument("--arch", choices=("process", "thread", "both"), default="both",
                    help="robot in its own process (mios serve's default), in-process, or both")  # fmt: skip
    ap.add_argument("--serve", help=argparse.SUPPRESS)
    ap.add_argument("--in-process", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.serve:
        import uvloop

        uvloop.run(_serve(args.serve, args.in_process))
        return
    print(f"daemon: realtime mode, uvloop, {os.cpu_count()} cpus (shared), n={args.n}")
    archs = ["process", "thread"] if args.arch == "both" else [args.arch]
    results = {a: run_one(args, in_process=(a == "thread")) for a in archs}
    goals = {}
    for a in archs:
        label = "robot in its own process (default)" if a == "process" else "robot in the interface's process"
        goals[a] = report(label, results[a])
    for goal, ok in goals[archs[0]].items():
        print(f"goal ({archs[0]}) {goal:<42} {'met' if ok else 'NOT met'}")
    print(json.dumps(results))


if __name__ == "__main__":
    main()
