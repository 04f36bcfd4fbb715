"""The task engine: validated task submission, a queue, stop, recovery, results and events.

Threads:

- callers (the asyncio interface thread, tests) call :meth:`TaskEngine.submit`, :meth:`stop`,
  :meth:`clear_error`, :meth:`wait`, … — all thread-safe;
- the core loop's thread starts and stops activities (through ``LoopRunner.submit``) and reports
  a task's skill switches and its end from a per-cycle hook that costs two attribute reads while a
  task runs (no I/O, no locks: it only appends to a ``SimpleQueue``);
- the engine's own thread (``mios-tasks``) turns those reports into results, writes them to
  memory (``put_result``; ``task_started``/``task_finished`` around each task), completes the
  waiters, calls the event subscribers and starts the next queued task.

Semantics (chosen for a robot user):

- ``submit(skills, queue=False)`` while a task runs (or waits in the queue) is refused with
  :class:`TaskError` — a new task never silently replaces a moving one; pass ``queue=True`` to
  append, or stop first. In the error or locked mode a task is refused unless it is queued behind
  a running one.
- ``stop()`` stops the running task now (the arm holds where it is; state ``stopped``); the next
  queued task then starts, as in MIOS, unless ``empty_queue=True``. ``stop(uuid)`` of a queued
  task removes it from the queue (state ``stopped``, no skill ran).
- A failed skill ends its task (state ``failed``, the skill's error); the queue goes on. A safety
  stop of the core loop (error mode) fails the task with the loop's fault and cancels the queue
  (state ``stopped``, error ``queue_cancelled``): nothing moves again before ``clear_error``.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import logging
import queue as queue_mod
import threading
import time
import uuid as uuid_mod
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any

from mios.core.loop import CoreLoop
from mios.core.runner import LoopRunner
from mios.errors import MiosError, TaskError
from mios.memory import Memory
from mios.skills.registry import SkillRegistry, default_registry
from mios.tasks.activity import TaskActivity
from mios.tasks.events import EventHub, TaskEvent
from mios.tasks.task import (
    FAILED,
    QUEUED,
    RUNNING,
    STOPPED,
    Task,
    TaskEnd,
    build_result,
    never_ran_result,
)
from mios.tasks.validation import finite_json, prepare_task

log = logging.getLogger("mios.tasks")
_STOP = object()


class TaskEngine:
    def __init__(
        self,
        runner: LoopRunner,
        memory: Memory,
        registry: SkillRegistry | None = None,
        keep_tasks: int = 1000,
    ) -> None:
        self.runner = runner
        self.memory = memory
        self.registry = registry or default_registry()
        self.events = EventHub()
        self._keep = keep_tasks
        self._lock = threading.RLock()
        self._tasks: dict[str, Task] = {}
        self._finished: collections.deque[str] = collections.deque()
        self._queue: collections.deque[Task] = collections.deque()
        self._current: Task | None = None
        self._reports: queue_mod.SimpleQueue[Any] = queue_mod.SimpleQueue()
        # loop-thread state (only the loop thread writes these two)
        self._active: TaskActivity | None = None
        self._seen_index = 0
        self._thread: threading.Thread | None = None
        # called on the loop thread just before a task's first cycle, as hook(loop, task): keep
        # them short (the recorder captures the simulation state here, once per task)
        self.on_task_start: list[Callable[[CoreLoop, Task], None]] = []

    # --- lifecycle ---------------------------------------------------------------------------------
    def start(self) -> None:
        if self._thread is not None:
            return
        self.runner.on_cycle.append(self._on_cycle)
        self._thread = threading.Thread(target=self._work, name="mios-tasks", daemon=True)
        self._thread.start()

    def close(self, timeout: float = 5.0) -> None:
        """Stop the running task, cancel the queue, deliver the results, stop the engine thread."""
        if self._thread is None:
            return
        with contextlib.suppress(Exception):
            self.stop(empty_queue=True).result(timeout)
        deadline = time.monotonic() + timeout
        while self.current is not None and time.monotonic() < deadline:
            time.sleep(0.002)
        self._reports.put(_STOP)
        self._thread.join(max(0.1, deadline - time.monotonic()))
        self._thread = None
        with contextlib.suppress(ValueError):
            self.runner.on_cycle.remove(self._on_cycle)

    # --- queries -----------------------------------------------------------------------------------
    @property
    def current(self) -> str | None:
        with self._lock:
            return None if self._current is None else self._current.uuid

    @property
    def queued(self) -> list[str]:
        with self._lock:
            return [t.uuid for t in self._queue]

    @property
    def busy(self) -> bool:
        with self._lock:
            return self._current is not None or bool(self._queue)

    def result(self, task_uuid: str) -> dict[str, Any]:
        """The TaskResult now (``running`` until done). Unknown id: TaskError."""
        with self._lock:
            task = self._tasks.get(task_uuid)
            if task is not None:
                return task.snapshot()
        stored = self.memory.get_result(task_uuid)
        if stored is None:
            raise TaskError(f"unknown task {task_uuid!r}", field="task_uuid")
        return {k: v for k, v in stored.items() if k not in ("robot", "seq", "updated_at")}

    async def wait(self, task_uuid: str, timeout: float | None = None) -> dict[str, Any]:
        """Await the task's end without blocking the event loop; ``running`` result on timeout."""
        with self._lock:
            task = self._tasks.get(task_uuid)
        if task is None:
            return await asyncio.to_thread(self.result, task_uuid)
        if not task.future.done():
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(asyncio.shield(asyncio.wrap_future(task.future)), timeout)
        with self._lock:
            return task.snapshot()

    def wait_sync(self, task_uuid: str, timeout: float | None = None) -> dict[str, Any]:
        with self._lock:
            task = self._tasks.get(task_uuid)
        if task is None:
            return self.result(task_uuid)
        with contextlib.suppress(TimeoutError):
            task.future.result(timeout)
        with self._lock:
            return task.snapshot()

    def task(self, task_uuid: str) -> Task | None:
        """The engine's own record of a task it still keeps (the newest ``keep_tasks``), or None."""
        with self._lock:
            return self._tasks.get(task_uuid)

    def subscribe(self, callback: Callable[[TaskEvent], None]) -> Callable[[], None]:
        """Call ``callback(event)`` (on the engine thread) for every task event; returns unsubscribe."""
        return self.events.subscribe(callback)

    # --- commands ----------------------------------------------------------------------------------
    def submit(
        self, skills: Any, queue: bool = False, name: str | None = None, options: dict[str, Any] | None = None
    ) -> str:
        """Validate every skill (nothing moves on a bad request), then start or enqueue the task.
        ``options`` (e.g. ``{"record": True}``) travel with the task to the start hooks."""
        requests, instances = prepare_task(skills, self.registry, self.memory)
        with self._lock:
            if self._thread is None:
                raise TaskError("the task engine is not running")
            busy = self._current is not None or bool(self._queue)
            if busy and not queue:
                raise TaskError(
                    f"task {self._current.uuid if self._current else self._queue[0].uuid} is running; "
                    "pass queue=true to queue this one, or stop_task first",
                    running=self.current,
                )
            if not busy:
                self._check_ready()
            task = Task(str(uuid_mod.uuid4()), requests, instances, name)
            task.options = dict(options or {})
            self._tasks[task.uuid] = task
            if busy:
                self._queue.append(task)
            else:
                self._launch(task)
        log.info("task %s %s: %s", task.uuid, "queued" if busy else "started", [r.skill for r in requests])
        return task.uuid

    def stop(self, task_uuid: str | None = None, empty_queue: bool = False) -> Future[bool]:
        """Stop the given (queued or running) or the current task; True if a task was stopped."""
        stopped_queued: list[Task] = []
        with self._lock:
            if task_uuid is not None and task_uuid not in self._tasks:
                raise TaskError(f"unknown task {task_uuid!r}", field="task_uuid")
            if empty_queue:
                stopped_queued = list(self._queue)
                self._queue.clear()
            target = self._current if task_uuid is None else self._tasks[task_uuid]
            if target is not None and target.state == QUEUED and target in self._queue:
                self._queue.remove(target)
                stopped_queued.append(target)
        for t in stopped_queued:
            self._finish_unstarted(t, STOPPED, "stopped", "stopped in the queue before it started")
        if target is None or target.state != RUNNING:
            fut: Future[bool] = Future()
            fut.set_result(bool(stopped_queued) and (task_uuid is None or target in stopped_queued))
            return fut
        return self.runner.submit(lambda: self._stop_on_loop(target.uuid))

    def clear_error(self) -> Future[str]:
        """Leave the loop's error mode (the arm holds where it is); returns the new mode."""

        def clear() -> str:
            lp = self.runner.loop
            if lp.fault is not None:
                lp.clear_error()
            return lp.mode

        return self.runner.submit(clear)

    # --- internals: caller side --------------------------------------------------------------------
    def _check_ready(self) -> None:
        lp = self.runner.loop
        fault = lp.fault
        if fault is not None:
            raise TaskError(
                f"the robot is in error ({fault.code}: {fault.message}); call clear_error first",
                mode="error",
            )
        if lp.percept.brakes_locked:
            raise TaskError("the brakes are locked; call unlock_brakes first", mode="locked")

    def _launch(self, task: Task) -> None:
        """Under the lock: make ``task`` current and have the loop thread start it."""
        self._current = task
        task.state = RUNNING
        task.started_at = time.time()
        with contextlib.suppress(MiosError):
            self.memory.task_started()
        act = TaskActivity(task.uuid, task.skills, name=task.name or "task")
        self.runner.submit(lambda: self._start_on_loop(task, act))

    # --- internals: loop thread --------------------------------------------------------------------
    def _start_on_loop(self, task: Task, act: TaskActivity) -> None:
        lp = self.runner.loop
        if lp.fault is not None or lp.percept.brakes_locked:
            why = "the robot is in error" if lp.fault is not None else "the brakes are locked"
            self._reports.put(("refused", task, why))
            return
        for hook in self.on_task_start:
            try:
                hook(lp, task)
            except Exception:
                log.exception("task start hook %r failed", hook)
        lp.start_activity(act)
        if lp.activity is not act:
            self._reports.put(("refused", task, "the task's activity failed to start"))
            return
        self._active = act
        self._seen_index = 0
        self._reports.put(("started", task, lp.percept.time_s))

    def _stop_on_loop(self, task_uuid: str) -> bool:
        act = self._active
        lp = self.runner.loop
        if act is None or act.task_uuid != task_uuid or lp.activity is not act:
            return False
        act.stop_requested = True
        lp.stop_activity("stopped by request")
        self._on_cycle(lp)  # report the end now (the runner's hook would see it after the next step)
        return True

    def _on_cycle(self, lp: CoreLoop) -> None:
        act = self._active
        if act is None:
            return
        if lp.activity is act:
            if act.index != self._seen_index:
                self._seen_index = act.index
                self._reports.put(("skill", act.task_uuid, act.index, lp.percept.time_s))
            return
        self._active = None
        metrics: dict[str, float] = {}
        scene_metrics = getattr(lp.body, "scene_metrics", None)
        if scene_metrics is not None:
            try:
                metrics = {str(k): float(v) for k, v in scene_metrics().items()}
            except Exception:
                log.exception("scene_metrics failed")
        physics: dict[str, Any] | None = None
        scene_physics = getattr(lp.body, "scene_physics", None)
        if scene_physics is not None:
            try:
                physics = scene_physics()
            except Exception:
                log.exception("scene_physics failed")
        end = TaskEnd(
            records=tuple(act.records),
            stop_requested=act.stop_requested,
            fault=None if lp.fault is None else lp.fault.to_dict(),
            t_start_s=act.t_start_s,
            t_end_s=act.t_end_s if act.records else lp.percept.time_s,
            metrics=metrics,
            physics=physics,
        )
        self._reports.put(("ended", act.task_uuid, end))

    # --- internals: engine thread ------------------------------------------------------------------
    def _work(self) -> None:
        while True:
            item = self._reports.get()
            if item is _STOP:
                return
            try:
                self._handle(item)
            except Exception:
                log.exception("task engine: handling %r failed", item[0])

    def _handle(self, item: tuple[Any, ...]) -> None:
        kind = item[0]
        if kind == "started":
            task: Task = item[1]
            self.events.emit(
                TaskEvent(
                    "started",
                    task.uuid,
                    time.time(),
                    skill_index=0,
                    skill=task.requests[0].name,
                    robot_time=item[2],
                )
            )
        elif kind == "skill":
            with self._lock:
                task = self._tasks[item[1]]
                task.skill_index = item[2]
            if item[2] < len(task.requests):
                req = task.requests[item[2]]
                self.events.emit(
                    TaskEvent(
                        "skill",
                        task.uuid,
                        time.time(),
                        skill_index=item[2],
                        skill=req.name,
                        robot_time=item[3],
                    )
                )
        elif kind == "refused":
            self._finish_unstarted(item[1], FAILED, "not_started", item[2])
            self._next(cancel=self.runner.loop.fault is not None)
        elif kind == "ended":
            end: TaskEnd = item[2]
            with self._lock:
                task = self._tasks[item[1]]
                task.finished_at = time.time()
                result = finite_json(build_result(task, end))
            self._complete(task, result)
            self._next(cancel=end.fault is not None)

    def _complete(self, task: Task, result: dict[str, Any]) -> None:
        with self._lock:
            task.result = result
            task.state = result["state"]
            if self._current is task:
                self._current = None
            self._finished.append(task.uuid)
            while len(self._finished) > self._keep:
                self._tasks.pop(self._finished.popleft(), None)
        try:
            self.memory.put_result(result)
        except MiosError as exc:
            log.error("task %s: result not stored: %s", task.uuid, exc)
        with contextlib.suppress(MiosError):
            self.memory.task_finished()
        log.info(
            "task %s %s (%.3f s)%s",
            task.uuid,
            result["state"],
            result["duration"],
            f": {result['error']['message']}" if result["error"] else "",
        )
        if result["state"] == FAILED:
            self.events.emit(TaskEvent("error", task.uuid, time.time(), state=FAILED, error=result["error"]))
        self.events.emit(
            TaskEvent(
                "finished",
                task.uuid,
                time.time(),
                state=result["state"],
                error=result["error"],
                result=result,
            )
        )
        task.future.set_result(result)

    def _finish_unstarted(self, task: Task, state: str, code: str, message: str) -> None:
        was_current = False
        with self._lock:
            if task.done:
                return
            was_current = self._current is task
            task.finished_at = time.time()
            result = never_ran_result(task, state, code, message)
        if was_current:
            self._complete(task, result)
            return
        with self._lock:  # never started: no task_started() to balance
            task.result = result
            task.state = state
            self._finished.append(task.uuid)
        try:
            self.memory.put_result(result)
        except MiosError as exc:
            log.error("task %s: result not stored: %s", task.uuid, exc)
        self.events.emit(
            TaskEvent("finished", task.uuid, time.time(), state=state, error=result["error"], result=result)
        )
        task.future.set_result(result)

    def _next(self, cancel: bool) -> None:
        with self._lock:
            if self._current is not None:
                return
            if cancel:
                cancelled = list(self._queue)
                self._queue.clear()
                nxt = None
            else:
                cancelled = []
                nxt = self._queue.popleft() if self._queue else None
                if nxt is not None:
                    self._launch(nxt)
        for t in cancelled:
            self._finish_unstarted(
                t, STOPPED, "queue_cancelled", "not started: the previous task ended in a safety stop"
            )
        if nxt is not None:
            log.info("task %s started from the queue", nxt.uuid)
