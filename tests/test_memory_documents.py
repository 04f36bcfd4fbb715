"""Document validation and the RAM-only memory (no long-term store)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from mios.errors import StoreError, ValidationError
from mios.memory import Memory, ObjectRecord, open_store, validate_result
from mios.memory.documents import migrate, to_json
from mios.memory.sqlite_store import default_data_dir

I16 = [1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0, 0, 0.3, 0.0, 0.5, 1.0]


def test_object_record_is_validated_even_when_built_directly() -> None:
    with pytest.raises(ValidationError, match="16"):
        ObjectRecord("x", tuple(I16[:9]))
    with pytest.raises(ValidationError) as ei:
        ObjectRecord("x", tuple(I16), grasp_force=float("nan"))
    assert ei.value.field == "grasp_force"
    rec = ObjectRecord("x", tuple(I16), geometry={"shape": "box"})
    with pytest.raises(TypeError):
        rec.geometry["shape"] = "sphere"  # type: ignore[index]


def test_a_pose_is_column_major_and_must_be_rigid() -> None:
    rec = ObjectRecord.from_dict({"object": "hole", "O_T_OB": np.array(I16)})
    np.testing.assert_array_equal(rec.pose[:3, 3], [0.3, 0.0, 0.5])  # translation in elements 12..14
    c, s = math.cos(0.1), math.sin(0.1)
    scaled = [2 * c, 2 * s, 0, 0, -2 * s, 2 * c, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0]
    with pytest.raises(ValidationError, match="orthonormal") as ei:
        ObjectRecord.from_dict({"name": "hole", "O_T_OB": scaled})
    assert ei.value.to_dict()["field"] == "O_T_OB"
    with pytest.raises(ValidationError, match="disagree"):
        ObjectRecord.from_dict({"name": "a", "object": "b", "O_T_OB": I16})


def test_unknown_keys_are_named_with_what_is_valid() -> None:
    with pytest.raises(ValidationError) as ei:
        ObjectRecord.from_dict({"name": "a", "O_T_OB": I16, "pose": I16, "colour": "red"})
    assert "colour, pose" in ei.value.message and "grasp_width" in ei.value.data["valid"]


def test_results_accept_numpy_and_refuse_unstorable_values() -> None:
    r = validate_result(
        {
            "task_uuid": "t",
            "state": "succeeded",
            "success": True,
            "duration": np.float64(1.5),
            "cost": {"time": np.float32(1.5)},
            "skills": [{"skill": "move", "q": np.zeros(7)}],
        }
    )
    assert r["duration"] == 1.5 and isinstance(r["cost"]["time"], float) and r["skills"][0]["q"] == [0.0] * 7
    base = {"task_uuid": "t", "state": "failed", "success": False}
    for bad, field in [
        ({"context": {"$where": 1}}, "context"),
        ({"context": {"a.b": 1}}, "context"),
        ({"context": {"f": object()}}, "context.f"),
        ({"heuristic": True}, "heuristic"),
        ({"task_uuid": ""}, "task_uuid"),
        ({"error": {"code": "x", "message": 3}}, "error.message"),
    ]:
        with pytest.raises(ValidationError) as ei:
            validate_result({**base, **bad})
        assert ei.value.field == field, bad
    deep: Any = 1.0
    for _ in range(20):
        deep = [deep]
    with pytest.raises(ValidationError, match="deeper"):
        to_json(deep, "x")


def test_migrate_refuses_newer_and_invalid_versions() -> None:
    assert migrate("objects", {"schema_version": 1, "name": "a"})["name"] == "a"
    with pytest.raises(StoreError, match="newer"):
        migrate("objects", {"schema_version": 2})
    with pytest.raises(StoreError, match="invalid"):
        migrate("results", {"schema_version": "1"})


def test_ram_only_memory_bounds_results_and_reports_itself() -> None:
    m = Memory("sim", None, results_in_ram=3)
    for i in range(5):
        m.put_result({"task_uuid": f"t{i}", "state": "succeeded", "success": True})
    assert [r["task_uuid"] for r in m.recent_results(10)] == ["t4", "t3", "t2"]
    assert [r["task_uuid"] for r in m.results_after(0)] == ["t2", "t3", "t4"]
    m.put_result({"task_uuid": "t3", "state": "failed", "success": False})  # re-stored: moves to the end
    assert [r["task_uuid"] for r in m.recent_results(2)] == ["t3", "t4"]
    st = m.status()
    assert st["backend"] == "ram" and st["connected"] is True and st["queued"] == 0
    assert m.flush() and m.close().ok


def test_store_selection_and_default_data_dir(monkeypatch: pytest.MonkeyPatch, tmp_path: Any) -> None:
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path))
    assert default_data_dir("panda_2") == tmp_path / "mios" / "panda_2"
    monkeypatch.delenv("XDG_DATA_HOME")
    assert str(default_data_dir("p")).endswith(".local/share/mios/p")
    assert open_store("p", db="mongodb://127.0.0.1:1/fleet").backend == "mongodb"
    assert open_store("p", data_dir=tmp_path).location == str(tmp_path / "memory.sqlite3")
    with pytest.raises(ValidationError):
        default_data_dir("../escape")
    with pytest.raises(Exception, match="mongodb://"):
        open_store("p", db="postgres://x")
