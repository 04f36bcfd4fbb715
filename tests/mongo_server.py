"""A real MongoDB wire server for tests: jongodb (npm ``@jongodb/memory-server-bin-linux-x64-gnu``).

``make test`` installs it under ``.tools/`` and exports its absolute path as ``MIOS_JONGODB``. When the
binary is missing the MongoDB tests are skipped with a loud reason naming it (never silently).
Fixtures: ``mongo_server`` (one server per test session) and ``mongo_uri`` (a fresh database on it per
test). :class:`JongoServer` starts/stops a server on a given port, for outage tests.
"""

from __future__ import annotations

import os
import socket
import subprocess
import tempfile
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import IO

import pymongo
import pymongo.errors
import pytest

PACKAGE = "@jongodb/memory-server-bin-linux-x64-gnu"
_REPO = Path(__file__).resolve().parent.parent
_DEFAULT = _REPO / ".tools" / "node_modules" / PACKAGE / "bin" / "jongodb"


def jongodb_binary() -> Path | None:
    env = os.environ.get("MIOS_JONGODB")
    for cand in ([Path(env)] if env else []) + [_DEFAULT]:
        if cand.is_file() and os.access(cand, os.X_OK):
            return cand
    return None


def require_jongodb() -> Path:
    path = jongodb_binary()
    if path is None:
        pytest.skip(
            f"!!! MongoDB TESTS SKIPPED: jongodb binary not found (MIOS_JONGODB="
            f"{os.environ.get('MIOS_JONGODB')!r}, default {_DEFAULT}). Install it with "
            f"`mkdir -p .tools && npm install --no-audit --no-fund --prefix .tools {PACKAGE}` "
            "or run `make test` !!!"
        )
    return path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class JongoServer:
    """One jongodb process on 127.0.0.1:``port`` (in-memory: its data is gone when it stops)."""

    def __init__(self, binary: Path, port: int | None = None) -> None:
        self.binary = binary
        self.port = port or free_port()
        self.proc: subprocess.Popen[bytes] | None = None
        self._log: IO[bytes] = tempfile.TemporaryFile()  # noqa: SIM115  (lives as long as the server)

    @property
    def base_uri(self) -> str:
        return f"mongodb://127.0.0.1:{self.port}"

    def uri(self, db: str) -> str:
        return f"{self.base_uri}/{db}"

    def start(self, timeout: float = 30.0) -> JongoServer:
        if self.proc is not None:
            raise RuntimeError("server already running")
        self._log.close()
        self._log = tempfile.TemporaryFile()  # noqa: SIM115
        self.proc = subprocess.Popen(
            [str(self.binary), f"--port={self.port}"], stdout=subprocess.DEVNULL, stderr=self._log
        )
        deadline = time.monotonic() + timeout
        client: pymongo.MongoClient[dict[str, object]] = pymongo.MongoClient(
            self.base_uri, serverSelectionTimeoutMS=300, connectTimeoutMS=300
        )
        try:
            while True:
                if self.proc.poll() is not None:
                    self._log.seek(0)
                    err = self._log.read().decode(errors="replace")
                    rc, self.proc = self.proc.returncode, None
                    raise RuntimeError(f"jongodb exited with {rc} on port {self.port}: {err[-2000:]}")
                try:
                    client.admin.command("ping")
                    return self
                except pymongo.errors.PyMongoError as exc:
                    if time.monotonic() > deadline:
                        self.stop()
                        raise RuntimeError(
                            f"jongodb did not answer a ping on port {self.port} in {timeout} s"
                        ) from exc
                    time.sleep(0.05)
        finally:
            client.close()

    def stop(self) -> None:
        """Kill the server (an abrupt outage, not a clean shutdown)."""
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait(timeout=10)
            self.proc = None
            self._log.close()


@pytest.fixture(scope="session")
def mongo_server() -> Iterator[JongoServer]:
    server = JongoServer(require_jongodb()).start()
    try:
        yield server
    finally:
        server.stop()


@pytest.fixture
def mongo_uri(mongo_server: JongoServer) -> str:
    """A database of its own on the session's server (jongodb cannot drop databases)."""
    return mongo_server.uri(f"t_{uuid.uuid4().hex[:12]}")
