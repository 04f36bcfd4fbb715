"""Outages of the long-term store: nothing lost, order kept, the caller never waits."""

from __future__ import annotations

import threading
import time
import uuid
from pathlib import Path
from typing import Any

import pymongo
import pytest

from mios.errors import StoreUnavailable
from mios.memory import Memory, MongoStore, SqliteStore, WriteOp

try:
    from tests.mongo_server import JongoServer, free_port, require_jongodb
    from tests.test_memory import ROBOT, pose, result
except ImportError:  # pytest run without the repo root on sys.path
    from mongo_server import JongoServer, free_port, require_jongodb  # type: ignore[no-redef]
    from test_memory import ROBOT, pose, result  # type: ignore[no-redef]


def mongo_results(uri: str) -> list[dict[str, Any]]:
    client: pymongo.MongoClient[dict[str, Any]] = pymongo.MongoClient(uri, serverSelectionTimeoutMS=2000)
    try:
        return list(client.get_default_database()["results"].find({"robot": ROBOT}).sort("seq", 1))
    finally:
        client.close()


@pytest.fixture
def server() -> Any:
    s = JongoServer(require_jongodb()).start()
    yield s
    s.stop()


def test_mongodb_outage_during_a_series_of_tasks_loses_nothing(server: JongoServer) -> None:
    uri = server.uri("outage")
    m = Memory(ROBOT, MongoStore(uri, ROBOT, timeout_s=0.3), retry_max_s=0.3)
    try:
        before = [result(i) for i in range(5)]
        for r in before:
            m.put_result(r)
        assert m.flush(10.0) and len(mongo_results(uri)) == 5

        server.stop()  # the database dies between two tasks
        during = [result(i) for i in range(5, 25)]
        worst = 0.0
        for r in during:
            m.task_started()
            t0 = time.perf_counter()
            m.put_result(r)
            worst = max(worst, time.perf_counter() - t0)
            m.task_finished()  # the writer tries, fails, backs off: in its own thread
        m.set_object({"name": "hole", "O_T_OB": pose()})
        assert worst < 0.05, f"put_result blocked for {worst * 1e3:.1f} ms during the outage"
        assert m.flush(timeout=0.8) is False
        st = m.status()
        assert st["connected"] is False and st["queued"] == 21 and st["last_error"], st
        # short-term memory keeps serving everything
        assert [r["task_uuid"] for r in m.recent_results(25)] == [
            r["task_uuid"] for r in reversed(before + during)
        ]

        server.start()  # the same port; the in-memory server comes back empty
        assert m.flush(timeout=20.0), m.status()
        st = m.status()
        assert st["connected"] is True and st["queued"] == 0
        stored = mongo_results(uri)
        assert [d["task_uuid"] for d in stored] == [r["task_uuid"] for r in during]  # all, in order
        assert [d["seq"] for d in stored] == sorted(d["seq"] for d in stored)
        assert stored[3]["cost"] == during[3]["cost"]
        m.put_result(result(99))
        assert m.flush(5.0) and len(mongo_results(uri)) == 21
    finally:
        m.close(timeout=2.0)


def test_mongodb_unreachable_at_start_then_back() -> None:
    binary = require_jongodb()
    port = free_port()
    uri = f"mongodb://127.0.0.1:{port}/late"
    t0 = time.monotonic()
    m = Memory(ROBOT, MongoStore(uri, ROBOT, timeout_s=0.3), retry_max_s=0.3)
    try:
        assert time.monotonic() - t0 < 3.0
        assert m.status()["connected"] is False and "unreachable" in str(m.status()["last_error"])
        m.set_object({"name": "button", "O_T_OB": pose()})
        seq = m.put_result(result(1))
        assert m.get_object("button").name == "button" and m.recent_results(1)[0]["seq"] == seq
        server = JongoServer(binary, port).start()
        try:
            assert m.flush(timeout=20.0), m.status()
            assert [d["seq"] for d in mongo_results(uri)] == [seq]
            assert m.status()["connected"] is True
        finally:
            m.close(timeout=5.0)
            server.stop()
    finally:
        m.close(timeout=1.0)


def test_close_reports_what_could_not_be_written(server: JongoServer) -> None:
    m = Memory(ROBOT, MongoStore(server.uri("close"), ROBOT, timeout_s=0.3), retry_max_s=0.3)
    server.stop()
    r = result(7)
    m.put_result(r)
    t0 = time.monotonic()
    report = m.close(timeout=1.0)
    assert time.monotonic() - t0 < 3.0
    assert not report.ok and report.unwritten == (f"results/{r['task_uuid']}",) and report.last_error


class FlakyStore(SqliteStore):
    """A real sqlite store that is "unreachable" while ``down`` is set; records the writing threads."""

    def __init__(self, data_dir: Path, robot: str) -> None:
        super().__init__(data_dir, robot)
        self.down = threading.Event()
        self.writer_threads: set[str] = set()

    def _check(self) -> None:
        if self.down.is_set():
            raise StoreUnavailable("simulated outage")

    def open(self) -> None:
        self._check()
        super().open()

    def load(self, kind: Any) -> list[dict[str, Any]]:
        self._check()
        return super().load(kind)

    def write(self, ops: list[WriteOp]) -> None:
        self.writer_threads.add(threading.current_thread().name)
        self._check()
        super().write(ops)


def test_embedded_store_late_load_keeps_newer_session_writes(tmp_path: Path) -> None:
    a = Memory(ROBOT, SqliteStore(tmp_path, ROBOT))
    a.set_object({"name": "hole", "O_T_OB": pose(0.4)})
    a.set_object({"name": "peg", "O_T_OB": pose(0.1)})
    old = [result(i) for i in range(3)]
    for r in old:
        a.put_result(r)
    assert a.close().ok

    store = FlakyStore(tmp_path, ROBOT)
    store.down.set()
    b = Memory(ROBOT, store, retry_initial_s=0.01, retry_max_s=0.05)
    try:
        assert b.status()["connected"] is False and b.list_objects() == []
        b.set_object({"name": "peg", "O_T_OB": pose(0.2)})  # newer than what is stored
        new = result(10)
        b.put_result(new)
        store.down.clear()
        assert b.flush(10.0)
        assert b.get_object("hole").pose[0, 3] == pytest.approx(0.4)  # loaded late
        assert b.get_object("peg").pose[0, 3] == pytest.approx(0.2)  # not overwritten by the old one
        assert [r["task_uuid"] for r in b.results_after(0)] == [r["task_uuid"] for r in [*old, new]]
        assert store.writer_threads and all(n.startswith("mios-memory-") for n in store.writer_threads)
    finally:
        assert b.close().ok
    c = Memory(ROBOT, SqliteStore(tmp_path, ROBOT))
    assert c.get_object("peg").pose[0, 3] == pytest.approx(0.2)
    c.close()


def test_embedded_store_keeps_flushed_writes_without_a_clean_shutdown(tmp_path: Path) -> None:
    crashed = Memory(ROBOT, SqliteStore(tmp_path, ROBOT))
    sent = [result(i, task_uuid=f"crash-{i}-{uuid.uuid4().hex[:4]}") for i in range(10)]
    for r in sent:
        crashed.put_result(r)
    crashed.set_parameter("calibrated", True)
    assert crashed.flush(10.0)
    # no close(): a second process opens the same file (WAL) as after a crash
    reopened = Memory(ROBOT, SqliteStore(tmp_path, ROBOT))
    try:
        assert [r["task_uuid"] for r in reopened.results_after(0)] == [r["task_uuid"] for r in sent]
        assert reopened.get_parameter("calibrated") is True
    finally:
        reopened.close()
        crashed.close()
