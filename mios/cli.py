"""The ``mios`` command: ``serve``, ``call``, ``telemetry``, ``synthesize`` (see INTERFACES.md)."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import inspect
import json
import os
import sys
import time
from collections.abc import Sequence
from typing import Any, TextIO

from mios.config import LOG_LEVELS, MODES, load_config
from mios.errors import MiosError

DEFAULT_URL = "ws://127.0.0.1:12000"


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="mios", description="MIOS robot operating daemon")
    sub = ap.add_subparsers(dest="command", required=True)

    s = sub.add_parser("serve", help="run one daemon (one robot)")
    s.add_argument("--config", help="TOML config file (e.g. config/robot.toml)")
    s.add_argument("--name")
    s.add_argument("--host", help="bind address (default 127.0.0.1)")
    s.add_argument("--port-base", type=int, help="ws P, gRPC P+1, UDP P+2 (default 12000)")
    s.add_argument("--mode", choices=MODES)
    s.add_argument("--scene")
    store = s.add_mutually_exclusive_group()
    store.add_argument("--db", help="MongoDB URI")
    store.add_argument("--data-dir", help="directory of the embedded store")
    s.add_argument("--token", help="shared token required on every connection (or env MIOS_TOKEN)")
    s.add_argument(
        "--observer-token",
        help="a second, read-only token: get_state, list_*, get_*, wait_for_task and telemetry only "
        "(or env MIOS_OBSERVER_TOKEN; needs --token)",
    )
    s.add_argument(
        "--telemetry-allow",
        action="append",
        metavar="CIDR",
        help="a network UDP telemetry may be sent to besides the subscribing connection's own "
        "address (repeatable; replaces the config's telemetry_allow)",
    )
    s.add_argument("--tls-cert", help="PEM certificate (chain): serve wss:// and gRPC over TLS")
    s.add_argument("--tls-key", help="PEM private key of --tls-cert")
    s.add_argument("--max-message-bytes", type=int)
    s.add_argument("--log-level", choices=LOG_LEVELS)
    s.add_argument("--record", metavar="DIR", help="record every task to DIR/<task_uuid>.mcap")
    s.add_argument("--foxglove", metavar="PORT", type=int, help="live Foxglove WebSocket server on PORT")
    s.add_argument(
        "--process",
        action="append",
        default=[],
        metavar="FILE",
        help="a process definition to synthesize and serve as a skill (repeatable; adds to the "
        "config's [skills] processes)",
    )
    s.add_argument(
        "--insecure",
        action="store_true",
        help="allow a non-loopback --host without a token (otherwise the daemon refuses: exit 2)",
    )
    s.add_argument(
        "--in-process",
        action="store_true",
        help="run the robot (loop, tasks, memory) in the interface's process instead of its own",
    )

    c = sub.add_parser("call", help="one JSON-RPC call; prints the result as JSON")
    c.add_argument("method")
    c.add_argument("params", nargs="?", help="JSON object of parameters")
    c.add_argument("--url", default=DEFAULT_URL)
    c.add_argument("--token", help="default: env MIOS_TOKEN")
    c.add_argument("--ca", help="PEM file of the certificate authority to trust for wss://")
    c.add_argument("--timeout", type=float, default=600.0, help="s to wait for the answer")

    y = sub.add_parser(
        "synthesize", help="turn a process definition into a skill (thesis eq. 2.18); JSON on the last line"
    )
    y.add_argument("process", help="process definition (TOML), e.g. config/processes/ethernet_plug.toml")

    t = sub.add_parser("telemetry", help="subscribe to UDP telemetry and print or record frames")
    t.add_argument("--url", default=DEFAULT_URL)
    t.add_argument("--rate", type=float, default=10.0, help="Hz, up to 1000")
    t.add_argument("--fields", help="comma-separated subset of get_state's fields")
    t.add_argument("--duration", type=float, help="s (default: until Ctrl-C)")
    t.add_argument("--out", help="write JSON lines to this file instead of stdout")
    t.add_argument("--encoding", choices=("json", "protobuf"), default="json")
    t.add_argument("--token", help="default: env MIOS_TOKEN")
    t.add_argument("--ca", help="PEM file of the certificate authority to trust for wss://")
    r = sub.add_parser("replay", help="play a recording (MCAP) on a Foxglove WebSocket server")
    r.add_argument("file", help="a recording, e.g. DIR/<task_uuid>.mcap")
    r.add_argument("--host", default="127.0.0.1")
    r.add_argument("--port", type=int, default=8765, help="Foxglove WebSocket port (0 = any free port)")
    r.add_argument("--speed", type=float, default=1.0, help="× robot time")
    r.add_argument("--loop", action="store_true", help="play again and again until Ctrl-C")
    r.add_argument("--wait", type=float, default=0.0, help="s to wait for a client before playing")
    r.add_argument(
        "--dashboard",
        metavar="PORT",
        type=int,
        help="play into the web dashboard at http://HOST:PORT/ instead (ws PORT, gRPC PORT+1, UDP PORT+2)",
    )

    v = sub.add_parser(
        "render",
        help="render a recorded or finished task to a video (MuJoCo offscreen)",
        description="Render a recording, or a task by uuid: its recording when there is one, else the "
        "task re-simulated from the start record the daemon keeps in its memory for every task.",
    )
    src = v.add_mutually_exclusive_group(required=True)
    src.add_argument("file", nargs="?", help="a recording, e.g. DIR/<task_uuid>.mcap")
    src.add_argument("--task", help="task uuid: its recording in --dir, else re-simulated from memory")
    v.add_argument("--dir", help="recording directory for --task (default: <data dir>/recordings)")
    v.add_argument("--name", default="mios", help="the daemon's name (its memory and default dirs)")
    mem = v.add_mutually_exclusive_group()
    mem.add_argument("--data-dir", help="the daemon's data dir (mios serve --data-dir; default for --name)")
    mem.add_argument("--db", help="the daemon's MongoDB URI (mios serve --db)")
    mem.add_argument("--url", help="a running daemon (ws://HOST:PORT): ask it where its memory is")
    v.add_argument("--token", help="for --url; default: env MIOS_TOKEN")
    v.add_argument("--ca", help="for a wss:// --url: PEM file of the certificate authority")
    v.add_argument(
        "--resimulate", action="store_true", help="re-simulate from memory even when a recording exists"
    )
    v.add_argument("--out", required=True, help="FILE.mp4 or FILE.gif")
    v.add_argument("--fps", type=int, default=30)
    v.add_argument("--width", type=int, default=640)
    v.add_argument("--height", type=int, default=480)
    v.add_argument("--speed", type=float, default=1.0, help="× robot time")
    return ap


def _replay(args: argparse.Namespace) -> int:
    if args.dashboard is not None:
        return asyncio.run(_replay_dashboard(args))
    from mios.viz.replay import Replay

    rp = Replay(args.file, args.host, args.port)
    print(f"replay {rp.url} {len(rp.messages)} messages", flush=True)
    try:
        if args.wait > 0:
            time.sleep(args.wait)
        rp.play(args.speed, loop=args.loop)
    finally:
        rp.close()
    return 0


async def _replay_dashboard(args: argparse.Namespace) -> int:
    from mios.config import DaemonConfig
    from mios.interface.server import start_interface
    from mios.viz.replay_service import ReplayService

    service = ReplayService(args.file, speed=args.speed)
    handle = await start_interface(
        service, DaemonConfig(name="replay", host=args.host, port_base=args.dashboard)
    )
    print(f"replay http://{handle.host}:{handle.ws_port}/ {handle.ws_url}", flush=True)
    try:
        await asyncio.Event().wait()
    finally:
        await handle.close()
    return 0


def _render(args: argparse.Namespace) -> int:
    from mios.viz.render import render

    size = {"fps": args.fps, "width": args.width, "height": args.height, "speed": args.speed}
    path = args.file
    if path is None:
        from mios.config import DaemonConfig
        from mios.viz.daemon_parts import default_record_dir
        from mios.viz.task_source import locate_memory, render_from_memory

        data_dir, db = args.data_dir, args.db
        if args.url is not None:  # a running daemon says where its memory is (and knows the task)
            from mios.interface.client import RpcClient

            with RpcClient(args.url, args.token, timeout=30.0, ca=args.ca) as client:
                data_dir, db, _ = locate_memory(args.url, args.task, client)
        base = args.dir or str(default_record_dir(DaemonConfig(name=args.name, data_dir=data_dir)))
        path = os.path.join(base, f"{args.task}.mcap")
        if args.resimulate or not os.path.isfile(path):
            result = render_from_memory(args.task, args.out, name=args.name, data_dir=data_dir, db=db, **size)
            print(json.dumps(result))
            return 0
    print(json.dumps(render(path, args.out, **size) | {"source": "recording"}))
    return 0


def _serve(args: argparse.Namespace) -> int:
    config = load_config(
        args.config,
        name=args.name,
        host=args.host,
        port_base=args.port_base,
        mode=args.mode,
        scene=args.scene,
        db=args.db,
        data_dir=args.data_dir,
        token=args.token,
        observer_token=args.observer_token,
        telemetry_allow=tuple(args.telemetry_allow) if args.telemetry_allow else None,
        tls_cert=args.tls_cert,
        tls_key=args.tls_key,
        max_message_bytes=args.max_message_bytes,
        log_level=args.log_level,
        loop_process=False if args.in_process else None,
        insecure=True if args.insecure else None,
        record_dir=args.record,
        foxglove_port=args.foxglove,
    )
    if config.tls_cert is not None and config.tls_key is not None:
        from mios.interface.tls import server_ssl_context

        server_ssl_context(config.tls_cert, config.tls_key)  # a bad file fails here, before the robot starts
    if args.process:
        import dataclasses
        from types import MappingProxyType

        sections = dict(config.sections)
        skills = dict(sections.get("skills") or {})
        skills["processes"] = [*skills.get("processes", []), *args.process]
        sections["skills"] = skills
        config = dataclasses.replace(config, sections=MappingProxyType(sections))
    try:
        from mios.daemon import serve  # the daemon core; imported only when serving
    except ImportError as exc:
        print(f"error: the daemon core is not available ({exc})", file=sys.stderr)
        return 1

    result: Any = serve(config)
    if inspect.isawaitable(result):
        result = asyncio.run(_await(result))
    return int(result) if isinstance(result, int) else 0


async def _await(aw: Any) -> Any:
    return await aw


def _call(args: argparse.Namespace) -> int:
    from mios.interface.client import RpcClient

    params = None
    if args.params:
        try:
            params = json.loads(args.params)
        except json.JSONDecodeError as exc:
            print(f"error: params is not valid JSON: {exc}", file=sys.stderr)
            return 2
        if not isinstance(params, dict):
            print("error: params must be a JSON object (by-name parameters)", file=sys.stderr)
            return 2
    with RpcClient(args.url, args.token, timeout=args.timeout, ca=args.ca) as client:
        result = client.call(args.method, params)
    print(json.dumps(result, indent=2))
    return 0


def _telemetry(args: argparse.Namespace) -> int:
    from mios.telemetry.client import TelemetryClient

    fields = [f.strip() for f in args.fields.split(",") if f.strip()] if args.fields else None
    out: TextIO = open(args.out, "w") if args.out else sys.stdout  # noqa: SIM115 (closed below)
    client = TelemetryClient(
        args.url, rate=args.rate, fields=fields, encoding=args.encoding, token=args.token, ca=args.ca
    )
    try:
        loss = client.run(args.duration, lambda f: print(json.dumps(f), file=out))
    except KeyboardInterrupt:
        loss = client.loss
    finally:
        if args.out:
            out.close()
    print(
        f"received {loss.received} frames, lost {loss.lost} ({100 * loss.loss_fraction:.3f} %), "
        f"out of order {loss.out_of_order}",
        file=sys.stderr,
    )
    return 0


def _synthesize(args: argparse.Namespace) -> int:
    from mios.taxonomy.report import synthesis_report

    lines, doc = synthesis_report(args.process)
    for line in lines:
        print(line)
    print(json.dumps(doc))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    handlers = {
        "serve": _serve,
        "call": _call,
        "telemetry": _telemetry,
        "synthesize": _synthesize,
        "replay": _replay,
        "render": _render,
    }
    try:
        return handlers[args.command](args)
    except BrokenPipeError:  # `mios telemetry | head`: the reader left; stop quietly
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except MiosError as err:
        print(f"error: {err.message}", file=sys.stderr)
        remote = err.data.get("remote")
        if isinstance(remote, dict) and remote.get("valid") is not None:
            print(f"valid: {json.dumps(remote['valid'])}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
