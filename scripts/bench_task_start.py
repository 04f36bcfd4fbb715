#!/usr/bin/env python3
"""What keeping every task's re-simulation seed costs (issue 16, ``mios.viz.seed``).

In one run, on the insertion scene with the peg held (a real ``CoreLoop``, fast stepping):
1. the loop thread's part, once per task at its start (``StartSeeds.on_task_start``: ``mj_getState``,
   the limiters', sensing model's and gripper's state copied) — next to one full loop cycle
   (``CoreLoop.step``) as the baseline, interleaved so the VM's slow phases hit both alike;
2. the engine thread's part (the task's metadata, the scene build's fingerprint, the JSON
   document and ``Memory.put_task_start`` on a RAM memory), off the loop;
3. the stored document's size;
4. with ``--render``: ``mios render --task``'s path on that seed — the re-simulation (cycles/s,
   × the task's robot time) and the rendering (frames/s at 640×480, EGL, H.264).

Usage: python scripts/bench_task_start.py [--n 2000] [--render]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mios.body.mujoco_body import MujocoBody
from mios.core.loop import CoreLoop
from mios.daemon.scene_objects import refresh_scene_objects
from mios.memory import Memory
from mios.skills.registry import default_registry
from mios.tasks.task import Task
from mios.tasks.validation import prepare_task
from mios.viz.seed import StartSeeds

INSERT = {"skill": "insertion", "objects": {"Container": "hole", "Approach": "hole_approach"}}


class _Engine:  # what StartSeeds needs of the task engine for this measurement
    def __init__(self) -> None:
        self.on_task_start: list[object] = []
        self._tasks: dict[str, Task] = {}

    def task(self, task_uuid: str) -> Task | None:
        return self._tasks.get(task_uuid)

    def subscribe(self, _cb: object) -> object:
        return lambda: None


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--render", action="store_true")
    args = ap.parse_args()
    body = MujocoBody("insertion")
    lp = CoreLoop(body)
    memory = Memory("bench")
    refresh_scene_objects(memory, body.scene_info())
    requests, skills = prepare_task([INSERT], default_registry(), memory)
    task = Task("bench-task", requests, skills, None)
    seeds = StartSeeds(body, _Engine(), memory, robot="bench", mode="fast")
    for _ in range(200):
        lp.step()
    cycle, hook = np.empty(args.n), np.empty(args.n)
    for i in range(args.n):
        t0 = time.perf_counter_ns()
        lp.step()
        t1 = time.perf_counter_ns()
        seeds.on_task_start(lp, task)
        t2 = time.perf_counter_ns()
        cycle[i], hook[i] = t1 - t0, t2 - t1
    start = seeds.last[1] if seeds.last else None
    m = min(args.n, 300)
    off = np.empty(m)
    size = 0
    for i in range(m):
        t0 = time.perf_counter_ns()
        doc = seeds.document(task, start)
        memory.put_task_start(doc)
        off[i] = time.perf_counter_ns() - t0
        if i == 0:
            size = len(json.dumps(doc, separators=(",", ":")))
    out = {
        "cycle_us_median": float(np.median(cycle) / 1e3),
        "start_hook_us_median": float(np.median(hook) / 1e3),
        "start_hook_us_p99": float(np.percentile(hook, 99) / 1e3),
        "start_hook_per_cycle": float(np.median(hook) / np.median(cycle)),
        "engine_thread_us_median": float(np.median(off) / 1e3),
        "document_bytes": size,
        "state_values": int(start["state"].size) if start else 0,
    }
    print(
        f"task start hook (loop thread, once per task): {out['start_hook_us_median']:.1f} µs median "
        f"(p99 {out['start_hook_us_p99']:.1f}) = {out['start_hook_per_cycle']:.3f} × one loop cycle "
        f"({out['cycle_us_median']:.1f} µs); engine thread: {out['engine_thread_us_median']:.0f} µs; "
        f"document {size / 1024:.1f} kB"
    )
    if args.render:
        import tempfile

        from mios.viz.render import render_task
        from mios.viz.seed import StartSeed

        seed = StartSeed.from_document(seeds.document(task, start))
        with tempfile.TemporaryDirectory() as tmp:
            info = render_task(seed, Path(tmp) / "task.mp4")
        robot_s = info["cycles"] * body.dt_s
        out |= {
            "resim_cycles_per_s": info["cycles"] / info["resim_s"],
            "resim_x_robot_time": robot_s / info["resim_s"],
            "render_frames_per_s": info["frames"] / info["render_s"],
            "render_x_video_time": info["duration_s"] / info["render_s"],
            "frames": info["frames"],
        }
        print(
            f"render --task: re-simulation {out['resim_cycles_per_s']:.0f} cycles/s "
            f"({out['resim_x_robot_time']:.2f}× robot time), rendering {out['render_frames_per_s']:.0f} "
            f"frames/s at 640×480 ({out['render_x_video_time']:.2f}× the video's length), "
            f"{info['frames']} frames"
        )
    print(json.dumps(out))


if __name__ == "__main__":
    main()
