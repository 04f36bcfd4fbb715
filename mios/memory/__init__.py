"""mios.memory: short-term memory (RAM) and long-term memory (MongoDB or an embedded sqlite file).

``open_memory(robot, db=URI)`` uses MongoDB; ``open_memory(robot, data_dir=DIR)`` or no argument the
embedded store (default ``$XDG_DATA_HOME/mios/<robot>``); ``Memory(robot)`` is RAM only.
"""

from __future__ import annotations

import os
from typing import Any

from mios.errors import ConfigError
from mios.memory.base import LongTermStore, WriteOp
from mios.memory.documents import SCHEMA_VERSION, ObjectRecord, validate_result
from mios.memory.memory import Memory
from mios.memory.mongo_store import MongoStore
from mios.memory.sqlite_store import SqliteStore, default_data_dir
from mios.memory.writer import CloseReport

__all__ = [
    "SCHEMA_VERSION",
    "CloseReport",
    "LongTermStore",
    "Memory",
    "MongoStore",
    "ObjectRecord",
    "SqliteStore",
    "WriteOp",
    "default_data_dir",
    "open_memory",
    "open_store",
    "validate_result",
]


def open_store(
    robot: str, *, db: str | None = None, data_dir: str | os.PathLike[str] | None = None
) -> LongTermStore:
    """The long-term store for ``mios serve --db URI | --data-dir DIR`` (not yet opened)."""
    if db is not None and data_dir is not None:
        raise ConfigError("give either a MongoDB URI (--db) or a data dir (--data-dir), not both")
    if db is not None:
        if not db.startswith(("mongodb://", "mongodb+srv://")):
            raise ConfigError(f"--db must be a mongodb:// URI, got {db!r}", valid="mongodb://HOST:PORT/DB")
        return MongoStore(db, robot)
    return SqliteStore(data_dir if data_dir is not None else default_data_dir(robot), robot)


def open_memory(
    robot: str, *, db: str | None = None, data_dir: str | os.PathLike[str] | None = None, **kwargs: Any
) -> Memory:
    """A :class:`Memory` on MongoDB (``db``) or the embedded store, loaded into RAM (see Memory)."""
    return Memory(robot, open_store(robot, db=db, data_dir=data_dir), **kwargs)
