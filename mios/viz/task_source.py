"""A finished task from the daemon's memory: its start record (re-simulation seed) and its result.

``mios render --task UUID`` without a recording reads the daemon's long-term store directly — the
embedded SQLite file of ``--data-dir`` (default: the daemon's default data dir for ``--name``) or
the MongoDB of ``--db`` — while the daemon runs or after it stopped (SQLite's WAL lets a reader in
next to the writer). Nothing is written to the store. With ``--url`` (a running daemon), the
daemon is asked where its memory is (``get_state``'s ``memory``) and whether it knows the task.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any, Protocol

from mios.errors import ValidationError

WAIT_WRITTEN_S = 2.0  # a task that finished a moment ago: its documents are written between tasks


class _Caller(Protocol):
    def call(self, method: str, params: dict[str, Any] | None = None) -> Any: ...


def locate_memory(url: str, task_uuid: str, client: _Caller) -> tuple[str | None, str | None, dict[str, Any]]:
    """``(data_dir, db, result)`` of the running daemon at ``url``, asked through ``client`` (a
    JSON-RPC client connected to it; the caller owns the connection, so this layer does not
    depend on the interface's): where its long-term store is, and the task's result as the daemon
    answers it (an unknown task is the daemon's own error)."""
    result = client.call("wait_for_task", {"task_uuid": task_uuid, "timeout": 0})
    memory = client.call("get_state").get("memory") or {}
    backend, location = memory.get("backend"), str(memory.get("location") or "")
    if backend == "sqlite":
        if not os.path.isfile(location):
            raise ValidationError(
                "url",
                f"the daemon at {url} keeps its memory in {location!r} on its own host, not readable "
                "here: run mios render there, or pass --data-dir / --db",
            )
        return str(Path(location).parent), None, result
    if backend == "mongodb":
        if ":***@" in location:
            raise ValidationError(
                "url", f"the daemon's MongoDB needs credentials ({location}): pass --db with them"
            )
        return None, location, result
    raise ValidationError(
        "url", f"the daemon at {url} has no long-term memory ({backend or 'ram only'}): nothing is stored"
    )


def open_task_store(name: str, data_dir: str | None = None, db: str | None = None) -> Any:
    """The daemon's long-term store, opened for reading (an absent SQLite file is an error, not
    an empty store created in the wrong place)."""
    from mios.memory import default_data_dir, open_store
    from mios.memory.sqlite_store import DB_FILE

    if db is None:
        base = Path(data_dir) if data_dir else default_data_dir(name)
        if not (base / DB_FILE).is_file():
            raise ValidationError(
                "data_dir",
                f"no daemon memory at {str(base)!r} (no {DB_FILE}): pass the daemon's --data-dir "
                "(or --db for a MongoDB daemon) and its --name",
            )
        data_dir = str(base)
    store = open_store(name, db=db, data_dir=data_dir)
    store.open()
    return store


def load_task(
    task_uuid: str, name: str = "mios", data_dir: str | None = None, db: str | None = None
) -> tuple[Any, dict[str, Any] | None]:
    """``(StartSeed, TaskResult or None)`` of a task in the daemon's memory; ValidationError naming
    what is missing (unknown task, no start record, a task that never started, a real robot)."""
    from mios.viz.seed import StartSeed

    store = open_task_store(name, data_dir, db)
    try:
        deadline = time.monotonic() + WAIT_WRITTEN_S
        while True:
            doc = store.get("task_starts", task_uuid)
            result = store.get("results", task_uuid)
            if doc is not None or result is not None or time.monotonic() > deadline:
                break
            time.sleep(0.1)
    finally:
        store.close()
    where = f"robot {name!r}'s memory ({store.location})"
    if doc is None and result is None:
        raise ValidationError("task_uuid", f"unknown task {task_uuid!r} in {where}")
    if doc is None:
        if result is not None and result.get("started_at") is None:
            raise ValidationError(
                "task_uuid",
                f"task {task_uuid} never started ({result.get('state')}: "
                f"{(result.get('error') or {}).get('message', '')}): there is nothing to render",
            )
        raise ValidationError(
            "task_uuid",
            f"task {task_uuid} has no start record in {where}: it ran before the daemon kept one for "
            "every task, and it was not recorded (record tasks with start_task {record: true} or "
            "mios serve --record DIR)",
        )
    return StartSeed.from_document(doc), result


def render_from_memory(
    task_uuid: str,
    out: str | os.PathLike[str],
    name: str = "mios",
    data_dir: str | None = None,
    db: str | None = None,
    **kw: Any,
) -> dict[str, Any]:
    """Re-simulate a finished task from the daemon's memory and render it (see
    :func:`mios.viz.render.render_task`); the answer adds ``agreement`` with the stored result."""
    from mios.viz.render import render_task

    seed, result = load_task(task_uuid, name, data_dir, db)
    return render_task(seed, out, result=result, **kw)
