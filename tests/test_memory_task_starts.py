"""Task start records (re-simulation seeds, ``mios.viz.seed``) in memory, on both long-term
backends: they survive a restart, are read from the store once RAM let them go, are validated and
bounded in size, and are not loaded into RAM at start."""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from mios.errors import ValidationError
from mios.memory import Memory, MongoStore, SqliteStore
from mios.memory.documents import MAX_TASK_START_BYTES
from mios.memory.memory import STARTS_IN_RAM

try:
    from tests.mongo_server import mongo_server  # mongo_server: a fixture
except ImportError:  # pytest run without the repo root on sys.path
    from mongo_server import mongo_server  # type: ignore[no-redef]  # noqa: F401

ROBOT = "panda_1"


def start_doc(i: int, **kw: Any) -> dict[str, Any]:
    doc: dict[str, Any] = {
        "task_uuid": f"task-{i:04d}-{uuid.uuid4().hex[:6]}",
        "format": 1,
        "simulated": True,
        "task_json": '{"scene": {"scene": "insertion"}, "objects": {"a.b": null}}',
        "start": {"state_spec": 8191, "state": "AAAA", "time_s": 0.5 + i, "torques": {"x": [0.0, 1.5]}},
        "model": {"nq": 16, "nbody": 20, "fingerprint": "abc"},
    }
    doc.update(kw)
    return doc


@pytest.fixture(params=["sqlite", "mongodb"])
def open_memory(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[Any]:
    uri = ""
    if request.param == "mongodb":
        uri = request.getfixturevalue("mongo_server").uri(f"t_{uuid.uuid4().hex[:12]}")
    opened: list[Memory] = []

    def make(**kw: Any) -> Memory:
        store = SqliteStore(tmp_path / "data", ROBOT) if request.param == "sqlite" else MongoStore(uri, ROBOT)
        m = Memory(ROBOT, store, **kw)
        opened.append(m)
        return m

    yield make
    for m in opened:
        m.close(timeout=2.0)


def test_start_records_survive_restart_and_leave_ram(open_memory: Any) -> None:
    m = open_memory()
    docs = [start_doc(i) for i in range(STARTS_IN_RAM + 10)]
    for d in docs:
        m.put_task_start(d)
    assert m.get_task_start(docs[-1]["task_uuid"])["start"] == docs[-1]["start"]
    assert m.flush(10)
    m.put_task_start(start_doc(999))  # evicts the durable oldest beyond the RAM bound
    assert len(m._starts) <= STARTS_IN_RAM
    old = m.get_task_start(docs[0]["task_uuid"])  # from the store
    assert old is not None and old["task_json"] == docs[0]["task_json"]
    assert m.close(10).ok
    m2 = open_memory()
    assert len(m2._starts) == 0  # not loaded at start: read on demand
    got = m2.get_task_start(docs[3]["task_uuid"])
    assert got is not None and got["model"] == docs[3]["model"] and got["simulated"] is True
    assert m2.get_task_start("no-such-task") is None


def test_start_records_are_validated_and_bounded(open_memory: Any) -> None:
    m = open_memory()
    with pytest.raises(ValidationError, match="task_uuid"):
        m.put_task_start(start_doc(1, task_uuid=""))
    with pytest.raises(ValidationError, match="format"):
        m.put_task_start({"task_uuid": "t1", "simulated": True})
    big = start_doc(2, task_json="x" * (MAX_TASK_START_BYTES + 1))
    with pytest.raises(ValidationError, match=f"more than {MAX_TASK_START_BYTES}"):
        m.put_task_start(big)
    assert m.get_task_start(big["task_uuid"]) is None  # a refused document changes nothing


def test_the_store_keeps_only_the_newest_start_records(open_memory: Any) -> None:
    m = open_memory(task_starts_kept=5)
    docs = [start_doc(i) for i in range(8)]
    for d in docs:
        m.put_task_start(d)
    assert m.flush(10)
    assert m._store is not None and m._store.keys("task_starts") == [d["task_uuid"] for d in docs[3:]]
    assert m.get_task_start(docs[2]["task_uuid"]) is None  # deleted, in RAM and in the store
    assert m.get_task_start(docs[3]["task_uuid"]) is not None
    assert m.close(10).ok
    m2 = open_memory(task_starts_kept=3)  # a smaller bound: the oldest go at the load
    assert m2.flush(10)
    assert m2._store is not None and m2._store.keys("task_starts") == [d["task_uuid"] for d in docs[5:]]
