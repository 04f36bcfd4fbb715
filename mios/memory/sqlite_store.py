"""The embedded long-term store: stdlib sqlite3, one JSON document per row, WAL mode.

Layout of ``<data_dir>/memory.sqlite3``: a table per document kind (``objects``, ``parameters``,
``skill_defaults``, ``results``, ``task_starts``) with columns ``robot``, ``key``, ``seq`` and
``doc`` (the JSON text of the stored document, the same document MongoDB would hold), primary key
``(robot, key)`` and an index on ``(robot, seq)``; table ``meta`` holds the database's
``schema_version``. Inspect it with ``sqlite3 memory.sqlite3 "select json_extract(doc, '$.O_T_OB')
from objects"``.
"""

from __future__ import annotations

import json
import os
import sqlite3
import threading
from pathlib import Path
from typing import Any

from mios.errors import StoreError, StoreUnavailable
from mios.memory.base import WriteOp
from mios.memory.documents import KINDS, SCHEMA_VERSION, Kind, check_name

DB_FILE = "memory.sqlite3"


def default_data_dir(robot: str) -> Path:
    """``$XDG_DATA_HOME/mios/<robot>``, or ``~/.local/share/mios/<robot>`` when XDG_DATA_HOME is unset."""
    check_name(robot, "robot")
    base = os.environ.get("XDG_DATA_HOME") or os.path.join(os.path.expanduser("~"), ".local", "share")
    return Path(base) / "mios" / robot


def _convert(exc: sqlite3.Error, what: str) -> StoreError:
    # "database is locked" / "disk I/O error" and the like are transient; the rest is a real failure
    if isinstance(exc, sqlite3.OperationalError):
        return StoreUnavailable(f"sqlite {what}: {exc}")
    return StoreError(f"sqlite {what}: {exc}")


class SqliteStore:
    """A :class:`mios.memory.base.LongTermStore` in a local sqlite file."""

    backend = "sqlite"

    def __init__(self, data_dir: str | os.PathLike[str], robot: str, *, synchronous: str = "FULL") -> None:
        check_name(robot, "robot")
        if synchronous not in ("OFF", "NORMAL", "FULL", "EXTRA"):
            raise StoreError(f"synchronous must be OFF, NORMAL, FULL or EXTRA, got {synchronous!r}")
        self.robot = robot
        self.data_dir = Path(data_dir)
        self.path = self.data_dir / DB_FILE
        self.location = str(self.path)
        self._synchronous = synchronous
        self._conn: sqlite3.Connection | None = None
        self._lock = threading.Lock()

    def open(self) -> None:
        with self._lock:
            if self._conn is not None:
                return
            try:
                self.data_dir.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise StoreError(f"cannot create data dir {self.data_dir}: {exc}") from exc
            try:
                conn = sqlite3.connect(self.path, timeout=5.0, isolation_level=None, check_same_thread=False)
                conn.execute("PRAGMA journal_mode=WAL")
                conn.execute(f"PRAGMA synchronous={self._synchronous}")
                conn.execute("BEGIN IMMEDIATE")
                conn.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
                row = conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
                if row is None:
                    conn.execute("INSERT INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),))
                elif int(row[0]) > SCHEMA_VERSION:
                    conn.execute("ROLLBACK")
                    conn.close()
                    raise StoreError(
                        f"{self.path} has schema_version {row[0]}, newer than this release "
                        f"({SCHEMA_VERSION}); upgrade mios",
                        schema_version=int(row[0]),
                    )
                for kind in KINDS:
                    conn.execute(
                        f"CREATE TABLE IF NOT EXISTS {kind} (robot TEXT NOT NULL, key TEXT NOT NULL, "
                        "seq INTEGER NOT NULL, doc TEXT NOT NULL CHECK (json_valid(doc)), "
                        "PRIMARY KEY (robot, key))"
                    )
                    conn.execute(f"CREATE INDEX IF NOT EXISTS {kind}_robot_seq ON {kind} (robot, seq)")
                conn.execute("COMMIT")
            except sqlite3.Error as exc:
                raise _convert(exc, f"open {self.path}") from exc
            self._conn = conn

    def close(self) -> None:
        with self._lock:
            if self._conn is not None:
                try:
                    self._conn.close()
                except sqlite3.Error as exc:
                    raise _convert(exc, "close") from exc
                finally:
                    self._conn = None

    def _c(self) -> sqlite3.Connection:
        if self._conn is None:
            raise StoreUnavailable(f"sqlite store {self.path} is not open")
        return self._conn

    def write(self, ops: list[WriteOp]) -> None:
        if not ops:
            return
        with self._lock:
            conn = self._c()
            try:
                conn.execute("BEGIN IMMEDIATE")
                try:
                    for op in ops:
                        if op.doc_json is None:
                            conn.execute(
                                f"DELETE FROM {op.kind} WHERE robot = ? AND key = ?", (self.robot, op.key)
                            )
                        else:
                            conn.execute(
                                f"INSERT OR REPLACE INTO {op.kind} (robot, key, seq, doc) "
                                "VALUES (?, ?, ?, ?)",
                                (self.robot, op.key, op.seq, op.doc_json),
                            )
                    conn.execute("COMMIT")
                except BaseException:
                    conn.execute("ROLLBACK")
                    raise
            except sqlite3.Error as exc:
                raise _convert(exc, f"write of {len(ops)} ops") from exc

    def _query(self, sql: str, args: tuple[Any, ...]) -> list[dict[str, Any]]:
        with self._lock:
            try:
                rows = self._c().execute(sql, args).fetchall()
            except sqlite3.Error as exc:
                raise _convert(exc, "read") from exc
        try:
            return [json.loads(r[0]) for r in rows]
        except json.JSONDecodeError as exc:
            raise StoreError(f"corrupt document in {self.path}: {exc}") from exc

    def load(self, kind: Kind) -> list[dict[str, Any]]:
        return self._query(f"SELECT doc FROM {kind} WHERE robot = ? ORDER BY seq", (self.robot,))

    def get(self, kind: Kind, key: str) -> dict[str, Any] | None:
        docs = self._query(f"SELECT doc FROM {kind} WHERE robot = ? AND key = ?", (self.robot, key))
        return docs[0] if docs else None

    def results(
        self,
        *,
        after_seq: int | None = None,
        before_seq: int | None = None,
        limit: int = 100,
        newest_first: bool,
    ) -> list[dict[str, Any]]:
        lo = -1 if after_seq is None else after_seq
        hi = 2**63 - 1 if before_seq is None else before_seq
        order = "DESC" if newest_first else "ASC"
        return self._query(
            f"SELECT doc FROM results WHERE robot = ? AND seq > ? AND seq < ? ORDER BY seq {order} LIMIT ?",
            (self.robot, lo, hi, int(limit)),
        )

    def keys(self, kind: Kind) -> list[str]:
        with self._lock:
            try:
                rows = (
                    self._c()
                    .execute(f"SELECT key FROM {kind} WHERE robot = ? ORDER BY seq", (self.robot,))
                    .fetchall()
                )
            except sqlite3.Error as exc:
                raise _convert(exc, "keys") from exc
        return [str(r[0]) for r in rows]

    def count(self, kind: Kind) -> int:
        with self._lock:
            try:
                row = (
                    self._c()
                    .execute(f"SELECT COUNT(*) FROM {kind} WHERE robot = ?", (self.robot,))
                    .fetchone()
                )
            except sqlite3.Error as exc:
                raise _convert(exc, "count") from exc
        return int(row[0])

    def max_seq(self) -> int:
        best = 0
        with self._lock:
            try:
                for kind in KINDS:
                    row = (
                        self._c()
                        .execute(f"SELECT MAX(seq) FROM {kind} WHERE robot = ?", (self.robot,))
                        .fetchone()
                    )
                    if row[0] is not None:
                        best = max(best, int(row[0]))
            except sqlite3.Error as exc:
                raise _convert(exc, "max_seq") from exc
        return best
