"""The memory facade: short-term memory in RAM, long-term memory written behind it between tasks.

Every write is validated completely (a refused document changes nothing), applied to RAM at once and
queued for the long-term store; reads are served from RAM (objects, parameters and skill defaults are
all in RAM; results are in RAM back to a bound, older ones are read from the store). The caller never
waits for the store. ``seq`` is a strictly increasing integer stamped on every write: it is at least
the wall clock in microseconds and above every ``seq`` the store held at start, so results keep
their order across restarts and outages.
"""

from __future__ import annotations

import copy
import json
import logging
import threading
import time
from collections import OrderedDict
from collections.abc import Mapping
from datetime import UTC, datetime
from typing import Any

from mios.errors import StoreError, StoreUnavailable, ValidationError
from mios.memory.base import LongTermStore, WriteOp
from mios.memory.documents import (
    KEY_FIELD,
    SCHEMA_VERSION,
    Kind,
    ObjectRecord,
    check_name,
    check_size,
    migrate,
    strip_stored,
    validate_parameter,
    validate_result,
    validate_skill_defaults,
    validate_task_start,
)
from mios.memory.writer import CloseReport, WriteQueue

log = logging.getLogger("mios.memory")
STARTS_IN_RAM = 64  # task start records kept in RAM (each ~8 kB; older ones are read from the store)
STARTS_KEPT = 10_000  # task start records kept in the long-term store (the oldest are deleted)


class Memory:
    """Short-term + long-term memory of one robot. Thread-safe; never call it from the control loop.

    ``store=None`` keeps everything in RAM only (nothing survives the process). ``results_in_ram``
    bounds the results cached in RAM (results not yet durable are never evicted).
    """

    def __init__(
        self,
        robot: str,
        store: LongTermStore | None = None,
        *,
        results_in_ram: int = 10_000,
        batch_size: int = 500,
        retry_initial_s: float = 0.05,
        retry_max_s: float = 2.0,
        task_starts_kept: int = STARTS_KEPT,
    ) -> None:
        self.robot = check_name(robot, "robot")
        if store is not None and store.robot != robot:
            raise StoreError(f"store is for robot {store.robot!r}, not {robot!r}")
        if results_in_ram < 1:
            raise StoreError(f"results_in_ram must be >= 1, got {results_in_ram}")
        self._store = store
        self._cap = results_in_ram
        self._lock = threading.RLock()
        self._objects: dict[str, ObjectRecord] = {}
        self._params: dict[str, Any] = {}
        self._skill_defaults: dict[str, dict[str, Any]] = {}
        self._results: OrderedDict[str, dict[str, Any]] = OrderedDict()  # by seq, ascending
        self._starts: OrderedDict[str, dict[str, Any]] = OrderedDict()  # task start records
        self._starts_kept = max(1, int(task_starts_kept))
        # keys of every stored start record, oldest first (loaded with the store): to bound them
        self._start_keys: OrderedDict[str, None] = OrderedDict()
        self._touched: dict[Kind, set[str]] = {k: set() for k in KEY_FIELD}
        self._results_complete = store is None  # RAM holds every stored result
        self._last_seq = 0
        self._closed = False
        self.load_errors: list[str] = []
        connected, error = False, None
        if store is not None:
            try:
                store.open()
                self._load()
                connected = True
            except StoreUnavailable as exc:
                error = f"{store.backend} {store.location} unreachable at start: {exc}"
                log.warning("memory: %s; running on short-term memory, loading later", error)
        self._queue = (
            None
            if store is None
            else WriteQueue(
                store,
                connected=connected,
                initial_error=error,
                on_connect=self._open_and_load,
                batch_size=batch_size,
                retry_initial_s=retry_initial_s,
                retry_max_s=retry_max_s,
            )
        )
        with self._lock:
            self._prune_starts()

    # -- loading long-term memory into RAM --------------------------------------------------------
    def _open_and_load(self) -> None:
        if self._store is not None:
            self._store.open()
            self._load()

    def _load(self) -> None:
        store = self._store
        if store is None:
            return
        kinds: tuple[Kind, ...] = ("objects", "parameters", "skill_defaults")
        docs = {k: store.load(k) for k in kinds}
        results = store.results(limit=self._cap, newest_first=True)
        start_keys = store.keys("task_starts")
        total = store.count("results")
        top = store.max_seq()
        with self._lock:
            self._last_seq = max(self._last_seq, top)
            for kind, items in docs.items():
                for doc in items:
                    key = str(doc.get(KEY_FIELD[kind]))
                    if key in self._touched[kind]:
                        continue  # written in this session before the store was reachable: newer
                    try:
                        self._apply_loaded(kind, strip_stored(migrate(kind, doc)))
                    except ValidationError as exc:
                        msg = f"{kind}/{key} in {store.location} is invalid and was not loaded: {exc}"
                        log.error("memory: %s", msg)
                        self.load_errors.append(msg)
            loaded = [
                migrate("results", d) for d in reversed(results) if d.get("task_uuid") not in self._results
            ]
            loaded = [{k: v for k, v in d.items() if k != "_id"} for d in loaded]
            merged = loaded + list(self._results.values())
            merged.sort(key=lambda d: int(d.get("seq", 0)))
            self._results = OrderedDict((d["task_uuid"], d) for d in merged)
            self._results_complete = total <= len(results)
            fresh = self._start_keys  # written in this session before the load: newer
            self._start_keys = OrderedDict((k, None) for k in start_keys if k not in fresh)
            self._start_keys.update(fresh)
            if hasattr(self, "_queue"):  # a reload after an outage; at start: once the queue exists
                self._prune_starts()

    def _apply_loaded(self, kind: Kind, doc: dict[str, Any]) -> None:
        if kind == "objects":
            rec = ObjectRecord.from_dict(doc)
            self._objects[rec.name] = rec
        elif kind == "parameters":
            p = validate_parameter(doc.get("name"), doc.get("value"))
            self._params[p["name"]] = p["value"]
        else:
            s = validate_skill_defaults(doc.get("skill"), doc.get("parameters"))
            self._skill_defaults[s["skill"]] = s["parameters"]

    # -- the write path ---------------------------------------------------------------------------
    def _stamp(self, kind: Kind, body: dict[str, Any]) -> tuple[dict[str, Any], WriteOp | None]:
        """Under the lock: the stored document and its op (None without a store)."""
        self._last_seq = seq = max(self._last_seq + 1, time.time_ns() // 1000)
        doc = {
            **body,
            "robot": self.robot,
            "seq": seq,
            "schema_version": SCHEMA_VERSION,
            "updated_at": datetime.now(UTC).isoformat(timespec="milliseconds"),
        }
        key = str(body[KEY_FIELD[kind]])
        self._touched[kind].add(key)
        if self._queue is None:
            return doc, None
        text = json.dumps(doc, allow_nan=False, separators=(",", ":"))
        check_size(text, kind)
        return doc, WriteOp(kind, key, seq, text)

    def _enqueue(self, op: WriteOp | None) -> None:
        if op is not None and self._queue is not None:
            self._queue.put(op)

    def _check_open(self) -> None:
        if self._closed:
            raise StoreError("memory is closed")

    def _delete(self, kind: Kind, table: dict[str, Any], key: str) -> bool:
        with self._lock:
            self._check_open()
            existed = table.pop(key, None) is not None
            self._touched[kind].add(key)
            self._last_seq = seq = max(self._last_seq + 1, time.time_ns() // 1000)
            self._enqueue(WriteOp(kind, key, seq, None) if self._queue is not None else None)
            return existed

    # -- environment objects ----------------------------------------------------------------------
    def set_object(self, data: Mapping[str, Any], *, merge: bool = False) -> ObjectRecord:
        """Store an object (``name`` or ``object``, ``O_T_OB`` [16, column-major], ``q`` [7],
        ``grasp_width`` m, ``grasp_force`` N, ``mass`` kg, ``geometry``, ``properties``). With
        ``merge`` the given fields update the existing object (e.g. teaching a new pose keeps the
        grasp width). Raises ValidationError and changes nothing when the document is invalid."""
        if not isinstance(data, Mapping):
            raise ValidationError("object", f"must be an object (dict), got {type(data).__name__}")
        with self._lock:
            self._check_open()
            name = data.get("name", data.get("object"))
            old = self._objects.get(name) if merge and isinstance(name, str) else None
            if old is not None:
                base = old.to_dict()
                base.update({("name" if k == "object" else k): v for k, v in data.items()})
                data = base
            rec = ObjectRecord.from_dict(data)
            _, op = self._stamp("objects", rec.to_dict())
            self._objects[rec.name] = rec
            self._enqueue(op)
            return rec

    def get_object(self, name: str) -> ObjectRecord:
        with self._lock:
            rec = self._objects.get(name)
            if rec is None:
                raise ValidationError("object", f"unknown object {name!r}", valid=sorted(self._objects))
            return rec

    def has_object(self, name: str) -> bool:
        with self._lock:
            return name in self._objects

    def list_objects(self) -> list[ObjectRecord]:
        with self._lock:
            return [self._objects[k] for k in sorted(self._objects)]

    def delete_object(self, name: str) -> bool:
        return self._delete("objects", self._objects, name)

    def resolve_objects(self, roles: Mapping[str, str]) -> dict[str, ObjectRecord]:
        """Resolve a skill's ``{role: object_name}`` against the taught objects (all or nothing)."""
        with self._lock:
            out: dict[str, ObjectRecord] = {}
            for role, name in roles.items():
                rec = self._objects.get(name) if isinstance(name, str) else None
                if rec is None:
                    raise ValidationError(
                        f"objects.{role}", f"unknown object {name!r}", valid=sorted(self._objects)
                    )
                out[role] = rec
            return out

    # -- global parameters ------------------------------------------------------------------------
    def set_parameter(self, name: str, value: Any) -> None:
        p = validate_parameter(name, value)
        with self._lock:
            self._check_open()
            _, op = self._stamp("parameters", p)
            self._params[p["name"]] = p["value"]
            self._enqueue(op)

    def get_parameter(self, name: str, default: Any = None) -> Any:
        with self._lock:
            return copy.deepcopy(self._params.get(name, default))

    def parameters(self) -> dict[str, Any]:
        with self._lock:
            return copy.deepcopy(self._params)

    def delete_parameter(self, name: str) -> bool:
        return self._delete("parameters", self._params, name)

    # -- skill defaults (per robot) ---------------------------------------------------------------
    def set_skill_defaults(
        self, skill: str, parameters: Mapping[str, Any], *, merge: bool = True
    ) -> dict[str, Any]:
        """Override a skill type's default parameters on this robot; returns the stored overrides."""
        new = validate_skill_defaults(skill, parameters)
        with self._lock:
            self._check_open()
            if merge:
                new["parameters"] = {**self._skill_defaults.get(skill, {}), **new["parameters"]}
            _, op = self._stamp("skill_defaults", new)
            self._skill_defaults[skill] = new["parameters"]
            self._enqueue(op)
            return copy.deepcopy(new["parameters"])

    def get_skill_defaults(self, skill: str) -> dict[str, Any]:
        with self._lock:
            return copy.deepcopy(self._skill_defaults.get(skill, {}))

    def skill_defaults(self) -> dict[str, dict[str, Any]]:
        with self._lock:
            return copy.deepcopy(self._skill_defaults)

    def delete_skill_defaults(self, skill: str) -> bool:
        return self._delete("skill_defaults", self._skill_defaults, skill)

    # -- task results -----------------------------------------------------------------------------
    def put_result(self, result: Mapping[str, Any]) -> int:
        """Store a task result (see :func:`mios.memory.documents.validate_result`); returns its seq."""
        body = validate_result(result)
        with self._lock:
            self._check_open()
            doc, op = self._stamp("results", body)
            self._results.pop(body["task_uuid"], None)
            self._results[body["task_uuid"]] = doc
            self._enqueue(op)
            self._evict()
            return int(doc["seq"])

    def _evict(self) -> None:
        durable = self._queue.durable_seq if self._queue is not None else 2**63
        while len(self._results) > self._cap:
            oldest = next(iter(self._results.values()))
            if int(oldest["seq"]) > durable:
                break
            self._results.popitem(last=False)
            if self._store is not None:
                self._results_complete = False

    @staticmethod
    def _view(doc: dict[str, Any]) -> dict[str, Any]:
        return {k: copy.deepcopy(v) for k, v in doc.items() if k not in ("_id", "schema_version")}

    def get_result(self, task_uuid: str) -> dict[str, Any] | None:
        """A result by task uuid (with its ``seq``), from RAM or else the long-term store."""
        with self._lock:
            doc = self._results.get(task_uuid)
            if doc is not None or self._results_complete or self._store is None:
                return None if doc is None else self._view(doc)
        found = self._store.get("results", task_uuid)
        return None if found is None else self._view(migrate("results", found))

    def recent_results(self, limit: int = 50) -> list[dict[str, Any]]:
        """The newest ``limit`` results, newest first."""
        with self._lock:
            ram = [self._view(d) for d in itertools_tail(self._results, limit)]
            complete = self._results_complete or self._store is None
            oldest = ram[-1]["seq"] if ram else None
        if len(ram) >= limit or complete or self._store is None:
            return ram
        older = self._store.results(before_seq=oldest, limit=limit - len(ram), newest_first=True)
        return ram + [self._view(migrate("results", d)) for d in older]

    def results_after(self, seq: int = 0, limit: int = 1000) -> list[dict[str, Any]]:
        """Results with ``seq`` greater than ``seq``, oldest first (for consumers that page through)."""
        with self._lock:
            ram = [d for d in self._results.values() if int(d["seq"]) > seq]
            oldest = int(next(iter(self._results.values()))["seq"]) if self._results else None
            covered = self._results_complete or (oldest is not None and oldest <= seq + 1)
            first_ram = int(ram[0]["seq"]) if ram else None
            ram_view = [self._view(d) for d in ram[:limit]]
        if covered or self._store is None:
            return ram_view
        older = self._store.results(after_seq=seq, before_seq=first_ram, limit=limit, newest_first=False)
        out = [self._view(migrate("results", d)) for d in older]
        return (out + ram_view)[:limit]

    # -- task start records (re-simulation seeds, mios.viz.seed) ---------------------------------
    def put_task_start(self, doc: Mapping[str, Any]) -> None:
        """Store a task's re-simulation seed (one per task; see :func:`validate_task_start`). RAM
        keeps the newest :data:`STARTS_IN_RAM` (and any not yet durable), the store the newest
        ``task_starts_kept`` (default :data:`STARTS_KEPT`; older ones are deleted)."""
        body = validate_task_start(doc)
        with self._lock:
            self._check_open()
            stored, op = self._stamp("task_starts", body)
            self._starts.pop(body["task_uuid"], None)
            self._starts[body["task_uuid"]] = stored
            self._start_keys.pop(body["task_uuid"], None)
            self._start_keys[body["task_uuid"]] = None
            self._enqueue(op)
            self._prune_starts()
            durable = self._queue.durable_seq if self._queue is not None else 2**63
            while len(self._starts) > STARTS_IN_RAM:
                oldest = next(iter(self._starts.values()))
                if int(oldest["seq"]) > durable:
                    break
                self._starts.popitem(last=False)

    def _prune_starts(self) -> None:
        """Under the lock: delete the oldest start records beyond the bound (queued deletes)."""
        while len(self._start_keys) > self._starts_kept:
            key, _ = self._start_keys.popitem(last=False)
            self._starts.pop(key, None)
            self._touched["task_starts"].add(key)
            self._last_seq = seq = max(self._last_seq + 1, time.time_ns() // 1000)
            self._enqueue(WriteOp("task_starts", key, seq, None) if self._queue is not None else None)

    def get_task_start(self, task_uuid: str) -> dict[str, Any] | None:
        """A task's re-simulation seed, from RAM or the long-term store (None: none stored)."""
        with self._lock:
            doc = self._starts.get(task_uuid)
            if doc is not None or self._store is None:
                return None if doc is None else self._view(doc)
        found = self._store.get("task_starts", task_uuid)
        return None if found is None else self._view(migrate("task_starts", found))

    # -- between tasks, status, shutdown ----------------------------------------------------------
    def task_started(self) -> None:
        """Defer long-term writes while a task runs (MIOS writes long-term memory between tasks)."""
        if self._queue is not None:
            self._queue.hold(True)

    def task_finished(self) -> None:
        """Let the writer thread write what the task produced (does not wait: see :meth:`flush`)."""
        if self._queue is not None:
            self._queue.hold(False)

    def flush(self, timeout: float | None = 10.0) -> bool:
        """Wait until everything written so far is in the long-term store; False on timeout."""
        return True if self._queue is None else self._queue.flush(timeout)

    def status(self) -> dict[str, Any]:
        """For ``get_state`` and the log: backend, location, connected, queued, last_error, ..."""
        if self._queue is None:
            base: dict[str, Any] = {"backend": "ram", "location": None, "connected": True, "queued": 0}
            base.update(written=0, failed=0, last_error=None, holding=False, durable_seq=None)
        else:
            base = self._queue.status()
        with self._lock:
            base.update(objects=len(self._objects), results_in_ram=len(self._results))
        return base

    def close(self, timeout: float = 10.0) -> CloseReport:
        """Flush everything (up to ``timeout`` s) and close the store; reports what was not written."""
        with self._lock:
            self._closed = True
        if self._queue is None:
            return CloseReport(0, (), None)
        return self._queue.close(timeout)

    def __enter__(self) -> Memory:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def itertools_tail(od: OrderedDict[str, dict[str, Any]], n: int) -> list[dict[str, Any]]:
    """The last ``n`` values of ``od``, newest first, without copying the whole dict."""
    out: list[dict[str, Any]] = []
    for v in reversed(od.values()):
        if len(out) >= n:
            break
        out.append(v)
    return out
