"""``mios render --task UUID`` of a finished task that was NOT recorded: the daemon keeps every
task's re-simulation seed in its memory (``mios.viz.seed``); the render re-simulates the task from
it and renders the frames. A real daemon (robot process, fast mode), a real insertion, EGL.

Also: the re-simulated task agrees with the daemon's stored TaskResult, and the clear errors —
unknown task, a task that never started, a task from before the seeds (no start record), a task
from a different scene build, a task of a real (non-MuJoCo) robot, a wrong data dir."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import uuid as uuid_mod
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from mios.interface.client import RpcClient
from tests.daemons import INSERT, MOVE, ThreadDaemon

NAME = "seed-test"
FPS = 20


def _render(data_dir: Path, task: str, out: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "mios.cli", "render", "--task", task, "--data-dir", str(data_dir),
           "--name", NAME, "--out", str(out), "--fps", str(FPS), "--width", "320", "--height", "240",
           *extra]  # fmt: skip
    env = {**os.environ, "MUJOCO_GL": "egl"}
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)


@pytest.fixture(scope="module")
def finished(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict]:
    """A daemon (still running) with a finished, unrecorded insertion and a task stopped in the
    queue before it started."""
    tmp = tmp_path_factory.mktemp("seed")
    data = tmp / "data"
    d = ThreadDaemon(str(data), name=NAME)
    try:
        with RpcClient(d.urls.ws, timeout=120) as c:
            # stopped by request part-way through its approach, then the scene reset
            early = c.call("start_task", {"skills": [INSERT]})["task_uuid"]
            # stop it once it runs (a stop that overtakes its first cycle leaves nothing to render)
            deadline = time.monotonic() + 60
            while c.call("get_state")["mode"] != "executing" and time.monotonic() < deadline:
                time.sleep(0.002)
            time.sleep(0.01)
            c.call("stop_task", {"task_uuid": early})
            early_result = c.call("wait_for_task", {"task_uuid": early, "timeout": 60})
            c.call("reset_scene")
            uuid = c.call("start_task", {"skills": [INSERT]})["task_uuid"]
            queued = c.call("start_task", {"skills": [MOVE], "queue": True})["task_uuid"]
            c.call("stop_task", {"task_uuid": queued})
            result = c.call("wait_for_task", {"task_uuid": uuid, "timeout": 120})
            stopped = c.call("wait_for_task", {"task_uuid": queued, "timeout": 30})
            # a task after the grasp changed: the peg released in the hole, the arm moves away
            c.call("release_object")
            after = c.call("start_task", {"skills": [MOVE]})["task_uuid"]
            after_result = c.call("wait_for_task", {"task_uuid": after, "timeout": 120})
        assert result["state"] == "succeeded", result
        assert stopped["state"] == "stopped" and stopped["started_at"] is None, stopped
        assert not (data / "recordings" / f"{uuid}.mcap").exists()  # not recorded
        assert after_result["state"] == "succeeded", after_result
        assert early_result["state"] == "stopped" and early_result["duration"] > 0.0, early_result
        yield {"data": data, "uuid": uuid, "queued": queued, "result": result, "daemon": d,
               "after": after, "after_result": after_result, "early": early,
               "early_result": early_result}  # fmt: skip
    finally:
        d.close()


def test_an_unrecorded_finished_task_renders_to_a_video(finished: dict, tmp_path: Path) -> None:
    import imageio.v2 as imageio

    out = tmp_path / "task.mp4"
    proc = _render(finished["data"], finished["uuid"], out)  # the daemon is still running
    assert proc.returncode == 0, proc.stderr[-2000:]
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    assert info["source"] == "resimulated" and info["success"] is True and info["notes"] == []
    # one frame per 1/FPS s of the task's robot time, first to last cycle (duration = cycles × 1 ms)
    duration = finished["result"]["duration"]
    expected = int(np.floor(round((duration - 0.001) * FPS, 6))) + 1
    assert info["cycles"] == round(duration * 1000)
    assert info["frames"] == expected
    count, first, mid, last = 0, None, None, None
    with imageio.get_reader(str(out)) as reader:
        for frame in reader:
            if count == 0:
                first = frame.copy()
            if count == expected // 2:
                mid = frame.copy()
            last = frame
            count += 1
    assert count == expected
    assert first is not None and mid is not None and last is not None
    assert first.shape == (240, 320, 3)
    assert mid.std() > 10.0  # not blank
    assert np.abs(first.astype(float) - last.astype(float)).mean() > 0.5  # the arm moved


def test_the_resimulation_agrees_with_the_stored_result(finished: dict) -> None:
    from mios.viz.resim import compare_result, resimulate
    from mios.viz.task_source import load_task

    seed, stored = load_task(finished["uuid"], NAME, data_dir=str(finished["data"]))
    assert stored is not None and stored["task_uuid"] == finished["uuid"]
    sim = resimulate(seed)
    agree = compare_result(sim, stored)
    assert agree["success"] == (True, True)
    # the same number of 1 kHz cycles: duration and each skill's duration exactly
    assert agree["duration_s"] < 1e-9, agree
    assert max(agree["skill_durations_s"]) < 1e-9, agree
    # the scene's end state (peg depth and lateral error, grasp) and the cost terms (contact forces
    # over the whole insertion): measured here 1e-15 m and 1e-11 N, required < 1e-6
    assert set(agree["metrics"]) >= {"peg_depth", "peg_lateral_error"}
    assert max(agree["metrics"].values()) < 1e-6, agree
    assert max(agree["cost"].values()) < 1e-6, agree
    assert stored["context"]["metrics"]["peg_depth"] > 0.02  # a real insertion, not a trivial one


def test_a_task_after_a_release_resimulates_with_the_released_grasp(finished: dict) -> None:
    from mios.viz.resim import compare_result, resimulate
    from mios.viz.task_source import load_task

    seed, stored = load_task(finished["after"], NAME, data_dir=str(finished["data"]))
    assert stored is not None and stored["context"]["metrics"]["object_grasped"] == 0.0
    assert seed.start["gripper"]["grasped"] is None
    sim = resimulate(seed)
    agree = compare_result(sim, stored)
    assert agree["success"] == (True, True) and agree["duration_s"] < 1e-9, agree
    # the rebuilt scene starts with the peg in the hand: without the gripper's state restored the
    # re-run would hold it (object_grasped 1) and compensate its weight
    assert sim.metrics["object_grasped"] == 0.0
    assert max(agree["metrics"].values()) < 1e-6, agree


def test_a_stopped_task_renders_up_to_where_it_was_stopped(finished: dict, tmp_path: Path) -> None:
    stored = finished["early_result"]
    proc = _render(finished["data"], finished["early"], tmp_path / "early.gif")
    assert proc.returncode == 0, proc.stderr[-2000:]
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    assert info["source"] == "resimulated" and info["success"] is False
    assert info["cycles"] == round(stored["duration"] * 1000)
    agree = info["agreement"]
    assert agree["duration_s"] < 1e-9 and max(agree["metrics"].values()) < 1e-6, agree
    assert info["frames"] == int(np.floor(round((stored["duration"] - 0.001) * FPS, 6))) + 1
    assert (tmp_path / "early.gif").stat().st_size > 1000


def test_render_asks_a_running_daemon_where_its_memory_is(finished: dict, tmp_path: Path) -> None:
    url = finished["daemon"].urls.ws
    out = tmp_path / "fast.mp4"
    cmd = [sys.executable, "-m", "mios.cli", "render", "--task", finished["uuid"], "--url", url,
           "--name", NAME, "--out", str(out), "--fps", "10", "--speed", "4", "--width", "160",
           "--height", "120"]  # fmt: skip
    proc = subprocess.run(
        cmd, capture_output=True, text=True, timeout=300, env={**os.environ, "MUJOCO_GL": "egl"}
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    duration = finished["result"]["duration"]
    assert info["source"] == "resimulated"
    assert info["frames"] == int(np.floor(round((duration - 0.001) / 4 * 10, 6))) + 1
    unknown = str(uuid_mod.uuid4())
    cmd[cmd.index(finished["uuid"])] = unknown
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and f"unknown task {unknown!r}" in proc.stderr, proc.stderr


def test_unknown_and_never_started_tasks_are_clear_errors(finished: dict, tmp_path: Path) -> None:
    unknown = str(uuid_mod.uuid4())
    proc = _render(finished["data"], unknown, tmp_path / "x.mp4")
    assert proc.returncode == 1
    assert f"unknown task {unknown!r}" in proc.stderr and NAME in proc.stderr
    proc = _render(finished["data"], finished["queued"], tmp_path / "x.mp4")
    assert proc.returncode == 1
    assert "never started (stopped" in proc.stderr, proc.stderr
    proc = _render(tmp_path / "nowhere", finished["uuid"], tmp_path / "x.mp4")
    assert proc.returncode == 1 and "no daemon memory at" in proc.stderr
    assert not (tmp_path / "nowhere").exists()  # nothing created in the wrong place
    assert not (tmp_path / "x.mp4").exists()


def test_old_foreign_build_and_real_robot_tasks_are_clear_errors(finished: dict, tmp_path: Path) -> None:
    from mios.errors import ValidationError
    from mios.memory import open_memory
    from mios.viz.seed import StartSeeds
    from mios.viz.task_source import load_task

    data = finished["data"]
    # a second writer on the daemon's own store (SQLite serialises them): documents as an older
    # daemon (a result, no start record), another scene build and a real robot would have left
    mem = open_memory(NAME, data_dir=str(data))
    try:
        good = mem.get_task_start(finished["uuid"])
        assert good is not None
        old = dict(finished["result"], task_uuid=str(uuid_mod.uuid4()))
        mem.put_result(old)
        foreign = dict(good, task_uuid=str(uuid_mod.uuid4()))
        task = json.loads(foreign["task_json"])
        task["scene"]["parameters"]["peg_radius"]["value"] = 0.006  # the model that ran differs
        foreign["task_json"] = json.dumps(task)
        mem.put_task_start(foreign)

        class FrankaArm:  # a body that is not a MuJoCo simulation (no model, no data)
            dt_s = 0.001

        real = StartSeeds(FrankaArm(), None, mem, robot=NAME).document(
            type("T", (), {"uuid": str(uuid_mod.uuid4())})(), None
        )
        mem.put_task_start(real)
        assert mem.flush(10)
    finally:
        mem.close()
    proc = _render(data, old["task_uuid"], tmp_path / "x.mp4")
    assert proc.returncode == 1 and "has no start record" in proc.stderr, proc.stderr
    assert "record: true" in proc.stderr
    with pytest.raises(ValidationError, match="different build of scene 'insertion'"):
        from mios.viz.render import render_task

        render_task(load_task(foreign["task_uuid"], NAME, data_dir=str(data))[0], tmp_path / "x.mp4")
    proc = _render(data, real["task_uuid"], tmp_path / "x.mp4")
    assert proc.returncode == 1 and "FrankaArm body, not in MuJoCo" in proc.stderr, proc.stderr
    assert not (tmp_path / "x.mp4").exists()
