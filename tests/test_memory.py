"""Memory against both long-term backends (embedded sqlite and MongoDB over the wire, via jongodb)."""

from __future__ import annotations

import json
import math
import sqlite3
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pymongo
import pytest

from mios.errors import StoreError, ValidationError
from mios.memory import SCHEMA_VERSION, Memory, MongoStore, SqliteStore

try:
    from tests.mongo_server import JongoServer, mongo_server  # mongo_server: a fixture
except ImportError:  # pytest run without the repo root on sys.path
    from mongo_server import JongoServer, mongo_server  # type: ignore[no-redef]  # noqa: F401

ROBOT = "panda_1"


def pose(x: float = 0.5, y: float = 0.1, z: float = 0.2, yaw: float = 0.3) -> list[float]:
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.array([[c, -s, 0, x], [s, c, 0, y], [0, 0, 1, z], [0, 0, 0, 1]], dtype=float)
    return [float(v) for v in T.T.ravel()]  # column-major


def result(i: int, **kw: Any) -> dict[str, Any]:
    r: dict[str, Any] = {
        "task_uuid": f"task-{i:04d}-{uuid.uuid4().hex[:6]}",
        "state": "succeeded" if i % 3 else "failed",
        "success": bool(i % 3),
        "error": None if i % 3 else {"code": "skill_error", "message": "jammed at the rim"},
        "duration": 1.25 + i,
        "cost": {"time": 1.25 + i, "contact_torque": 0.5},
        "heuristic": 0.1 * i,
        "skills": [{"skill": "insertion", "name": "insert", "success": bool(i % 3), "cost": {"time": 1.0}}],
    }
    r.update(kw)
    return r


class Backend:
    def __init__(self, name: str, tmp_path: Path, server: JongoServer | None) -> None:
        self.name = name
        self.dir = tmp_path / "data"
        self.uri = server.uri(f"t_{uuid.uuid4().hex[:12]}") if server else ""
        self.opened: list[Memory] = []

    def store(self) -> SqliteStore | MongoStore:
        return SqliteStore(self.dir, ROBOT) if self.name == "sqlite" else MongoStore(self.uri, ROBOT)

    def open(self, **kw: Any) -> Memory:
        m = Memory(ROBOT, self.store(), **kw)
        self.opened.append(m)
        return m

    def raw(self, kind: str) -> list[dict[str, Any]]:
        """The stored documents, read behind the memory's back, ordered by seq."""
        if self.name == "sqlite":
            with sqlite3.connect(self.dir / "memory.sqlite3") as conn:
                rows = conn.execute(f"SELECT doc FROM {kind} ORDER BY seq").fetchall()
            return [json.loads(r[0]) for r in rows]
        client: pymongo.MongoClient[dict[str, Any]] = pymongo.MongoClient(self.uri)
        try:
            return list(client.get_default_database()[kind].find({}).sort("seq", 1))
        finally:
            client.close()

    def inject(self, kind: str, key: str, doc: dict[str, Any]) -> None:
        if self.name == "sqlite":
            with sqlite3.connect(self.dir / "memory.sqlite3") as conn:
                conn.execute(
                    f"INSERT OR REPLACE INTO {kind} VALUES (?, ?, ?, ?)",
                    (ROBOT, key, doc["seq"], json.dumps(doc)),
                )
            return
        client: pymongo.MongoClient[dict[str, Any]] = pymongo.MongoClient(self.uri)
        try:
            client.get_default_database()[kind].replace_one(
                {"_id": f"{ROBOT}/{key}"}, {"_id": f"{ROBOT}/{key}", **doc}, upsert=True
            )
        finally:
            client.close()


@pytest.fixture(params=["sqlite", "mongodb"])
def backend(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[Backend]:
    server = request.getfixturevalue("mongo_server") if request.param == "mongodb" else None
    b = Backend(request.param, tmp_path, server)
    yield b
    for m in b.opened:
        m.close(timeout=2.0)


def restart(backend: Backend, m: Memory, **kw: Any) -> Memory:
    report = m.close(timeout=10.0)
    assert report.ok, report
    return backend.open(**kw)


def test_objects_survive_restart_and_resolve_roles(backend: Backend) -> None:
    m = backend.open()
    hole = m.set_object(
        {
            "object": "hole",
            "O_T_OB": pose(0.5, 0.0, 0.1, 0.7),
            "q": [0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.8],
            "grasp_width": 0.012,
            "grasp_force": 20,
            "mass": 0.05,
            "geometry": {"shape": "cylinder", "radius": 0.005, "height": 0.03},
            "properties": {"taught_by": "demo", "tags": ["peg", "metal"]},
        }
    )
    m.set_object({"name": "hole_approach", "O_T_OB": pose(0.5, 0.0, 0.15, 0.7)})
    m = restart(backend, m)
    assert [o.name for o in m.list_objects()] == ["hole", "hole_approach"]
    again = m.get_object("hole")
    assert again == hole
    expected = tuple(pose(0.5, 0.0, 0.1, 0.7))
    assert tuple(again.O_T_OB) == expected  # bit-exact through the store
    np.testing.assert_array_equal(again.pose[:3, 3], [0.5, 0.0, 0.1])
    assert again.geometry["shape"] == "cylinder" and again.properties["tags"] == ["peg", "metal"]
    roles = m.resolve_objects({"Container": "hole", "Approach": "hole_approach"})
    assert roles["Approach"].pose[2, 3] == pytest.approx(0.15)
    with pytest.raises(ValidationError) as ei:
        m.resolve_objects({"Container": "lock"})
    assert ei.value.field == "objects.Container" and ei.value.data["valid"] == ["hole", "hole_approach"]


def test_teach_merge_keeps_other_fields_and_delete_survives_restart(backend: Backend) -> None:
    m = backend.open()
    m.set_object({"name": "key", "O_T_OB": pose(), "grasp_width": 0.02, "mass": 0.01})
    m.set_object({"name": "key", "O_T_OB": pose(0.6)}, merge=True)
    m.set_object({"name": "gone", "O_T_OB": pose()})
    assert m.delete_object("gone") is True and m.delete_object("never") is False
    m = restart(backend, m)
    key = m.get_object("key")
    assert key.pose[0, 3] == pytest.approx(0.6) and key.grasp_width == 0.02 and key.mass == 0.01
    assert not m.has_object("gone")
    assert [d["name"] for d in backend.raw("objects")] == ["key"]


def test_results_survive_restart_in_order(backend: Backend) -> None:
    m = backend.open()
    sent = [result(i) for i in range(30)]
    seqs = [m.put_result(r) for r in sent]
    assert seqs == sorted(seqs) and len(set(seqs)) == 30
    m = restart(backend, m)
    newest = m.recent_results(5)
    assert [r["task_uuid"] for r in newest] == [r["task_uuid"] for r in reversed(sent[-5:])]
    everything = m.results_after(0, limit=100)
    assert [r["task_uuid"] for r in everything] == [r["task_uuid"] for r in sent]
    got = m.get_result(sent[3]["task_uuid"])
    assert got is not None
    for k, v in sent[3].items():
        assert got[k] == v, k
    assert got["seq"] == seqs[3] and got["robot"] == ROBOT
    assert m.put_result(result(99)) > seqs[-1]  # the order continues across the restart
    tail = [r["task_uuid"] for r in m.results_after(seqs[27])]
    assert tail == [sent[28]["task_uuid"], sent[29]["task_uuid"], m.recent_results(1)[0]["task_uuid"]]


def test_results_beyond_the_ram_bound_come_from_the_store(backend: Backend) -> None:
    m = backend.open(results_in_ram=5)
    sent = [result(i) for i in range(12)]
    for r in sent:
        m.put_result(r)
    assert m.flush(10.0)
    m.put_result(result(12))  # evicts what is durable
    assert m.status()["results_in_ram"] <= 6
    uuids = [r["task_uuid"] for r in sent]
    assert [r["task_uuid"] for r in m.recent_results(10)[1:]] == list(reversed(uuids))[:9]
    m = restart(backend, m, results_in_ram=5)
    assert m.get_result(uuids[0]) is not None and m.get_result("no-such-task") is None
    assert [r["task_uuid"] for r in m.results_after(0, limit=100)][:12] == uuids
    assert len(m.results_after(0, limit=4)) == 4


def test_parameters_and_skill_defaults_survive_restart(backend: Backend) -> None:
    m = backend.open()
    m.set_parameter("max_speed", 0.25)
    m.set_parameter("workspace", {"x": [0.2, 0.8], "z_min": 0.0})
    m.set_parameter("tmp", True)
    m.delete_parameter("tmp")
    m.set_skill_defaults("insertion", {"f_push": 3.0, "wiggle_amplitude": 0.8})
    assert m.set_skill_defaults("insertion", {"f_push": 5.0}) == {"f_push": 5.0, "wiggle_amplitude": 0.8}
    m.set_skill_defaults("move", {"speed": np.float64(0.1)})
    m = restart(backend, m)
    assert m.parameters() == {"max_speed": 0.25, "workspace": {"x": [0.2, 0.8], "z_min": 0.0}}
    assert m.get_parameter("tmp", "absent") == "absent"
    assert m.get_skill_defaults("insertion") == {"f_push": 5.0, "wiggle_amplitude": 0.8}
    assert m.skill_defaults()["move"] == {"speed": 0.1}
    m.get_skill_defaults("insertion")["f_push"] = 99.0  # callers get copies, RAM is not shared
    assert m.get_skill_defaults("insertion")["f_push"] == 5.0


def test_stored_documents_are_readable_and_versioned(backend: Backend) -> None:
    m = backend.open()
    m.set_object({"name": "button", "O_T_OB": pose(), "geometry": {"shape": "box"}})
    r = result(1)
    m.put_result(r)
    assert m.flush(10.0)
    (obj,) = backend.raw("objects")
    assert obj["name"] == "button" and obj["O_T_OB"] == pose() and obj["geometry"] == {"shape": "box"}
    assert obj["robot"] == ROBOT and obj["schema_version"] == SCHEMA_VERSION and isinstance(obj["seq"], int)
    (res,) = backend.raw("results")
    assert res["task_uuid"] == r["task_uuid"] and res["cost"] == r["cost"] and res["schema_version"] == 1
    if backend.name == "mongodb":
        assert obj["_id"] == f"{ROBOT}/button"


def test_a_document_of_a_newer_release_is_refused(backend: Backend) -> None:
    m = backend.open()
    m.set_object({"name": "lock", "O_T_OB": pose()})
    assert m.close().ok
    doc = {"name": "future", "O_T_OB": pose(), "robot": ROBOT, "seq": 1, "schema_version": SCHEMA_VERSION + 1}
    backend.inject("objects", "future", doc)
    with pytest.raises(StoreError, match="newer"):
        backend.open()


BAD_OBJECTS: list[tuple[dict[str, Any], str]] = [
    ({"name": "hole", "O_T_OB": pose()[:12]}, "O_T_OB"),
    ({"name": "hole", "O_T_OB": [*pose()[:15], float("nan")]}, "O_T_OB"),
    ({"name": "hole", "O_T_OB": [2.0, *pose()[1:]]}, "O_T_OB"),  # not a rotation
    ({"name": "hole", "O_T_OB": "identity"}, "O_T_OB"),
    ({"name": "hole", "O_T_OB": pose(), "grasp_width": "wide"}, "grasp_width"),
    ({"name": "hole", "O_T_OB": pose(), "mass": -1.0}, "mass"),
    ({"name": "hole", "O_T_OB": pose(), "q": [0.0] * 6}, "q"),
    ({"name": "hole", "O_T_OB": pose(), "colour": "red"}, "colour"),
    ({"name": "hole", "O_T_OB": pose(), "properties": {"w": float("inf")}}, "properties.w"),
    ({"name": "hole"}, "O_T_OB"),
    ({"name": "bad name!", "O_T_OB": pose()}, "name"),
]
BAD_RESULTS: list[tuple[dict[str, Any], str]] = [
    (result(1, state="done"), "state"),
    (result(1, success="yes"), "success"),
    (result(1, duration=-1.0), "duration"),
    (result(1, cost={"time": float("nan")}), "cost.time"),
    (result(1, skills="insertion"), "skills"),
    (result(1, skills=[{"skill": "move", "cost": {"time": float("nan")}}]), "skills[0].cost.time"),
    (result(1, error="jammed"), "error"),
    (result(1, agent="x"), "agent"),
    ({"state": "succeeded", "success": True}, "task_uuid"),
]


def test_bad_documents_are_refused_and_nothing_is_written(backend: Backend) -> None:
    m = backend.open()
    good = m.set_object({"name": "hole", "O_T_OB": pose(), "grasp_width": 0.01})
    m.put_result(result(0, task_uuid="kept"))
    assert m.flush(10.0)
    before_objects, before_results = backend.raw("objects"), backend.raw("results")
    written = m.status()["written"]
    for doc, field in BAD_OBJECTS:
        with pytest.raises(ValidationError) as ei:
            m.set_object(doc)
        assert ei.value.field == field, (doc, ei.value)
    with pytest.raises(ValidationError, match="grasp_width"):  # a merged update is validated whole
        m.set_object({"name": "hole", "grasp_width": [0.01]}, merge=True)
    for doc, field in BAD_RESULTS:
        with pytest.raises(ValidationError) as ei:
            m.put_result(doc)
        assert ei.value.field == field, (doc, ei.value)
    with pytest.raises(ValidationError, match="unknown key"):
        m.put_result(result(1, agent="x"))
    with pytest.raises(ValidationError):
        m.set_parameter("p", {"a": float("nan")})
    with pytest.raises(ValidationError):
        m.set_skill_defaults("insertion", {"f": object()})
    assert m.get_object("hole") == good and [r["task_uuid"] for r in m.recent_results(10)] == ["kept"]
    assert m.parameters() == {} and m.skill_defaults() == {}
    assert m.flush(10.0) and m.status()["written"] == written and m.status()["queued"] == 0
    assert backend.raw("objects") == before_objects and backend.raw("results") == before_results


def test_long_term_writes_wait_until_the_task_has_finished(backend: Backend) -> None:
    m = backend.open()
    m.task_started()
    for i in range(5):
        m.put_result(result(i))
    m.set_object({"name": "hole", "O_T_OB": pose()})
    time.sleep(0.3)
    assert backend.raw("results") == [] and m.status()["queued"] == 6 and m.status()["holding"]
    assert len(m.recent_results(10)) == 5 and m.has_object("hole")  # short-term memory has it all
    m.task_finished()
    assert m.flush(10.0)
    assert len(backend.raw("results")) == 5 and m.status() | {"queued": 0} == m.status()
    st = m.status()
    assert st["backend"] == backend.name and st["connected"] is True and st["last_error"] is None


def test_a_closed_memory_refuses_writes(backend: Backend) -> None:
    m = backend.open()
    m.put_result(result(0))
    report = m.close()
    assert report.ok and report.written == 1
    with pytest.raises(StoreError, match="closed"):
        m.put_result(result(1))
