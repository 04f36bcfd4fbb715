"""Websocket server: JSON-RPC 2.0 at ``/``, the MIOS wire format at ``/mios/core``.

* TLS (optional): ``start(..., ssl=context)`` serves ``wss://`` only; a plain client fails its
  handshake (there is no plain listener on that port).
* Plain HTTP GET (no upgrade): handed to the optional ``http`` handler (the dashboard,
  :mod:`mios.viz.dashboard`) after the same token check; the websocket endpoints are unchanged.
* Token (optional): checked during the opening handshake, from ``Authorization: Bearer T`` or the
  query ``?token=T``; refused with HTTP 401 and a reason in the body. The token's role (operator,
  or observer for the ``observer_token``) and the peer's address hold for the whole connection
  (:mod:`mios.interface.auth`): an observer's calls that are not read-only answer AuthError.
* Message size: frames over ``max_message_bytes`` close the connection with 1009 (message too big).
* Concurrency: each JSON-RPC message is handled in its own task (at most ``MAX_IN_FLIGHT`` per
  connection), so a blocking ``wait_for_task`` does not hold up other calls; responses are sent
  as they complete (match them by ``id``). The MIOS endpoint has no ids, so its messages are
  answered in order, one at a time per connection (MIOS clients use one connection per call).
* A client that goes away mid-call: the call still runs to completion in the service; its
  response is dropped. Nothing a client sends can stop the server.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import weakref
from http import HTTPStatus
from ssl import SSLContext
from typing import Any
from urllib.parse import parse_qs, urlsplit

from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Request, Response

from mios.interface.auth import OPERATOR, Caller, Tokens
from mios.interface.jsonrpc import Dispatcher
from mios.interface.mios_wire import MiosWire

log = logging.getLogger("mios.interface.ws")

MAX_IN_FLIGHT = 32
JSONRPC_PATH = "/"
MIOS_PATH = "/mios/core"
TOKEN_COOKIE = "mios_token"


def _cookie(header: str, name: str) -> str | None:
    for part in header.split(";"):
        k, _, v = part.strip().partition("=")
        if k == name and v:
            return v
    return None


def check_token(expected: str | None, authorization: str | None, query_token: str | None) -> str | None:
    """None if authorised by the one token ``expected``, else the reason for refusing."""
    return Tokens(expected).authenticate(authorization, query_token)[1]


# The server side of the opening handshake (after TCP and TLS): websockets' default is 10 s, after
# which the server drops the connection and the client sees "did not receive a valid HTTP
# response". On a loaded host (a 2-core CI machine running the suite next to a fast-mode robot
# process) the interface process can be starved that long; the client's own open timeout
# (``RpcClient(timeout=…)``) is what should bound a slow connect, so the server waits longer.
HANDSHAKE_TIMEOUT_S = 60.0


class WsServer:
    """Serves one :class:`Dispatcher` over websockets."""

    def __init__(
        self,
        dispatcher: Dispatcher,
        token: str | None = None,
        http: Any = None,
        observer_token: str | None = None,
    ) -> None:
        self.dispatcher = dispatcher
        self.http = http  # an object with ``async handle(connection, request) -> Response``
        self.mios = MiosWire(dispatcher)
        self.tokens = Tokens(token, observer_token)
        self.server: Server | None = None
        self._calls: set[asyncio.Task[Any]] = set()
        self._roles: weakref.WeakKeyDictionary[ServerConnection, str] = weakref.WeakKeyDictionary()

    @property
    def token(self) -> str | None:
        return self.tokens.operator

    async def start(self, host: str, port: int, ssl: SSLContext | None = None) -> int:
        self.server = await serve(
            self._connection,
            host,
            port,
            max_size=self.dispatcher.max_message_bytes,
            open_timeout=HANDSHAKE_TIMEOUT_S,
            process_request=self._process_request,
            compression=None,
            ping_interval=20,
            ping_timeout=20,
            ssl=ssl,
        )
        sock = next(iter(self.server.sockets))
        return int(sock.getsockname()[1])

    async def close(self) -> None:
        if self.server is not None:
            self.server.close()
            await self.server.wait_closed()
        if self._calls:
            await asyncio.wait(set(self._calls), timeout=1.0)

    async def _process_request(self, connection: ServerConnection, request: Request) -> Response | None:
        url = urlsplit(request.path)
        plain_http = self.http is not None and "websocket" not in request.headers.get("Upgrade", "").lower()
        if not plain_http and url.path not in (JSONRPC_PATH, MIOS_PATH):
            return _respond(
                connection, HTTPStatus.NOT_FOUND, f"unknown path {url.path[:100]!r}; use / or /mios/core"
            )
        tokens = parse_qs(url.query).get("token")
        given = tokens[0] if tokens else None
        if plain_http and given is None:  # a page's own requests (scripts, meshes) carry the cookie
            given = _cookie(request.headers.get("Cookie", ""), TOKEN_COOKIE)
        role, reason = self.tokens.authenticate(request.headers.get("Authorization"), given)
        if role is None or reason is not None:
            log.warning("refused websocket connection from %s: %s", connection.remote_address, reason)
            return _respond(connection, HTTPStatus.UNAUTHORIZED, reason or "unauthorized")
        self._roles[connection] = role
        if plain_http:
            response: Response = await self.http.handle(connection, request)
            if self.token and tokens:  # the token was valid: let the page's next requests carry it
                cookie = f"{TOKEN_COOKIE}={tokens[0]}; Path=/; HttpOnly; SameSite=Strict"
                response.headers["Set-Cookie"] = cookie
            return response
        return None

    async def _connection(self, ws: ServerConnection) -> None:
        path = urlsplit(ws.request.path).path if ws.request else JSONRPC_PATH
        peer = ws.remote_address[0] if ws.remote_address else None
        role = self._roles.pop(ws, None if self.tokens.required else OPERATOR)
        if role is None:  # never authenticated (cannot happen through the handshake): fail closed
            await ws.close(1008, "unauthorized")
            return
        caller = Caller(role, peer)
        try:
            if path == MIOS_PATH:
                async for message in ws:
                    await self._reply(ws, await self.mios.handle(message, caller))
            else:
                slots = asyncio.Semaphore(MAX_IN_FLIGHT)
                async for message in ws:
                    await slots.acquire()
                    task = asyncio.create_task(self._jsonrpc(ws, message, slots, caller))
                    self._calls.add(task)
                    task.add_done_callback(self._calls.discard)
        except ConnectionClosed:
            pass

    async def _jsonrpc(
        self, ws: ServerConnection, message: str | bytes, slots: asyncio.Semaphore, caller: Caller
    ) -> None:
        try:
            reply = await self.dispatcher.handle(message, caller)
            if reply is not None:
                await self._reply(ws, reply)
        except Exception:  # the dispatcher never raises; belt and braces for the server's sake
            log.exception("unexpected error while handling a websocket message")
        finally:
            slots.release()

    @staticmethod
    async def _reply(ws: ServerConnection, reply: str | bytes) -> None:
        with contextlib.suppress(ConnectionClosed):  # the client left; the call itself already ran
            await ws.send(reply if isinstance(reply, str) else reply.decode())


def _respond(connection: ServerConnection, status: HTTPStatus, reason: str) -> Response:
    response = connection.respond(status, reason + "\n")
    if status == HTTPStatus.UNAUTHORIZED:
        response.headers = Headers(response.headers)
        response.headers["WWW-Authenticate"] = 'Bearer realm="mios"'
    return response
