"""The write-behind queue between short-term memory (RAM) and a long-term store.

Callers :meth:`WriteQueue.put` immutable :class:`WriteOp` s and return at once; one background thread
writes them in order, in batches. While the store is unreachable it keeps them, retries with
exponential backoff and reports the degraded state; nothing is dropped and the order is kept.
``hold()`` defers writing while a task runs (long-term memory is written between tasks); ``flush``
asks for an immediate write and waits for it with a timeout.
"""

from __future__ import annotations

import itertools
import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from mios.errors import StoreError, StoreUnavailable
from mios.memory.base import LongTermStore, WriteOp

log = logging.getLogger("mios.memory")


@dataclass(frozen=True)
class CloseReport:
    """What :meth:`Memory.close` could and could not write to the long-term store."""

    written: int
    unwritten: tuple[str, ...]  # e.g. ("results/3f2c…", "objects/hole")
    last_error: str | None

    @property
    def ok(self) -> bool:
        return not self.unwritten

    def to_dict(self) -> dict[str, Any]:
        return {"written": self.written, "unwritten": list(self.unwritten), "last_error": self.last_error}


class WriteQueue:
    """Ordered write-behind of :class:`WriteOp` s into ``store`` by one daemon thread.

    ``on_connect`` runs in the writer thread before the first write after the store was unreachable
    at start (to load long-term memory late); it may raise StoreUnavailable to be retried.
    """

    def __init__(
        self,
        store: LongTermStore,
        *,
        connected: bool,
        initial_error: str | None = None,
        on_connect: Callable[[], None] | None = None,
        batch_size: int = 500,
        retry_initial_s: float = 0.05,
        retry_max_s: float = 2.0,
    ) -> None:
        if batch_size < 1 or not 0 < retry_initial_s <= retry_max_s:
            raise StoreError("need batch_size >= 1 and 0 < retry_initial_s <= retry_max_s")
        self.store = store
        self._on_connect = on_connect if not connected else None
        self._batch = batch_size
        self._retry = (retry_initial_s, retry_max_s)
        self._q: deque[WriteOp] = deque()
        self._cond = threading.Condition()
        self._enqueued = 0
        self._done = 0  # ops removed from the queue (written, or refused by the store)
        self._written = 0
        self._failed: list[tuple[str, str]] = []
        self._connected = connected
        self._last_error: str | None = initial_error
        self._durable_seq = 0
        self._hold = False
        self._kick = False
        self._waiters = 0
        self._stop = False
        self._thread = threading.Thread(target=self._run, name=f"mios-memory-{store.robot}", daemon=True)
        self._thread.start()

    # -- caller side (never blocks on the store) --------------------------------------------------
    def put(self, op: WriteOp) -> None:
        with self._cond:
            if self._stop:
                raise StoreError("memory is closed; the write was not accepted")
            self._q.append(op)
            self._enqueued += 1
            self._cond.notify_all()

    def hold(self, on: bool) -> None:
        with self._cond:
            self._hold = on
            self._kick = not on
            self._cond.notify_all()

    def flush(self, timeout: float | None = 10.0) -> bool:
        """Write everything queued so far (even while held); True when done within ``timeout`` s."""
        with self._cond:
            target = self._enqueued
            self._waiters += 1
            self._kick = True
            self._cond.notify_all()
            try:
                self._cond.wait_for(lambda: self._done >= target or not self._thread.is_alive(), timeout)
            finally:
                self._waiters -= 1
            return self._done >= target

    def status(self) -> dict[str, Any]:
        with self._cond:
            return {
                "backend": self.store.backend,
                "location": self.store.location,
                "connected": self._connected,
                "queued": len(self._q),
                "written": self._written,
                "failed": len(self._failed),
                "last_error": self._last_error,
                "holding": self._hold,
                "durable_seq": self._durable_seq,
            }

    @property
    def durable_seq(self) -> int:
        return self._durable_seq

    def close(self, timeout: float = 10.0) -> CloseReport:
        t_end = time.monotonic() + max(timeout, 0.0)
        self.hold(False)
        self.flush(timeout)
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        self._thread.join(max(t_end - time.monotonic(), 0.0) + 0.2)
        with self._cond:
            unwritten = tuple(op.describe() for op in self._q) + tuple(d for d, _ in self._failed)
            report = CloseReport(self._written, unwritten, self._last_error)
        if unwritten:
            log.error(
                "memory closed with %d unwritten operations: %s", len(unwritten), ", ".join(unwritten[:20])
            )
        if not self._thread.is_alive():
            try:
                self.store.close()
            except StoreError as exc:
                log.warning("closing %s: %s", self.store.location, exc)
        return report

    # -- writer thread ----------------------------------------------------------------------------
    def _ready(self) -> bool:
        if self._stop:
            return True
        if self._on_connect is not None:
            return True
        return bool(self._q) and (not self._hold or self._waiters > 0 or self._kick)

    def _run(self) -> None:
        backoff = self._retry[0]
        size = self._batch  # halved after a failed attempt (a slow server times out on big batches)
        while True:
            with self._cond:
                self._cond.wait_for(self._ready)
                if self._stop:
                    return
                self._kick = False
                batch = list(itertools.islice(self._q, size))
            try:
                if self._on_connect is not None:
                    try:
                        self._on_connect()
                    except StoreUnavailable:
                        raise
                    except StoreError as exc:  # e.g. a database of a newer release: wait for a human
                        self._degraded(exc)
                        with self._cond:
                            self._cond.wait_for(lambda: self._stop, timeout=self._retry[1])
                        continue
                    self._on_connect = None
                if batch:
                    self.store.write(batch)
                self._done_with(batch, [])
                backoff = self._retry[0]
                size = min(size + max(size // 4, 1), self._batch)
            except StoreUnavailable as exc:
                self._degraded(exc)
                size = max(size // 2, 1)
                with self._cond:
                    self._cond.wait_for(lambda: self._stop or self._kick, timeout=backoff)
                backoff = min(backoff * 2.0, self._retry[1])
            except StoreError as exc:  # the store refused something: find which op, keep the rest
                self._write_singly(batch, exc)
            except Exception as exc:  # a bug must not kill the writer silently
                log.exception("memory writer: unexpected error")
                self._degraded(exc)
                with self._cond:
                    self._cond.wait_for(lambda: self._stop, timeout=self._retry[1])

    def _write_singly(self, batch: list[WriteOp], first: StoreError) -> None:
        log.warning("memory writer: batch refused (%s); retrying one by one", first)
        done: list[WriteOp] = []
        failed: list[tuple[str, str]] = []
        for op in batch:
            try:
                self.store.write([op])
            except StoreUnavailable as exc:
                self._degraded(exc)
                break
            except StoreError as exc:
                log.error("memory writer: %s refused by %s: %s", op.describe(), self.store.backend, exc)
                failed.append((op.describe(), exc.message))
            done.append(op)
        self._done_with(done, failed)

    def _done_with(self, ops: list[WriteOp], failed: list[tuple[str, str]]) -> None:
        with self._cond:
            for _ in ops:
                self._q.popleft()
            self._done += len(ops)
            self._written += len(ops) - len(failed)
            self._failed.extend(failed)
            if failed:
                self._last_error = failed[-1][1]
            if ops:
                self._durable_seq = max(self._durable_seq, max(op.seq for op in ops))
            if not self._connected:
                log.warning("memory: %s %s is reachable again", self.store.backend, self.store.location)
            self._connected = True
            self._cond.notify_all()

    def _degraded(self, exc: Exception) -> None:
        with self._cond:
            if self._connected:
                log.warning(
                    "memory: %s %s unreachable, running on short-term memory (%d queued): %s",
                    self.store.backend,
                    self.store.location,
                    len(self._q),
                    exc,
                )
            self._connected = False
            self._last_error = str(exc)
            self._cond.notify_all()
