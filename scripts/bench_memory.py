#!/usr/bin/env python3
"""Memory benchmark: writes/s and enqueue-to-durable latency of task results, per backend.

Backends measured in the same run: RAM only (the baseline), the embedded sqlite store (WAL,
synchronous=FULL, in a temporary dir) and MongoDB over the wire via jongodb (skipped with a note when
the binary is not found; set MIOS_JONGODB or run `make setup`). Columns:
  accept/s   put_result calls per second as the caller sees them (validation + RAM + enqueue)
  put p99/max  99th percentile and slowest put_result call (the caller never waits for the store)
  durable/s  results per second that reach the long-term store (a burst of N, until flush returns)
  latency    one result at a time, put_result -> durable in the store (median and p95)
Usage: scripts/bench_memory.py [--n 2000] [--latency-samples 100]
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pymongo
import pymongo.errors

from mios.memory import Memory, MongoStore, SqliteStore

ROBOT = "bench"
JONGODB = (
    Path(__file__).resolve().parent.parent
    / ".tools/node_modules/@jongodb/memory-server-bin-linux-x64-gnu/bin/jongodb"
)


def task_result(i: int) -> dict[str, Any]:
    return {
        "task_uuid": uuid.uuid4().hex,
        "state": "succeeded",
        "success": True,
        "error": None,
        "duration": 2.5,
        "cost": {"time": 2.5, "contact_torque": 0.4},
        "heuristic": 0.1,
        "skills": [
            {"skill": "insertion", "name": f"insert_{i}", "success": True, "cost": {"time": 2.5}},
            {"skill": "move", "name": "retract", "success": True, "cost": {"time": 0.7}},
        ],
        "context": {"trial": i, "parameters": {"f_push": 3.0, "wiggle": [0.8, 3.5]}},
    }


def measure(make: Callable[[], Memory], n: int, samples: int) -> dict[str, float]:
    m = make()
    try:
        results = [task_result(i) for i in range(n)]
        calls = []
        t0 = time.perf_counter()
        for r in results:
            t = time.perf_counter()
            m.put_result(r)
            calls.append(time.perf_counter() - t)
        t_accept = time.perf_counter() - t0
        if not m.flush(timeout=60.0):
            raise RuntimeError(f"flush timed out: {m.status()}")
        t_durable = time.perf_counter() - t0
        lat = []
        for i in range(samples):
            r = task_result(n + i)
            t = time.perf_counter()
            m.put_result(r)
            if not m.flush(timeout=10.0):
                raise RuntimeError(f"flush timed out: {m.status()}")
            lat.append(time.perf_counter() - t)
        lat.sort()
        return {
            "accept": n / t_accept,
            "put_p99_ms": sorted(calls)[int(0.99 * (len(calls) - 1))] * 1e3,
            "put_max_ms": max(calls) * 1e3,
            "durable": n / t_durable,
            "lat_med_ms": statistics.median(lat) * 1e3,
            "lat_p95_ms": lat[int(0.95 * (len(lat) - 1))] * 1e3,
        }
    finally:
        report = m.close(timeout=10.0)
        if not report.ok:
            print(f"warning: unwritten at close: {len(report.unwritten)}", file=sys.stderr)


def start_jongodb() -> tuple[subprocess.Popen[bytes], str] | None:
    binary = Path(os.environ.get("MIOS_JONGODB") or JONGODB)
    if not binary.is_file():
        print(f"note: MongoDB row skipped, jongodb not found at {binary} (run `make setup`)", file=sys.stderr)
        return None
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen(
        [str(binary), f"--port={port}"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    uri = f"mongodb://127.0.0.1:{port}/bench"
    client: pymongo.MongoClient[dict[str, Any]] = pymongo.MongoClient(uri, serverSelectionTimeoutMS=300)
    deadline = time.monotonic() + 20.0
    try:
        while True:
            try:
                client.admin.command("ping")
                return proc, uri
            except pymongo.errors.PyMongoError:
                if time.monotonic() > deadline or proc.poll() is not None:
                    proc.kill()
                    print("note: MongoDB row skipped, jongodb did not start", file=sys.stderr)
                    return None
                time.sleep(0.05)
    finally:
        client.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=2000, help="results in the burst (default 2000)")
    ap.add_argument("--latency-samples", type=int, default=100)
    ap.add_argument("--mongo-n", type=int, default=300, help="burst for jongodb (its writes slow with size)")
    args = ap.parse_args()
    rows: list[tuple[str, dict[str, float]]] = []
    rows.append(("ram (baseline)", measure(lambda: Memory(ROBOT), args.n, args.latency_samples)))
    with tempfile.TemporaryDirectory() as d:
        rows.append(
            (
                "sqlite (WAL, FULL)",
                measure(lambda: Memory(ROBOT, SqliteStore(d, ROBOT)), args.n, args.latency_samples),
            )
        )
    server = start_jongodb()
    if server is not None:
        proc, uri = server
        try:
            rows.append(
                (
                    "mongodb (jongodb)*",
                    measure(
                        lambda: Memory(ROBOT, MongoStore(uri, ROBOT)), args.mongo_n, args.latency_samples
                    ),
                )
            )
        finally:
            proc.kill()
            proc.wait()
    print(f"memory benchmark: {args.n} task results per burst, {args.latency_samples} latency samples")
    print(
        f"{'backend':<20}{'accept/s':>11}{'put p99':>11}{'put max':>11}{'durable/s':>11}"
        f"{'latency med':>13}{'p95':>10}"
    )
    for name, r in rows:
        print(
            f"{name:<20}{r['accept']:>11.0f}{r['put_p99_ms']:>9.3f}ms{r['put_max_ms']:>9.2f}ms{r['durable']:>11.0f}"
            f"{r['lat_med_ms']:>11.3f}ms{r['lat_p95_ms']:>8.3f}ms"
        )
    if server is not None:
        print(
            f"* jongodb is an in-memory test server (burst of {args.mongo_n}): its cost per write grows "
            "with the collection size, so this row is a floor, not a figure for a real MongoDB"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
