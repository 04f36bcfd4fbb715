"""The MongoDB long-term store (pymongo), for a robot fleet sharing one database.

URI ``mongodb://HOST:PORT/DB`` (DB defaults to ``mios``). Collections ``objects``, ``parameters``,
``skill_defaults``, ``results`` and ``task_starts`` (re-simulation seeds, :mod:`mios.viz.seed`) hold
plain documents with ``_id = "<robot>/<key>"``, the fields of the document (e.g. ``name``,
``O_T_OB`` as 16 numbers), ``robot``, ``seq`` and ``schema_version``, so that
``db.objects.find({robot: "panda"})`` in a MongoDB shell reads naturally. Indexes: unique ``(robot,
<key field>)`` on every collection and unique ``(robot, seq)`` on ``results`` (the order of
results); ``meta`` holds ``{_id: "schema", schema_version}``. No aggregation pipelines are used.
"""

from __future__ import annotations

import threading
from typing import Any

import pymongo
import pymongo.errors
from pymongo import ASCENDING, DESCENDING, DeleteOne, ReplaceOne
from pymongo.uri_parser import parse_uri

from mios.errors import StoreError, StoreUnavailable
from mios.memory.base import WriteOp, document_id
from mios.memory.documents import KEY_FIELD, KINDS, SCHEMA_VERSION, Kind, check_name

DEFAULT_DB = "mios"


def _convert(exc: Exception, what: str) -> StoreError:
    if isinstance(exc, pymongo.errors.ConnectionFailure | pymongo.errors.ServerSelectionTimeoutError):
        return StoreUnavailable(f"mongodb {what}: {type(exc).__name__}: {str(exc)[:300]}")
    return StoreError(f"mongodb {what}: {type(exc).__name__}: {str(exc)[:300]}")


def redact(uri: str) -> str:
    """The URI without a password (for logs and status)."""
    if "@" in uri and "://" in uri:
        scheme, rest = uri.split("://", 1)
        creds, host = rest.rsplit("@", 1)
        user = creds.split(":", 1)[0]
        return f"{scheme}://{user}:***@{host}"
    return uri


class MongoStore:
    """A :class:`mios.memory.base.LongTermStore` in MongoDB.

    ``timeout_s`` bounds how long one operation waits for an unreachable server (server selection and
    connect timeouts) unless the URI sets those options itself; the memory's writer thread retries.
    """

    backend = "mongodb"

    def __init__(self, uri: str, robot: str, *, timeout_s: float = 1.0) -> None:
        check_name(robot, "robot")
        try:
            parsed = parse_uri(uri)
        except (pymongo.errors.InvalidURI, pymongo.errors.ConfigurationError, ValueError) as exc:
            raise StoreError(f"invalid MongoDB URI {redact(uri)!r}: {exc}") from exc
        if not timeout_s > 0:
            raise StoreError(f"timeout_s must be > 0, got {timeout_s}")
        self.robot = robot
        self.uri = uri
        self.location = redact(uri)
        self.db_name: str = parsed.get("database") or DEFAULT_DB
        opts = {k.lower() for k in parsed.get("options", {})}
        kwargs: dict[str, Any] = {}
        ms = int(timeout_s * 1000)
        for name, value in (
            ("serverSelectionTimeoutMS", ms),
            ("connectTimeoutMS", ms),
            ("socketTimeoutMS", max(5 * ms, 5000)),
        ):
            if name.lower() not in opts:
                kwargs[name] = value
        self._kwargs = kwargs
        self._client: pymongo.MongoClient[dict[str, Any]] | None = None
        self._ready = False  # indexes created
        self._lock = threading.Lock()

    def _db(self) -> Any:
        with self._lock:
            if self._client is None:
                try:
                    self._client = pymongo.MongoClient(self.uri, **self._kwargs)
                except pymongo.errors.PyMongoError as exc:
                    raise _convert(exc, "connect") from exc
            return self._client[self.db_name]

    def open(self) -> None:
        db = self._db()
        if self._ready:
            return
        try:
            db.command("ping")
            meta = db["meta"].find_one({"_id": "schema"})
            if meta is None:
                db["meta"].replace_one(
                    {"_id": "schema"}, {"_id": "schema", "schema_version": SCHEMA_VERSION}, upsert=True
                )
            elif int(meta.get("schema_version", 1)) > SCHEMA_VERSION:
                raise StoreError(
                    f"database {self.db_name} has schema_version {meta['schema_version']}, newer than this "
                    f"release ({SCHEMA_VERSION})",
                    schema_version=int(meta["schema_version"]),
                )
            for kind in KINDS:
                db[kind].create_index(
                    [("robot", ASCENDING), (KEY_FIELD[kind], ASCENDING)], unique=True, name="robot_key"
                )
                db[kind].create_index(
                    [("robot", ASCENDING), ("seq", ASCENDING)], unique=kind == "results", name="robot_seq"
                )
        except pymongo.errors.PyMongoError as exc:
            raise _convert(exc, f"open {self.location}") from exc
        self._ready = True

    def close(self) -> None:
        with self._lock:
            if self._client is not None:
                self._client.close()
                self._client = None
            self._ready = False

    def write(self, ops: list[WriteOp]) -> None:
        if not ops:
            return
        self.open()  # (re)creates indexes after the server came back empty
        db = self._db()
        i = 0
        try:
            while i < len(ops):  # consecutive runs of one kind go as one ordered bulk write
                j = i
                while j < len(ops) and ops[j].kind == ops[i].kind:
                    j += 1
                requests: list[Any] = []
                for op in ops[i:j]:
                    _id = document_id(self.robot, op.key)
                    if op.doc_json is None:
                        requests.append(DeleteOne({"_id": _id}))
                    else:
                        requests.append(ReplaceOne({"_id": _id}, {"_id": _id, **op.document()}, upsert=True))
                db[ops[i].kind].bulk_write(requests, ordered=True)
                i = j
        except pymongo.errors.PyMongoError as exc:
            self._ready = isinstance(exc, pymongo.errors.OperationFailure) and self._ready
            raise _convert(exc, f"write of {len(ops)} ops") from exc

    def _find(
        self, kind: Kind, flt: dict[str, Any], sort: int | None = None, limit: int = 0
    ) -> list[dict[str, Any]]:
        db = self._db()
        try:
            cur = db[kind].find({"robot": self.robot, **flt})
            if sort is not None:
                cur = cur.sort("seq", sort)
            if limit:
                cur = cur.limit(int(limit))
            return [dict(d) for d in cur]
        except pymongo.errors.PyMongoError as exc:
            raise _convert(exc, f"read {kind}") from exc

    def load(self, kind: Kind) -> list[dict[str, Any]]:
        return self._find(kind, {}, ASCENDING)

    def get(self, kind: Kind, key: str) -> dict[str, Any] | None:
        docs = self._find(kind, {"_id": document_id(self.robot, key)})
        return docs[0] if docs else None

    def results(
        self,
        *,
        after_seq: int | None = None,
        before_seq: int | None = None,
        limit: int = 100,
        newest_first: bool,
    ) -> list[dict[str, Any]]:
        rng: dict[str, int] = {}
        if after_seq is not None:
            rng["$gt"] = int(after_seq)
        if before_seq is not None:
            rng["$lt"] = int(before_seq)
        flt: dict[str, Any] = {"seq": rng} if rng else {}
        return self._find("results", flt, DESCENDING if newest_first else ASCENDING, max(int(limit), 1))

    def keys(self, kind: Kind) -> list[str]:
        db = self._db()
        field = KEY_FIELD[kind]
        try:
            cur = db[kind].find({"robot": self.robot}, {field: 1, "seq": 1}).sort("seq", ASCENDING)
            return [str(d[field]) for d in cur]
        except pymongo.errors.PyMongoError as exc:
            raise _convert(exc, f"keys {kind}") from exc

    def count(self, kind: Kind) -> int:
        db = self._db()
        try:
            return int(db[kind].count_documents({"robot": self.robot}))
        except pymongo.errors.PyMongoError as exc:
            raise _convert(exc, f"count {kind}") from exc

    def max_seq(self) -> int:
        best = 0
        for kind in KINDS:
            docs = self._find(kind, {}, DESCENDING, 1)
            if docs:
                best = max(best, int(docs[0].get("seq", 0)))
        return best
