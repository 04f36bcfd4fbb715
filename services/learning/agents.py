"""Agents: one mios daemon each, spoken to only through its public JSON-RPC/websocket protocol.

Public API
----------
``TrialRequest`` (frozen): ``trial, attempt, seed, skill, objects, parameters, scene, lease_s``.
``TrialOutcome`` (frozen): ``trial, attempt, agent, result`` (the TaskResult dict of
    ``wait_for_task``), ``scene`` (what ``reset_scene`` returned, or ``None``), wall timings
    ``reset_s, run_s, total_s`` and ``started_at`` (Unix time).
``AgentFailure(MiosError)``: the agent (not the trial) failed: unreachable, connection lost, lease
    expired (hung), or it refused in a way another agent might not. The engine marks the agent
    unhealthy and re-runs the trial elsewhere.
``TrialRejected(LearningError)``: the daemon rejected the *request* as invalid (bad parameter,
    unknown object or scene parameter): every agent would, so the experiment stops with it.
``Agent`` (abstract): one daemon as the engine sees it. Transports implement ``call`` and
    ``close``; the rest is shared: ``describe()`` -> ``list_skills`` result; ``skill(name)`` -> that
    skill's description; ``probe(timeout)`` -> bool (the daemon answers); ``run_trial(request) ->
    TrialOutcome``: ``reset_scene(seed, overrides)`` (skipped on agents without simulation),
    ``start_task`` with one skill, ``wait_for_task`` until done within the lease (robot time
    ``t_max`` + a wall-time margin); a lease that runs out stops the task (best effort) and raises
    ``AgentFailure``. ``url`` names the agent, ``location`` is where its daemon runs now,
    ``places()`` everywhere it ran. Not thread-safe: the engine gives every agent its own thread.
``AgentClient(url, token=None, connect_timeout=5.0, ca=None)``: JSON-RPC over ``ws://``/``wss://``.
``GrpcAgentClient(url, token=None, connect_timeout=5.0, ca=None)``: the same over ``grpc://``
    (``grpcs://``, or ``ca`` given: TLS) through ``mios.v1.Agent/Call``.
``parse_agent_url(url) -> AgentURL``, ``check_agent_url(url) -> str`` (one daemon's URL).
``connect_agent(url, token=None, ca=None) -> Agent``: the client for one daemon URL. The clients
    for a whole ``--agents`` list (``ray://`` entries included) come from
    :func:`services.learning.agent_pool.open_agents`.
Tokens: argument or ``MIOS_TOKEN``. ``ca``: a PEM file of the authority to trust (default: the
system's).
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import time
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any
from urllib.parse import parse_qs, urlparse

import grpc
from websockets.exceptions import InvalidStatus, WebSocketException
from websockets.sync.client import ClientConnection, connect

from mios.errors import LearningError, MiosError, ValidationError
from mios.interface.client import RemoteError, client_ssl_context, grpc_channel_credentials
from mios.interface.pb import agent_pb2, agent_pb2_grpc

# JSON-RPC codes: invalid params; the daemon's "method not found" for reset_scene on real robots
_INVALID_PARAMS = -32602
_METHOD_NOT_FOUND = -32601
_REJECT_CODES = {"invalid_value", "validation_error", "skill_error"}


class AgentFailure(MiosError):
    """The agent failed (unreachable, connection lost, hung past its lease, refused a task)."""

    code = "agent_failure"


class TrialRejected(LearningError):
    """The daemon rejected the trial request as invalid; no other agent would accept it either."""

    code = "trial_rejected"


@dataclass(frozen=True)
class TrialRequest:
    trial: int
    attempt: int
    seed: int
    skill: str
    objects: Mapping[str, str]
    parameters: Mapping[str, Any]
    scene: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    lease_s: float = 60.0
    # skills run untimed after the reset and before the trial's task (a problem's [[problem.setup]])
    setup: tuple[Mapping[str, Any], ...] = ()


@dataclass(frozen=True)
class TrialOutcome:
    trial: int
    attempt: int
    agent: str
    result: Mapping[str, Any]
    scene: Mapping[str, Any] | None
    reset_s: float
    run_s: float
    total_s: float
    started_at: float


AGENT_SCHEMES = ("ws", "wss", "grpc", "grpcs", "ray")


@dataclass(frozen=True)
class AgentURL:
    """One parsed ``--agents`` entry: ``ws://HOST:P/``, ``wss://…``, ``grpc://HOST:P+1``, ``grpcs://…``
    or ``ray://ADDRESS?agents=N[&scene=S]`` (``options`` holds the query, ray only)."""

    scheme: str
    host: str
    port: int | None
    text: str
    options: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({}))

    @property
    def tls(self) -> bool:
        return self.scheme in ("wss", "grpcs")


def parse_agent_url(url: str, field_name: str = "agents") -> AgentURL:
    """Parse one agent URL or raise ``ValidationError`` saying what is wrong and what is valid."""
    text = url.strip()
    try:
        u = urlparse(text)
        u.hostname  # noqa: B018  (raises ValueError for a malformed IPv6 host)
    except ValueError as exc:
        raise ValidationError(field_name, f"agent URL {url!r} is malformed: {exc}") from None
    if u.scheme not in AGENT_SCHEMES:
        raise ValidationError(
            field_name,
            f"agent URL {url!r} must look like ws://HOST:PORT/, grpc://HOST:PORT or ray://ADDRESS?agents=N",
            valid=list(AGENT_SCHEMES),
        )
    if u.scheme == "ray":
        if not u.netloc:
            raise ValidationError(field_name, f"{url!r}: ray:// needs an ADDRESS (HOST:PORT or auto)")
        opts: dict[str, str] = {}
        for key, values in parse_qs(u.query, keep_blank_values=True).items():
            if len(values) != 1:
                raise ValidationError(field_name, f"{url!r}: {key} is given {len(values)} times")
            opts[key] = values[0]
        return AgentURL("ray", u.netloc, None, text, MappingProxyType(opts))
    if not u.hostname:
        raise ValidationError(field_name, f"agent URL {url!r} has no host ({u.scheme}://HOST:PORT)")
    try:
        port = u.port
    except ValueError:
        port = None
    if port is None:
        raise ValidationError(field_name, f"agent URL {url!r} needs a port ({u.scheme}://HOST:PORT)")
    if u.scheme in ("grpc", "grpcs") and u.path not in ("", "/"):
        raise ValidationError(field_name, f"agent URL {url!r}: a gRPC URL has no path (grpc://HOST:PORT)")
    return AgentURL(u.scheme, u.hostname, port, text)


def check_agent_url(url: str, field_name: str = "agents") -> str:
    """``url`` stripped if it is one daemon's URL (ws, wss, grpc, grpcs), else ``ValidationError``."""
    parsed = parse_agent_url(url, field_name)
    if parsed.scheme == "ray":
        raise ValidationError(
            field_name, f"{url!r} names a Ray fleet, not one daemon", valid=["ws", "wss", "grpc", "grpcs"]
        )
    return parsed.text


def _remote_code(exc: RemoteError) -> str | None:
    data = exc.remote
    return str(data.get("code")) if isinstance(data, Mapping) and data.get("code") else None


def _token(token: str | None) -> str | None:
    return token if token is not None else os.environ.get("MIOS_TOKEN") or None


def trial_result(task_result: Mapping[str, Any], n_setup: int) -> dict[str, Any]:
    """The trial's result from a task of ``n_setup`` set-up skills and the skill under test.

    The set-up succeeded: the skill under test's own record (success, state, error, duration,
    cost terms, heuristic) over the task's (its physics verdict and metrics are the task's end,
    which is the skill's end), with the set-up's records under ``setup``. A set-up skill failed:
    a failed trial with ``setup_failed`` (the skill under test never ran: no heuristic, the time
    counts as t_max) and the task's own result under ``setup``. A task that did not finish (stopped,
    refused) is returned as it is."""
    records = task_result.get("skills")
    if not isinstance(records, list) or len(records) != n_setup + 1:
        return dict(task_result)
    setup, own = records[:n_setup], records[n_setup]
    if not all(isinstance(r, Mapping) and r.get("success") is True for r in setup):
        err = task_result.get("error")
        msg = err.get("message") if isinstance(err, Mapping) else err
        return {
            **{
                k: v
                for k, v in task_result.items()
                if k in ("task_uuid", "name", "started_at", "finished_at")
            },
            "success": False,
            "state": "setup_failed",
            "setup_failed": True,
            "duration": None,
            "heuristic": None,
            "cost": {},
            "error": {"message": f"setup failed: {msg}"},
            "setup": dict(task_result),
        }
    if not isinstance(own, Mapping):
        return dict(task_result)
    return {
        **dict(task_result),
        "duration": own.get("duration"),
        "cost": dict(own.get("cost") or {}),
        "heuristic": own.get("heuristic"),
        "skills": [dict(own)],
        "setup": {"skills": [dict(r) for r in setup]},
    }


class Agent(ABC):
    """One daemon as the engine sees it: ``call`` and ``close`` are the transport; probing,
    describing and running a trial within its lease are the same for every transport."""

    url: str
    # the last task this agent started and has not seen end (a lease that ran out, a connection
    # lost in the middle of wait_for_task); stopped before the agent's next trial resets the scene
    _pending_task: str | None = None

    @abstractmethod
    def call(self, method: str, params: dict[str, Any] | None = None, timeout: float = 10.0) -> Any:
        """One call of the daemon's method table; a transport failure raises ``AgentFailure`` (and
        drops the connection), an error answer ``RemoteError``."""

    @abstractmethod
    def close(self) -> None:
        """Drop the connection (the next call reconnects)."""

    @property
    def location(self) -> str:
        """Where the daemon answering this agent's calls runs now (a trial's ``agent``)."""
        return self.url

    def places(self) -> list[str]:
        """Every location this agent had, oldest first (one for a fixed daemon)."""
        return [self.location]

    # ---- queries ---------------------------------------------------------------------------
    def probe(self, timeout: float = 2.0) -> bool:
        """Whether the daemon answers (any answer, even an error object, means it is alive)."""
        try:
            self.call("get_state", timeout=timeout)
            return True
        except RemoteError:
            return True
        except AgentFailure:
            self.close()
            return False

    def describe(self) -> dict[str, Any]:
        try:
            result = self.call("list_skills")
        except RemoteError as exc:
            raise AgentFailure(f"{self.url}: list_skills failed: {exc}", agent=self.url) from None
        if not isinstance(result, Mapping) or not isinstance(result.get("skills"), list):
            raise AgentFailure(f"{self.url}: list_skills returned no skill list", agent=self.url)
        return dict(result)

    def skill(self, name: str) -> dict[str, Any]:
        skills = self.describe()["skills"]
        for s in skills:
            if isinstance(s, Mapping) and s.get("skill") == name:
                return dict(s)
        raise ValidationError(
            "problem.skill",
            f"agent {self.url} has no skill {name!r}",
            valid=sorted(str(s.get("skill")) for s in skills if isinstance(s, Mapping)),
        )

    # ---- one trial -------------------------------------------------------------------------
    def _reject_or_fail(self, exc: RemoteError, what: str, request: TrialRequest) -> MiosError:
        code = _remote_code(exc)
        if exc.rpc_code == _INVALID_PARAMS or code in _REJECT_CODES:
            field_name = exc.remote.get("field") if isinstance(exc.remote, Mapping) else None
            return TrialRejected(
                f"{what} rejected by {self.url} (trial {request.trial}): {exc}",
                field=field_name,
                agent=self.url,
            )
        return AgentFailure(f"{self.url}: {what} failed: {exc}", agent=self.url)

    def run_trial(self, request: TrialRequest) -> TrialOutcome:
        """reset_scene (seeded), then the trial's task; with set-up skills, one task of the set-up
        skills followed by the skill under test, whose own record is the trial's result
        (:func:`trial_result`).

        One task, not a set-up task and then the trial's task: between two tasks an idle
        fast-mode daemon keeps stepping the scene in wall time until it is at rest (a hold with
        the key in the lock may not come to rest), so the skill under test started from a state
        that depended on how long the ``start_task`` round trip took — measured on the task
        board: the same extraction trial 0.804–0.814 s, contact forces 4.9–14.5 N, with pauses of
        0–1 s. Within one task the next skill starts on the next control cycle, whatever the wall
        time."""
        t0 = time.monotonic()
        started_at = time.time()
        scene: Mapping[str, Any] | None = None
        if self._pending_task is not None:
            self._stop_quietly(self._pending_task)
        try:
            scene = self._reset(request)
        except RemoteError as exc:
            if exc.rpc_code != _METHOD_NOT_FOUND or request.scene:
                raise self._reject_or_fail(exc, "reset_scene", request) from None
            scene = None  # a real robot: no scene to reset
        t1 = time.monotonic()
        setup = [
            {
                "skill": s["skill"],
                "objects": dict(s.get("objects", {})),
                "parameters": dict(s.get("parameters", {})),
            }
            for s in request.setup
        ]
        task = {
            "skill": request.skill,
            "objects": dict(request.objects),
            "parameters": dict(request.parameters),
        }
        try:
            started = self.call("start_task", {"skills": [*setup, task]}, timeout=10.0)
        except RemoteError as exc:
            raise self._reject_or_fail(exc, "start_task", request) from None
        uuid = started.get("task_uuid") if isinstance(started, Mapping) else None
        if not isinstance(uuid, str):
            raise AgentFailure(f"{self.url}: start_task returned no task_uuid", agent=self.url)
        self._pending_task = uuid
        result = self._wait(uuid, request, deadline=t1 + request.lease_s)
        if setup:
            result = trial_result(result, len(setup))
        t2 = time.monotonic()
        return TrialOutcome(
            trial=request.trial,
            attempt=request.attempt,
            agent=self.location,
            result=result,
            scene=scene,
            reset_s=t1 - t0,
            run_s=t2 - t1,
            total_s=t2 - t0,
            started_at=started_at,
        )

    def _reset(self, request: TrialRequest) -> Any:
        """``reset_scene``; refused because a task this agent does not know of runs (a
        ``start_task`` whose answer was lost under load, so no uuid to stop; or another client's),
        it waits for that task to end (it is not stopped: it may not be this agent's), at most a
        lease, and resets once more."""
        params = {"seed": request.seed, "overrides": dict(request.scene)}
        try:
            return self.call("reset_scene", params, timeout=30.0)
        except RemoteError as exc:
            running = exc.remote.get("running") if isinstance(exc.remote, Mapping) else None
            if not isinstance(running, str) or not self._wait_out(running, request.lease_s):
                raise
        return self.call("reset_scene", params, timeout=30.0)

    def _wait_out(self, uuid: str, lease_s: float) -> bool:
        """Wait until task ``uuid`` is no longer running (True) or ``lease_s`` passed (False)."""
        deadline = time.monotonic() + lease_s
        while (left := deadline - time.monotonic()) > 0:
            step = min(left, 30.0)
            try:
                result = self.call("wait_for_task", {"task_uuid": uuid, "timeout": step}, timeout=step + 3.0)
            except RemoteError:  # the daemon does not know it (any more): nothing of it runs
                return True
            if not (isinstance(result, Mapping) and result.get("state") == "running"):
                return True
        return False

    def _wait(self, uuid: str, request: TrialRequest, deadline: float) -> dict[str, Any]:
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                self._stop_quietly(uuid)
                raise AgentFailure(
                    f"{self.url}: trial {request.trial} exceeded its lease of {request.lease_s:.1f} s",
                    agent=self.url,
                )
            step = min(left, 30.0)
            try:
                result = self.call("wait_for_task", {"task_uuid": uuid, "timeout": step}, timeout=step + 3.0)
            except RemoteError as exc:
                raise AgentFailure(f"{self.url}: wait_for_task failed: {exc}", agent=self.url) from None
            if not isinstance(result, Mapping):
                raise AgentFailure(f"{self.url}: wait_for_task returned {result!r}", agent=self.url)
            if result.get("state") != "running":
                if self._pending_task == uuid:
                    self._pending_task = None
                return dict(result)

    def _stop_quietly(self, uuid: str) -> None:
        """Stop an overdue trial's task and wait until it has ended, so that this agent's next
        trial does not find it still running (reset_scene is refused while a task runs)."""
        with contextlib.suppress(AgentFailure, RemoteError):
            self.call("stop_task", {"task_uuid": uuid}, timeout=10.0)
        try:
            result = self.call("wait_for_task", {"task_uuid": uuid, "timeout": 10.0}, timeout=13.0)
        except RemoteError:  # the daemon does not know the task (it restarted): nothing runs
            result = None
        except AgentFailure:  # unreachable: the next trial on this agent tries again
            self._pending_task = uuid
            return
        running = isinstance(result, Mapping) and result.get("state") == "running"
        self._pending_task = uuid if running else None


class AgentClient(Agent):
    """JSON-RPC 2.0 over a websocket (``ws://`` or ``wss://``; ``ca`` = PEM file of the authority
    to trust for ``wss://``, default the system's)."""

    def __init__(
        self, url: str, token: str | None = None, connect_timeout: float = 5.0, ca: str | None = None
    ) -> None:
        parsed = parse_agent_url(url)
        if parsed.scheme not in ("ws", "wss"):
            raise ValidationError("agents", f"{url!r} is not a websocket URL", valid=["ws", "wss"])
        self.url = parsed.text
        self.token = token
        self.connect_timeout = connect_timeout
        self._ssl = client_ssl_context(ca) if parsed.tls else None
        self._ws: ClientConnection | None = None
        self._ids = itertools.count(1)

    def _client(self) -> ClientConnection:
        if self._ws is None:
            token = _token(self.token)
            headers = {"Authorization": f"Bearer {token}"} if token else None
            try:
                ws = connect(
                    self.url,
                    additional_headers=headers,
                    open_timeout=self.connect_timeout,
                    close_timeout=0.5,  # a dead or stopped peer must not hold the worker
                    max_size=64 << 20,
                    ssl=self._ssl,
                )
                self._ws = ws.__enter__()
            except InvalidStatus as exc:
                raise AgentFailure(
                    f"{self.url} refused the connection: HTTP {exc.response.status_code}", agent=self.url
                ) from None
            except (OSError, WebSocketException, TimeoutError) as exc:
                raise AgentFailure(f"cannot connect to {self.url}: {exc}", agent=self.url) from None
        return self._ws

    def close(self) -> None:
        if self._ws is not None:
            with contextlib.suppress(Exception):  # a dead peer may fail the close handshake
                self._ws.close()
        self._ws = None

    def call(self, method: str, params: dict[str, Any] | None = None, timeout: float = 10.0) -> Any:
        ws = self._client()
        rid = next(self._ids)
        msg: dict[str, Any] = {"jsonrpc": "2.0", "id": rid, "method": method}
        if params is not None:
            msg["params"] = params
        deadline = time.monotonic() + timeout
        try:
            ws.send(json.dumps(msg, allow_nan=False))
            while True:
                reply = json.loads(ws.recv(timeout=max(deadline - time.monotonic(), 0.001)))
                if isinstance(reply, dict) and reply.get("id") == rid:
                    break
        except (WebSocketException, OSError, TimeoutError, ValueError) as exc:
            self.close()
            what = f"no answer within {timeout:.1f} s" if isinstance(exc, TimeoutError) else str(exc)
            raise AgentFailure(f"{self.url}: {method}: {what}", agent=self.url) from None
        if "error" in reply:
            err = reply["error"] if isinstance(reply["error"], dict) else {}
            raise RemoteError(int(err.get("code", 0)), str(err.get("message")), err.get("data"))
        return reply.get("result")


class GrpcAgentClient(Agent):
    """The same agent over the daemon's gRPC port (``grpc://HOST:P+1``): every method through
    ``mios.v1.Agent/Call`` (method name + JSON params → JSON result or the JSON-RPC error object),
    so leases, retries and error classification are those of the websocket client. TLS when the
    URL is ``grpcs://`` or a ``ca`` file is given."""

    def __init__(
        self, url: str, token: str | None = None, connect_timeout: float = 5.0, ca: str | None = None
    ) -> None:
        parsed = parse_agent_url(url)
        if parsed.scheme not in ("grpc", "grpcs"):
            raise ValidationError("agents", f"{url!r} is not a gRPC URL", valid=["grpc", "grpcs"])
        self.url = parsed.text
        host = f"[{parsed.host}]" if ":" in parsed.host else parsed.host
        self.target = f"{host}:{parsed.port}"
        self.token = token
        self.connect_timeout = connect_timeout
        self._creds = grpc_channel_credentials(ca) if (parsed.tls or ca) else None
        self._channel: grpc.Channel | None = None
        self._stub: agent_pb2_grpc.AgentStub | None = None

    def _open(self) -> agent_pb2_grpc.AgentStub:
        if self._stub is None:
            opts = [("grpc.max_receive_message_length", 64 << 20), ("grpc.enable_retries", 0)]
            if self._creds is None:
                channel = grpc.insecure_channel(self.target, options=opts)
            else:
                channel = grpc.secure_channel(self.target, self._creds, options=opts)
            self._channel = channel
            try:
                grpc.channel_ready_future(channel).result(timeout=self.connect_timeout)
            except grpc.FutureTimeoutError:
                self.close()
                raise AgentFailure(
                    f"cannot connect to {self.url} within {self.connect_timeout:.1f} s", agent=self.url
                ) from None
            self._stub = agent_pb2_grpc.AgentStub(channel)
        return self._stub

    def close(self) -> None:
        if self._channel is not None:
            with contextlib.suppress(Exception):
                self._channel.close()
        self._channel = None
        self._stub = None

    def call(self, method: str, params: dict[str, Any] | None = None, timeout: float = 10.0) -> Any:
        stub = self._open()
        token = _token(self.token)
        metadata = (("authorization", f"Bearer {token}"),) if token else None
        request = agent_pb2.CallRequest(method=method, params_json=json.dumps(params or {}, allow_nan=False))
        try:
            reply = stub.Call(request, timeout=timeout, metadata=metadata)
        except grpc.RpcError as exc:
            self.close()
            code = exc.code() if isinstance(exc, grpc.Call) else None
            details = exc.details() if isinstance(exc, grpc.Call) else str(exc)
            if code == grpc.StatusCode.DEADLINE_EXCEEDED:
                what = f"no answer within {timeout:.1f} s"
            else:
                what = f"{code.name if code else 'error'}: {details}"
            raise AgentFailure(f"{self.url}: {method}: {what}", agent=self.url) from None
        if reply.error_json:
            err = json.loads(reply.error_json)
            err = err if isinstance(err, dict) else {}
            raise RemoteError(int(err.get("code", 0)), str(err.get("message")), err.get("data"))
        return json.loads(reply.result_json) if reply.result_json else None


def connect_agent(url: str, token: str | None = None, ca: str | None = None) -> Agent:
    """The client for one daemon URL (``ws``/``wss`` or ``grpc``/``grpcs``)."""
    scheme = parse_agent_url(check_agent_url(url)).scheme
    cls: type[AgentClient] | type[GrpcAgentClient] = (
        AgentClient if scheme in ("ws", "wss") else GrpcAgentClient
    )
    return cls(url, token=token, ca=ca)
