"""Persistence of experiments: trials, optimiser state and the knowledge base, as they happen.

Two backends behind one small interface: MongoDB (``--db mongodb://HOST:PORT/DB``) and an
embedded sqlite file (default ``$XDG_DATA_HOME/mios/learning/learning.sqlite``, or
``~/.local/share/...``; ``--db sqlite:///PATH`` or a plain path picks another file). Every write
is durable when the call returns (sqlite commits, MongoDB acknowledges), so a learner killed at
any moment resumes from what it had done.

Documents are plain JSON objects. Collections:
``experiments`` keyed by the experiment key (``name:algorithm:seed``): problem, space, prior,
    population, state (``running``/``finished``/``interrupted``/``failed``), ``wall_s``, summary;
``trials`` keyed by (experiment, trial id): ``x``, ``parameters``, ``seed``, ``status``
    (``pending``/``done``), cost terms, success, agent, timings;
``state`` keyed by experiment: the optimiser's ``state_dict`` and the engine's bookkeeping;
``knowledge`` keyed by experiment: the outcome records of :mod:`services.learning.knowledge`.

Public API
----------
``open_store(db=None) -> ExperimentStore`` (``db``: None, a mongodb:// URI, sqlite:///PATH or a path)
``ExperimentStore``: ``get(coll, key)``, ``put(coll, key, doc)`` (upsert), ``find(coll, **equal)``,
    ``put_trial(exp, doc)``, ``trials(exp)`` (ordered by id), ``delete_trials(exp, from_id)``,
    ``delete_experiment(exp)``, ``describe()``, ``close()``. Thread-safe.
"""

from __future__ import annotations

import json
import os
import sqlite3
import threading
from abc import ABC, abstractmethod
from pathlib import Path
from typing import Any

from mios.errors import ConfigError, StoreError

COLLECTIONS = ("experiments", "state", "knowledge")


def default_path() -> Path:
    base = os.environ.get("XDG_DATA_HOME") or os.path.join(os.path.expanduser("~"), ".local", "share")
    return Path(base) / "mios" / "learning" / "learning.sqlite"


class ExperimentStore(ABC):
    @abstractmethod
    def get(self, coll: str, key: str) -> dict[str, Any] | None: ...

    @abstractmethod
    def put(self, coll: str, key: str, doc: dict[str, Any]) -> None: ...

    @abstractmethod
    def find(self, coll: str, **equal: Any) -> list[dict[str, Any]]: ...

    @abstractmethod
    def put_trial(self, exp: str, doc: dict[str, Any]) -> None: ...

    @abstractmethod
    def trials(self, exp: str) -> list[dict[str, Any]]: ...

    @abstractmethod
    def delete_trials(self, exp: str, from_id: int) -> int: ...

    @abstractmethod
    def delete_experiment(self, exp: str) -> None: ...

    @abstractmethod
    def describe(self) -> str: ...

    @abstractmethod
    def close(self) -> None: ...


def _check_coll(coll: str) -> None:
    if coll not in COLLECTIONS:
        raise StoreError(f"unknown collection {coll!r}", valid=list(COLLECTIONS))


class SqliteStore(ExperimentStore):
    def __init__(self, path: str | os.PathLike[str]):
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(str(self.path), check_same_thread=False, timeout=30.0)
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            for coll in COLLECTIONS:
                self._db.execute(
                    f"CREATE TABLE IF NOT EXISTS {coll} (key TEXT PRIMARY KEY, doc TEXT NOT NULL)"
                )
            self._db.execute(
                "CREATE TABLE IF NOT EXISTS trials (exp TEXT NOT NULL, id INTEGER NOT NULL, "
                "doc TEXT NOT NULL, PRIMARY KEY (exp, id))"
            )
            self._db.commit()
        except (OSError, sqlite3.Error) as exc:
            raise StoreError(f"cannot open the learning store {self.path}: {exc}") from exc
        self._lock = threading.Lock()

    def _exec(self, sql: str, args: tuple[Any, ...] = ()) -> list[Any]:
        with self._lock:
            try:
                rows = self._db.execute(sql, args).fetchall()
                self._db.commit()
                return rows
            except sqlite3.Error as exc:
                raise StoreError(f"sqlite {self.path}: {exc}") from exc

    def get(self, coll: str, key: str) -> dict[str, Any] | None:
        _check_coll(coll)
        rows = self._exec(f"SELECT doc FROM {coll} WHERE key = ?", (key,))
        return json.loads(rows[0][0]) if rows else None

    def put(self, coll: str, key: str, doc: dict[str, Any]) -> None:
        _check_coll(coll)
        text = json.dumps(doc, allow_nan=False)
        self._exec(f"INSERT OR REPLACE INTO {coll} (key, doc) VALUES (?, ?)", (key, text))

    def find(self, coll: str, **equal: Any) -> list[dict[str, Any]]:
        _check_coll(coll)
        docs = [json.loads(r[0]) for r in self._exec(f"SELECT doc FROM {coll} ORDER BY rowid")]
        return [d for d in docs if all(d.get(k) == v for k, v in equal.items())]

    def put_trial(self, exp: str, doc: dict[str, Any]) -> None:
        text = json.dumps(doc, allow_nan=False)
        self._exec(
            "INSERT OR REPLACE INTO trials (exp, id, doc) VALUES (?, ?, ?)", (exp, int(doc["id"]), text)
        )

    def trials(self, exp: str) -> list[dict[str, Any]]:
        rows = self._exec("SELECT doc FROM trials WHERE exp = ? ORDER BY id", (exp,))
        return [json.loads(r[0]) for r in rows]

    def delete_trials(self, exp: str, from_id: int) -> int:
        n = self._exec("SELECT COUNT(*) FROM trials WHERE exp = ? AND id >= ?", (exp, from_id))[0][0]
        self._exec("DELETE FROM trials WHERE exp = ? AND id >= ?", (exp, from_id))
        return int(n)

    def delete_experiment(self, exp: str) -> None:
        self._exec("DELETE FROM trials WHERE exp = ?", (exp,))
        for coll in COLLECTIONS:
            self._exec(f"DELETE FROM {coll} WHERE key = ?", (exp,))

    def describe(self) -> str:
        return f"sqlite:///{self.path}"

    def close(self) -> None:
        with self._lock:
            self._db.close()


class MongoStore(ExperimentStore):
    def __init__(self, uri: str, timeout_s: float = 5.0):
        import pymongo
        import pymongo.errors

        self._errors = pymongo.errors
        self.uri = uri
        try:
            self._client: Any = pymongo.MongoClient(uri, serverSelectionTimeoutMS=int(timeout_s * 1000))
            self._client.admin.command("ping")
            db = self._client.get_default_database(default="mios")
        except pymongo.errors.PyMongoError as exc:
            raise StoreError(f"cannot reach MongoDB at {uri}: {exc}") from exc
        self._db = db
        self._trials = db["learning_trials"]
        try:
            self._trials.create_index([("exp", 1), ("id", 1)], unique=True)
        except pymongo.errors.PyMongoError as exc:
            raise StoreError(f"MongoDB {uri}: {exc}") from exc

    def _coll(self, coll: str) -> Any:
        _check_coll(coll)
        return self._db[f"learning_{coll}"]

    def _run(self, fn: Any, *args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except self._errors.PyMongoError as exc:
            raise StoreError(f"MongoDB {self.uri}: {exc}") from exc

    @staticmethod
    def _clean(doc: dict[str, Any] | None) -> dict[str, Any] | None:
        if doc is None:
            return None
        doc = dict(doc)
        doc.pop("_id", None)
        return json.loads(doc.pop("doc")) if "doc" in doc else doc

    def get(self, coll: str, key: str) -> dict[str, Any] | None:
        return self._clean(self._run(self._coll(coll).find_one, {"_id": key}))

    def put(self, coll: str, key: str, doc: dict[str, Any]) -> None:
        # stored as JSON text: optimiser states hold keys and integers BSON would not keep as they are
        body = {"doc": json.dumps(doc, allow_nan=False), **{k: v for k, v in doc.items() if _scalar(v)}}
        self._run(self._coll(coll).replace_one, {"_id": key}, body, upsert=True)

    def find(self, coll: str, **equal: Any) -> list[dict[str, Any]]:
        docs = [self._clean(d) for d in self._run(lambda: list(self._coll(coll).find({}).sort("_id", 1)))]
        return [d for d in docs if d is not None and all(d.get(k) == v for k, v in equal.items())]

    def put_trial(self, exp: str, doc: dict[str, Any]) -> None:
        body = {"exp": exp, "id": int(doc["id"]), "doc": json.dumps(doc, allow_nan=False)}
        self._run(self._trials.replace_one, {"exp": exp, "id": int(doc["id"])}, body, upsert=True)

    def trials(self, exp: str) -> list[dict[str, Any]]:
        rows = self._run(lambda: list(self._trials.find({"exp": exp}).sort("id", 1)))
        return [json.loads(r["doc"]) for r in rows]

    def delete_trials(self, exp: str, from_id: int) -> int:
        res = self._run(self._trials.delete_many, {"exp": exp, "id": {"$gte": int(from_id)}})
        return int(res.deleted_count)

    def delete_experiment(self, exp: str) -> None:
        self._run(self._trials.delete_many, {"exp": exp})
        for coll in COLLECTIONS:
            self._run(self._coll(coll).delete_one, {"_id": exp})

    def describe(self) -> str:
        return self.uri

    def close(self) -> None:
        self._client.close()


def _scalar(v: Any) -> bool:
    return v is None or isinstance(v, str | bool | float) or (isinstance(v, int) and abs(v) < 2**62)


def open_store(db: str | None = None) -> ExperimentStore:
    """MongoDB for ``mongodb://`` URIs, else the embedded sqlite file (default under the data dir)."""
    if db is None or db == "":
        return SqliteStore(default_path())
    if db.startswith(("mongodb://", "mongodb+srv://")):
        return MongoStore(db)
    if db.startswith("sqlite://"):
        path = db[len("sqlite://") :]
        if not path:
            raise ConfigError("--db sqlite:// needs a path, e.g. sqlite:///tmp/learn.sqlite")
        return SqliteStore(path)
    if "://" in db:
        raise ConfigError(
            f"--db must be a mongodb:// URI, sqlite:///PATH or a file path, got {db!r}",
            field="db",
            valid=["mongodb://HOST:PORT/DB", "sqlite:///PATH"],
        )
    return SqliteStore(db)
