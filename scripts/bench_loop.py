#!/usr/bin/env python3
"""Benchmark of the 1 kHz core loop (issue 2).

In one run:
1. fast mode: the cost of one full cycle (percept with Pinocchio terms, hold-pose skill command,
   safety stage 1, Cartesian impedance + nullspace, safety stage 2 + reflexes, body control incl.
   the MuJoCo step) next to the bare ``mj_step`` of the same compiled model — both on the
   insertion scene with the peg held, measured with the same clock in the same process;
2. realtime mode: the loop paced at 1 kHz against the wall clock by its runner thread; period
   jitter |period − 1 ms| p50/p99/p99.9/max over ``--seconds`` (default 30) and cycles over 1 ms.

Usage: python scripts/bench_loop.py [--cycles 20000] [--seconds 30]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mios.body.mujoco_body import MujocoBody
from mios.core.loop import CoreLoop
from mios.core.runner import REALTIME, LoopRunner

# robosuite 1.5.2, Panda `Lift`, OSC at 500 Hz: one env.step covers 2 ms of simulated time and costs
# ~509 µs median on this machine class (DESIGN.md). Compare per simulated second, not per step.
ROBOSUITE_OSC_STEP_US = 509.0
ROBOSUITE_SIM_S_PER_STEP = 0.002


def bare_paced_loop(seconds: float, spin_s: float = 0.00005) -> dict[str, float]:
    """The floor: an empty 1 kHz sleep-and-spin loop with the same priority and pacing as the
    runner, in its own thread — what this OS/VM gives any real-time loop."""
    import os
    import threading

    periods: list[float] = []

    def run() -> None:
        with contextlib.suppress(PermissionError, OSError, AttributeError):
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(80))
        nxt = last = time.perf_counter()
        end = nxt + seconds
        while nxt < end:
            nxt += 0.001
            now = time.perf_counter()
            if now > nxt:
                nxt = now
            elif nxt - now > spin_s:
                time.sleep(nxt - now - spin_s)
            while time.perf_counter() < nxt:
                pass
            t = time.perf_counter()
            periods.append(t - last)
            last = t

    th = threading.Thread(target=run)
    th.start()
    th.join()
    j = np.abs(np.array(periods[10:]) - 0.001) * 1e6
    return {
        "n": float(j.size),
        "p50_us": float(np.percentile(j, 50)),
        "p99_us": float(np.percentile(j, 99)),
        "p999_us": float(np.percentile(j, 99.9)),
        "max_us": float(j.max()),
        "over_1ms": float(np.sum(np.array(periods[10:]) > 0.002)),
    }


def timed(fn, n: int) -> np.ndarray:  # type: ignore[no-untyped-def]
    out = np.empty(n)
    clock = time.perf_counter_ns
    for i in range(n):
        t0 = clock()
        fn()
        out[i] = clock() - t0
    return out / 1e3  # µs


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cycles", type=int, default=20000)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--scene", default="insertion")
    args = ap.parse_args()

    loop = CoreLoop(MujocoBody(args.scene))
    for _ in range(2000):  # warm-up (JIT caches, branch predictors, allocator)
        loop.step()
    full = timed(loop.step, args.cycles)
    m, d = loop.body.model, loop.body.data  # type: ignore[attr-defined]
    bare = timed(lambda: mujoco.mj_step(m, d), args.cycles)
    assert loop.fault is None, loop.fault
    f50, f99 = np.percentile(full, [50, 99])
    b50, b99 = np.percentile(bare, [50, 99])
    print(f"fast mode, {args.cycles} cycles, scene {args.scene}")
    print(f"  {'':28s} {'median µs':>10s} {'p99 µs':>10s}")
    print(f"  {'bare mj_step':28s} {b50:10.1f} {b99:10.1f}")
    print(f"  {'full mios cycle':28s} {f50:10.1f} {f99:10.1f}")
    print(f"  full / bare mj_step: {f50 / b50:.2f}x; real-time factor {1000.0 / f50:.1f}x")
    robosuite_rtf = ROBOSUITE_SIM_S_PER_STEP * 1e6 / ROBOSUITE_OSC_STEP_US
    print(
        f"  vs robosuite Panda OSC ({ROBOSUITE_OSC_STEP_US:.0f} µs per 2 ms env.step = {robosuite_rtf:.1f}x"
        f" real time, DESIGN.md): {1000.0 / f50 / robosuite_rtf:.1f}x faster per simulated second"
    )

    floor = bare_paced_loop(args.seconds)
    loop = CoreLoop(MujocoBody(args.scene))
    runner = LoopRunner(loop, REALTIME)
    runner.start()
    time.sleep(1.0)
    runner.record_periods = True
    time.sleep(args.seconds)
    runner.stop()
    st = runner.period_stats()
    print(f"realtime mode, {args.seconds:.0f} s each; period jitter |period - 1 ms| in µs")
    print(f"  {'':34s} {'p50':>8s} {'p99':>8s} {'p99.9':>9s} {'max':>9s} {'>2 ms':>6s}")
    for label, x in (("empty paced loop (floor, same OS)", floor), ("mios core loop (insertion scene)", st)):
        print(
            f"  {label:34s} {x['p50_us']:8.1f} {x['p99_us']:8.1f} {x['p999_us']:9.1f} {x['max_us']:9.1f}"
            f" {x['over_1ms']:6.0f}"
        )
    print(f"  overruns of the mios loop: {st['overruns']:.0f}; SCHED_FIFO: {runner.realtime_priority}")
    summary = {
        "fast_full_median_us": round(f50, 1),
        "fast_full_p99_us": round(f99, 1),
        "bare_mj_step_median_us": round(b50, 1),
        "ratio_full_over_bare": round(f50 / b50, 2),
        "realtime_factor": round(1000.0 / f50, 1),
        "vs_robosuite_per_sim_second": round(1000.0 / f50 / robosuite_rtf, 1),
        "realtime_jitter": {k: round(v, 1) for k, v in st.items()},
        "realtime_jitter_floor": {k: round(v, 1) for k, v in floor.items()},
    }
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
