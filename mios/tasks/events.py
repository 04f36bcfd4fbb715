"""Task events for the interface layer: ``started``, ``skill`` (switched), ``finished``, ``error``.

Subscribers are plain callables, called on the task engine's thread (never the loop's) in the order
the events happened. A subscriber that needs asyncio should hop over with
``loop.call_soon_threadsafe``. A subscriber that raises is logged and kept.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

log = logging.getLogger("mios.tasks")

EVENT_KINDS = ("started", "skill", "finished", "error")


@dataclass(frozen=True)
class TaskEvent:
    kind: str  # one of EVENT_KINDS
    task_uuid: str
    wall_time: float  # unix s when the engine handled it
    skill_index: int | None = None  # started / skill: the skill running now
    skill: str | None = None  # its instance name
    robot_time: float | None = None  # s of robot time when it happened (started / skill)
    state: str | None = None  # finished / error: the task's final state
    error: Mapping[str, Any] | None = None
    result: Mapping[str, Any] | None = None  # finished: the TaskResult

    def to_dict(self) -> dict[str, Any]:
        d = {
            "event": self.kind,
            "task_uuid": self.task_uuid,
            "wall_time": self.wall_time,
            "skill_index": self.skill_index,
            "skill": self.skill,
            "robot_time": self.robot_time,
            "state": self.state,
            "error": None if self.error is None else dict(self.error),
        }
        return {k: v for k, v in d.items() if v is not None}


class EventHub:
    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._subscribers: list[Callable[[TaskEvent], None]] = []

    def subscribe(self, callback: Callable[[TaskEvent], None]) -> Callable[[], None]:
        with self._lock:
            self._subscribers.append(callback)

        def unsubscribe() -> None:
            with self._lock:
                if callback in self._subscribers:
                    self._subscribers.remove(callback)

        return unsubscribe

    def emit(self, event: TaskEvent) -> None:
        with self._lock:
            subscribers = list(self._subscribers)
        for cb in subscribers:
            try:
                cb(event)
            except Exception:
                log.exception("task event subscriber %r failed on %s", cb, event.kind)
