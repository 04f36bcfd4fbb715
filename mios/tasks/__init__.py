"""mios.tasks: the task engine (thesis: MIOS task module) — tasks as sequences of skills, a queue,
stop/recovery, TaskResults in memory and events for the interface layer."""

from __future__ import annotations

from mios.tasks.activity import TaskActivity
from mios.tasks.engine import TaskEngine
from mios.tasks.events import EVENT_KINDS, TaskEvent
from mios.tasks.task import FINAL_STATES, SkillRequest, Task, TaskEnd, aggregate_cost, build_result
from mios.tasks.validation import prepare_task

__all__ = [
    "EVENT_KINDS",
    "FINAL_STATES",
    "SkillRequest",
    "Task",
    "TaskActivity",
    "TaskEnd",
    "TaskEngine",
    "TaskEvent",
    "aggregate_cost",
    "build_result",
    "prepare_task",
]
