"""The long-term store protocol and the write operations that cross from callers to the writer thread."""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, Protocol

from mios.errors import ValidationError
from mios.memory.documents import KINDS, Kind


@dataclass(frozen=True)
class WriteOp:
    """One queued change of long-term memory: upsert ``doc_json`` under ``key``, or delete (``None``).

    ``doc_json`` is the complete stored document (with ``robot``, ``seq``, ``schema_version``) as
    JSON text, so the operation is immutable while it waits in the queue. Ops are idempotent: a
    store may apply the same op twice (after a retry) with the same outcome.
    """

    kind: Kind
    key: str
    seq: int
    doc_json: str | None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValidationError("kind", f"unknown document kind {self.kind!r}", valid=list(KINDS))
        if not isinstance(self.key, str) or not self.key:
            raise ValidationError("key", "must be a non-empty string")
        if not isinstance(self.seq, int) or self.seq < 0:
            raise ValidationError("seq", f"must be a non-negative integer, got {self.seq!r}")

    @property
    def is_delete(self) -> bool:
        return self.doc_json is None

    def document(self) -> dict[str, Any]:
        if self.doc_json is None:
            raise ValidationError("doc_json", "a delete operation has no document")
        doc: dict[str, Any] = json.loads(self.doc_json)
        return doc

    def describe(self) -> str:
        return f"{'delete ' if self.is_delete else ''}{self.kind}/{self.key}"


def document_id(robot: str, key: str) -> str:
    """The ``_id`` of a stored document: ``<robot>/<key>`` (readable, unique across a fleet's robots)."""
    return f"{robot}/{key}"


class LongTermStore(Protocol):
    """A durable store of one robot's documents. Every method may raise
    :class:`mios.errors.StoreUnavailable` (transient: retry later) or :class:`mios.errors.StoreError`
    (the request itself failed). Implementations are safe to call from several threads."""

    backend: str  # "sqlite" or "mongodb"
    location: str  # file path or URI without credentials
    robot: str

    def open(self) -> None:
        """Connect and create tables/indexes; raise StoreUnavailable if the store cannot be reached."""
        ...

    def close(self) -> None: ...

    def write(self, ops: list[WriteOp]) -> None:
        """Apply ``ops`` in order (all or, after an outage, some: they are idempotent, so retry all)."""
        ...

    def load(self, kind: Kind) -> list[dict[str, Any]]:
        """Every stored document of ``kind`` for this robot (not for ``results``: use :meth:`results`)."""
        ...

    def get(self, kind: Kind, key: str) -> dict[str, Any] | None: ...

    def results(
        self,
        *,
        after_seq: int | None = None,
        before_seq: int | None = None,
        limit: int = 100,
        newest_first: bool,
    ) -> list[dict[str, Any]]:
        """Task results of this robot with ``after_seq < seq < before_seq``, ordered by ``seq``."""
        ...

    def count(self, kind: Kind) -> int: ...

    def keys(self, kind: Kind) -> list[str]:
        """The keys of this robot's documents of ``kind``, oldest (lowest ``seq``) first."""
        ...

    def max_seq(self) -> int:
        """The largest ``seq`` stored for this robot in any kind (0 when empty)."""
        ...
