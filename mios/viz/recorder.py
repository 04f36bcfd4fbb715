"""One MCAP file per task, ``DIR/<task_uuid>.mcap``, written by the recorder's own thread.

Threads: the core loop fills the :class:`~mios.viz.tap.StateTap` (on while a recorded task runs)
and, at a task's start, calls :meth:`Recorder.on_task_start` (the task engine's start hook): that
takes the task's start state (:func:`mios.viz.seed.capture_start`, once per task — the capture
:class:`~mios.viz.seed.StartSeeds` made for memory when it runs) and tags the following rows
with the recording's number. The task engine's thread reports the task's end (its events). The
recorder's thread (``mios-recorder``) drains the ring every few ms into per-task backlogs, and
encodes the backlogs into the files as fast as it can, so a fast-mode task (sim time running
~20× the wall clock) loses no row even when encoding lags; the loop never waits on it.

Besides the channels (:mod:`mios.viz.channels`), each file holds metadata records: ``mios.task``
(robot, scene name, seed, parameters and placement, the task request, the poses of the objects
it uses, the daemon mode) and ``mios.start`` (the MuJoCo state spec, the state as base64 float64,
the robot time and offset, the limiters', sensing model's and gripper's state, the scene build's
fingerprint) when the file is opened, and ``mios.result`` (the TaskResult) when it is closed.
Those are what :mod:`mios.viz.resim` needs to re-simulate the task.
"""

from __future__ import annotations

import collections
import json
import logging
import os
import queue
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mios.errors import ConfigError
from mios.viz.channels import Channels, transition_message
from mios.viz.seed import capture_start, model_fingerprint, start_json, task_metadata
from mios.viz.tap import RowLayout, StateTap

log = logging.getLogger("mios.viz")
TF_EVERY = 10  # /tf at 1/10 of the loop rate (100 Hz at 1 kHz); the other channels every cycle
DRAIN_PERIOD_S = 0.005
ENCODE_BATCH = 200


@dataclass
class _Open:
    """A recording in progress (the recorder thread's own)."""

    tag: int
    task_uuid: str
    path: Path
    start: dict[str, Any]
    context: Any = None  # the foxglove Context: the channels close when it is dropped
    writer: Any = None
    channels: Channels | None = None
    backlog: collections.deque[np.ndarray] = field(default_factory=collections.deque)
    rows: int = 0
    finished: dict[str, Any] | None = None  # the TaskResult, once the engine reported the end
    end_count: int | None = None  # rows with an index below this belong to the task
    last_t: float = 0.0


class Recorder:
    """Records tasks of one daemon: every task (``record_all``) or those started with ``record``."""

    def __init__(
        self,
        runner: Any,
        body: Any,
        engine: Any,
        memory: Any,
        out_dir: str | os.PathLike[str],
        record_all: bool = False,
        robot: str = "mios",
        tap: StateTap | None = None,
        seeds: Any = None,
    ) -> None:
        self.out_dir = Path(out_dir)
        if record_all:  # --record DIR: a bad directory fails the start; else made at the first recording
            self._make_dir()
        self.runner, self.body, self.engine, self.memory = runner, body, engine, memory
        self.record_all = record_all
        self.robot = robot
        self.seeds = seeds  # mios.viz.seed.StartSeeds: its capture of the task's start is reused
        self.tap = tap or StateTap(body)
        self._own_tap = tap is None
        self._lock = threading.Lock()
        self._tags = 0
        self._switches = self.tap.transitions_queue()
        self._inbox: queue.SimpleQueue[tuple[str, Any]] = queue.SimpleQueue()
        self._running = threading.Event()
        self._thread: threading.Thread | None = None
        self._read = 0
        self.lost_rows = 0
        self.files: dict[str, Path] = {}  # task uuid -> file, for every recording closed
        self._closed_event = threading.Condition()
        self._unsubscribe: Any = None

    # --- lifecycle ---------------------------------------------------------------------------------
    def start(self) -> None:
        if self._thread is not None:
            return
        if self._own_tap:
            self.runner.on_cycle.append(self.tap.on_cycle)
        self.engine.on_task_start.append(self.on_task_start)
        self._unsubscribe = self.engine.subscribe(self._on_event)
        self._running.set()
        self._thread = threading.Thread(target=self._work, name="mios-recorder", daemon=True)
        self._thread.start()

    def close(self, timeout: float = 30.0) -> None:
        """Finish every open recording (the files are complete MCAP files afterwards)."""
        if self._thread is None:
            return
        self._inbox.put(("close", None))
        self._thread.join(timeout)
        self._thread = None
        if self._unsubscribe is not None:
            self._unsubscribe()
        for hooks, fn in ((self.engine.on_task_start, self.on_task_start),):
            if fn in hooks:
                hooks.remove(fn)
        if self._own_tap and self.tap.on_cycle in self.runner.on_cycle:
            self.runner.on_cycle.remove(self.tap.on_cycle)

    def _make_dir(self) -> None:
        try:
            self.out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(
                f"cannot create the recording directory {str(self.out_dir)!r}: {exc.strerror}", key="record"
            ) from None

    def path_for(self, task_uuid: str) -> Path:
        return self.out_dir / f"{task_uuid}.mcap"

    def wait_closed(self, task_uuid: str, timeout: float = 30.0) -> Path | None:
        """Block until the recording of ``task_uuid`` is complete on disk; its path (None if the
        task was not recorded or the timeout passed)."""
        with self._closed_event:
            self._closed_event.wait_for(lambda: task_uuid in self.files, timeout)
            return self.files.get(task_uuid)

    # --- loop thread -------------------------------------------------------------------------------
    def on_task_start(self, lp: Any, task: Any) -> None:
        """Engine hook on the loop thread, just before the task's first cycle."""
        if not (self.record_all or bool(getattr(task, "options", {}).get("record"))):
            return
        last = self.seeds.last if self.seeds is not None else None
        # the seed keeper's hook ran first (it captures every task): the same record, not a second
        start = last[1] if last is not None and last[0] == task.uuid else capture_start(lp, self.body)
        with self._lock:
            self._tags += 1
            tag = self._tags
        self.tap.tag = float(tag)
        self.tap.acquire()  # released when the file is closed
        self._inbox.put(("open", (tag, task, start, self.tap.count)))

    # --- engine thread -----------------------------------------------------------------------------
    def _on_event(self, event: Any) -> None:
        if event.kind == "finished" and event.result is not None:
            self._inbox.put(("finished", (event.task_uuid, dict(event.result), self.tap.count)))

    # --- recorder thread ---------------------------------------------------------------------------
    def _work(self) -> None:
        recs: dict[int, _Open] = {}
        by_uuid: dict[str, _Open] = {}
        closing = False
        while True:
            # rows below `end` were written after the inbox message of their recording was put
            # (the start hook puts it before the tap writes the first row with its tag): so the
            # inbox is read after `end`, and every row read belongs to a known recording
            end = self.tap.count
            items: list[tuple[str, Any]] = []
            try:
                items.append(self._inbox.get(timeout=DRAIN_PERIOD_S if recs else None))
                while True:
                    items.append(self._inbox.get_nowait())
            except queue.Empty:
                pass
            for kind, payload in items:
                if kind == "open":
                    tag, task, start, first = payload
                    if not recs:  # rows before this one belong to nobody
                        self._read = max(self._read, first)
                    rec = self._open(tag, task, start)
                    if rec is not None:
                        recs[tag] = rec
                        by_uuid[rec.task_uuid] = rec
                elif kind == "finished":
                    uuid, result, count = payload
                    rec = by_uuid.get(uuid)
                    if rec is not None:
                        rec.finished, rec.end_count = result, count
                elif kind == "close":
                    closing = True
            self._drain(recs, end)
            self._transitions(by_uuid)
            for rec in list(recs.values()):
                self._encode(rec, ENCODE_BATCH)
                if rec.finished is not None and not rec.backlog and self._read >= (rec.end_count or 0):
                    self._finish(rec)
                    recs.pop(rec.tag, None)
                    by_uuid.pop(rec.task_uuid, None)
            if closing:
                self._drain(recs, self.tap.count)
                self._transitions(by_uuid)
                for rec in list(recs.values()):
                    while rec.backlog:
                        self._encode(rec, 10_000)
                    self._finish(rec)
                return

    def _drain(self, recs: dict[int, _Open], end: int) -> None:
        tap = self.tap
        rows, first, lost = tap.read_since(self._read, end)
        if lost:
            self.lost_rows += lost
            log.warning("recorder: %d rows were overwritten before they could be read", lost)
        self._read = first + len(rows)
        if not len(rows) or not recs:
            return
        tags = rows[:, tap.layout.TAG]
        idx = np.arange(first, first + len(rows))
        for tag, rec in recs.items():
            sel = tags == tag
            if rec.end_count is not None:
                sel &= idx < rec.end_count
            if sel.any():
                rec.backlog.append(rows[sel])

    def _transitions(self, by_uuid: dict[str, _Open]) -> None:
        while True:
            try:
                tr = self._switches.get_nowait()
            except queue.Empty:
                return
            rec = by_uuid.get(tr.task_uuid)
            if rec is not None and rec.channels is not None:
                rec.channels.log_skill(tr.time_s, transition_message(tr))

    def _open(self, tag: int, task: Any, start: dict[str, Any]) -> _Open | None:
        import foxglove

        path = self.path_for(task.uuid)
        rec = _Open(tag, task.uuid, path, start)
        try:
            self._make_dir()
            ctx = rec.context = foxglove.Context()
            rec.writer = foxglove.open_mcap(str(path), allow_overwrite=True, context=ctx)
            rec.channels = Channels(ctx, self.tap.body_names(), self.tap.body_parents(), qpos=True)
            rec.writer.write_metadata("mios.task", self._task_metadata(task))
            js = start_json(start)
            fingerprint = (
                self.seeds.fingerprint(start["model"])
                if self.seeds is not None
                else model_fingerprint(start["model"])
            )
            rec.writer.write_metadata(
                "mios.start",
                {
                    "state_spec": str(js["state_spec"]),
                    "state": js["state"],
                    "time_s": repr(js["time_s"]),
                    "time_offset_s": repr(js["time_offset_s"]),
                    "torques": json.dumps(js["torques"]),
                    "gripper": json.dumps(js["gripper"]),
                    "fingerprint": fingerprint,
                    "nq": str(start["nq"]),
                    "nbody": str(start["nbody"]),
                },
            )
            rec.channels.log_skill(start["time_s"], f"task {task.uuid} started: {_skill_list(task)}")
        except Exception:
            log.exception("recorder: cannot open %s", path)
            self._release()
            return None
        log.info("recording task %s to %s", task.uuid, path)
        return rec

    def _task_metadata(self, task: Any) -> dict[str, str]:
        md = task_metadata(task, self.body, self.memory)
        return {
            "task_uuid": task.uuid,
            "robot": self.robot,
            "scene": json.dumps(md["scene"]),
            "request": json.dumps(md["request"]),
            "objects": json.dumps(md["objects"], default=str),
            "skill_defaults": json.dumps(md["skill_defaults"], default=str),
            "mode": str(getattr(self.runner, "mode", "")),
            "dt_s": repr(float(self.body.dt_s)),
            "tf_every": str(TF_EVERY),
        }

    def _encode(self, rec: _Open, budget: int) -> None:
        ch = rec.channels
        if ch is None:
            rec.backlog.clear()
            return
        L: RowLayout = self.tap.layout
        n = 0
        while rec.backlog and n < budget:
            block = rec.backlog[0]
            take = min(len(block), budget - n)
            for row in block[:take]:
                ch.log_row(row, L, with_tf=rec.rows % TF_EVERY == 0)
                rec.rows += 1
                rec.last_t = float(row[L.TIME])
            n += take
            if take == len(block):
                rec.backlog.popleft()
            else:
                rec.backlog[0] = block[take:]

    def _finish(self, rec: _Open) -> None:
        try:
            if rec.channels is not None and rec.finished is not None:
                res = rec.finished
                err = res.get("error")
                msg = f"task {rec.task_uuid} {res.get('state')}"
                if err:
                    msg += f": {err.get('code')}: {err.get('message')}"
                rec.channels.log_skill(rec.last_t, msg, error=bool(err) and res.get("state") == "failed")
            if rec.writer is not None:
                if rec.finished is not None:
                    rec.writer.write_metadata("mios.result", {"result": json.dumps(rec.finished)})
                rec.writer.close()
        except Exception:
            log.exception("recorder: closing %s failed", rec.path)
        log.info("recording of task %s closed: %s (%d rows)", rec.task_uuid, rec.path, rec.rows)
        self._release()
        with self._closed_event:
            self.files[rec.task_uuid] = rec.path
            self._closed_event.notify_all()

    def _release(self) -> None:
        self.tap.release()


def _skill_list(task: Any) -> str:
    return ", ".join(r.skill for r in task.requests)
