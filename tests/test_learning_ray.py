"""Simulated fleets on a real multi-node Ray cluster on this machine (``ray.cluster_utils.Cluster``:
a head with no CPUs on 127.0.0.2 and three worker nodes of 2 logical CPUs each on 127.0.0.3-5 —
loopback addresses, each node its own, so a daemon's URL says which node it is on. Not 127.0.0.1:
Ray replaces that address by the host's network address when a driver connects).

- ``mios-learn run --agents ray://HEAD?agents=4`` (the real command) finishes all its trials, with
  agents on more than one node, while a second experiment shares the cluster, and neither leaves a
  daemon behind;
- a worker node removed (killed, not drained) mid-experiment loses no trial and runs none twice:
  its daemons die with it, its actors are restarted by Ray on another node, the engine re-runs
  the interrupted trials elsewhere and takes the restarted agents back;
- ``tls=1`` fleets serve TLS only, each daemon with a certificate made on its node (the second
  experiment above runs over ``grpcs://``).
Each test is bounded in time; the cluster and every process it started are stopped at the end.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import ssl
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest

os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
ray = pytest.importorskip("ray")
cluster_utils = pytest.importorskip("ray.cluster_utils")

from services.learning.engine import EngineConfig  # noqa: E402
from services.learning.experiment import Experiment, RunOptions  # noqa: E402
from services.learning.problem import load_problem  # noqa: E402
from services.learning.store import open_store  # noqa: E402
from tests.tls_certs import make_certs  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
PROBLEM = ROOT / "config" / "problems" / "insertion.toml"
HEAD_IP = "127.0.0.2"


def _node(i: int) -> dict[str, Any]:
    return {"num_cpus": 2, "node_ip_address": f"127.0.0.{3 + i}", "object_store_memory": 80 << 20}


def _daemon_pids(fleet_id: str) -> list[int]:
    """Processes of this fleet's daemons still alive on this machine (their data dirs name it)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmd = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            state = (entry / "stat").read_text().split(") ")[-1][:1]
        except OSError:
            continue
        if f"mios-ray-{fleet_id}-" in cmd and state != "Z":
            pids.append(int(entry.name))
    return pids


def _node_of(agent: str) -> str:
    return agent.split("(ray node ")[1].split()[0]


@pytest.fixture(scope="module")
def cluster() -> Any:
    c = cluster_utils.Cluster(
        initialize_head=True,
        enable_token_auth=False,
        head_node_args={
            "num_cpus": 0, "node_ip_address": HEAD_IP, "object_store_memory": 80 << 20,
            "include_dashboard": False,
            # a killed node is declared dead after 5 missed health checks 1 s apart (~5-15 s; Ray's
            # default is 3 s apart, ~15-60 s); not fewer or shorter: a raylet starved of CPU on this
            # loaded machine would be declared dead while alive, taking its actors with it
            "_system_config": {"health_check_period_ms": 1000, "health_check_failure_threshold": 5,
                               "health_check_timeout_ms": 2000, "health_check_initial_delay_ms": 0},
        },
    )  # fmt: skip
    try:
        for i in range(3):
            c.add_node(**_node(i))
        c.wait_for_nodes(60)
        yield c
    finally:
        ray.shutdown()
        c.shutdown()
        with contextlib.suppress(OSError):  # this cluster is gone: a later ray.init() must not look for it
            if Path("/tmp/ray/ray_current_cluster").read_text().strip() == c.address:
                Path("/tmp/ray/ray_current_cluster").unlink()


@pytest.mark.slow
@pytest.mark.timeout(420)
def test_experiment_over_ray_agents_spreads_over_nodes(cluster: Any, tmp_path: Path) -> None:
    """Two experiments share the cluster at once: ``agents=4`` (the one judged in full) and a
    second one with ``agents=1``; each gets its own daemons and finishes."""

    def learn(url: str, trials: int, seed: int, db: Path) -> subprocess.Popen[str]:
        return subprocess.Popen(
            [sys.executable, "-m", "services.learning.cli", "run", str(PROBLEM), "--agents", url,
             "--trials", str(trials), "--population", "4", "--prior", "none", "--seed", str(seed),
             "--validation-seeds", "0",
             "--db", str(db)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip

    db, db2 = tmp_path / "learn.sqlite", tmp_path / "other.sqlite"
    main = learn(f"ray://{cluster.address}?agents=4", 8, 2, db)
    other = learn(f"ray://{cluster.address}?agents=1&tls=1&transport=grpc", 2, 3, db2)  # over TLS
    try:
        out, err = main.communicate(timeout=360)
        out2, err2 = other.communicate(timeout=120)
    finally:
        for proc in (main, other):
            if proc.poll() is None:
                proc.kill()
                proc.wait(10)
    assert main.returncode == 0, err[-3000:]
    assert other.returncode == 0, err2[-3000:]
    summary = json.loads(out.strip().splitlines()[-1])
    summary2 = json.loads(out2.strip().splitlines()[-1])
    assert summary2["trials"] == 2 and len(summary2["agents"]) == 1
    assert summary2["agents"][0].startswith("grpcs://127.0.0."), "the second fleet serves TLS only"
    assert not set(summary2["agents"]) & set(summary["agents"]), "each experiment has its own daemons"
    assert summary["trials"] == 8 and summary["state"] == "finished"
    assert len(summary["agents"]) == 4
    assert all("(ray node " in a and a.startswith("ws://127.0.0.") for a in summary["agents"])
    # each daemon bound its own node's address (the URL's host is the node's IP)
    assert all(a.split("//")[1].split(":")[0] == a.split(" at ")[1].rstrip(")") for a in summary["agents"])
    store = open_store(str(db))
    trials = [t for t in store.trials(summary["key"]) if t["status"] == "done"]
    store.close()
    assert sorted(t["id"] for t in trials) == list(range(8))
    assert len({_node_of(a) for a in summary["agents"]}) >= 2, "agents on more than one node"
    assert len({_node_of(t["agent"]) for t in trials}) >= 2, "trials ran on more than one node"
    fleet_ids = [next(iter(s["trials_per_agent"])).split("/")[-2] for s in (summary, summary2)]
    assert fleet_ids[0] != fleet_ids[1]
    assert sum(summary["trials_per_agent"].values()) == 8
    deadline = time.monotonic() + 30
    while any(_daemon_pids(f) for f in fleet_ids) and time.monotonic() < deadline:
        time.sleep(0.5)
    assert [_daemon_pids(f) for f in fleet_ids] == [[], []], "the daemons were stopped with their experiments"


HOLD_S = 240.0  # the longest the test waits for Ray to restart the dead node's actors elsewhere


def test_tls_option_of_ray_urls() -> None:
    from mios.errors import ValidationError
    from services.learning.ray_agents import parse_ray_url

    assert parse_ray_url("ray://auto?agents=2").tls is False
    assert parse_ray_url("ray://auto?agents=2&tls=1&transport=grpc").tls is True
    assert parse_ray_url("ray://auto?agents=2&tls=0").tls is False
    with pytest.raises(ValidationError, match="tls must be 0 or 1, got 'yes'") as info:
        parse_ray_url("ray://auto?agents=2&tls=yes")
    assert info.value.field == "agents" and info.value.data["valid"] == ["0", "1"]


@pytest.mark.slow
@pytest.mark.timeout(420)
def test_a_tls_fleet_serves_only_tls_with_certificates_made_on_its_nodes(
    cluster: Any, tmp_path: Path
) -> None:
    """``tls=1``: each daemon serves ``wss://`` and ``grpcs://`` with a certificate made on its node
    for the node's address; the fleet's clients trust exactly that daemon's authority. Plain
    connections, clients trusting another authority (one the test makes) and one daemon's
    authority for another daemon are refused, and the daemons keep serving."""
    from services.learning.agents import AgentClient, GrpcAgentClient
    from services.learning.ray_agents import RayFleet, parse_ray_url

    other = make_certs(tmp_path / "certs")  # an authority that signed nothing the fleet serves
    fleet = RayFleet(parse_ray_url(f"ray://{cluster.address}?agents=2&tls=1&transport=grpc"))
    try:
        infos = fleet.infos()
        token = fleet.token
        for client, info in zip(fleet.clients, infos, strict=True):
            assert info["ws"].startswith("wss://") and info["grpc"].startswith("grpcs://")
            host = info["grpc"].split("//")[1].rsplit(":", 1)[0]
            assert host == info["node_ip"] and host.startswith("127.0.0."), "bound to its node's address"
            assert len(client.call("get_state")["q"]) == 7  # grpcs://, trusting its daemon's authority
            # the certificate it serves names the node's address and is signed by that authority
            ca = tmp_path / f"{info['name']}.pem"
            ca.write_text(info["ca"])
            port = int(info["ws"].rsplit(":", 1)[1].rstrip("/"))
            ctx = ssl.create_default_context(cafile=str(ca))
            with (
                socket.create_connection((host, port), timeout=10) as raw,
                ctx.wrap_socket(raw, server_hostname=host) as tls_sock,
            ):
                assert ("IP Address", host) in tls_sock.getpeercert()["subjectAltName"]
            wss = AgentClient(info["ws"], token=token, ca=str(ca), connect_timeout=10)
            assert wss.probe()
            wss.close()
            # nothing plain on either port
            assert not AgentClient(
                info["ws"].replace("wss://", "ws://"), token=token, connect_timeout=5
            ).probe()
            plain = GrpcAgentClient(
                info["grpc"].replace("grpcs://", "grpc://"), token=token, connect_timeout=3
            )
            assert not plain.probe()
            # a client trusting another authority is refused
            assert not AgentClient(info["ws"], token=token, ca=str(other.ca), connect_timeout=5).probe()
            assert not GrpcAgentClient(info["grpc"], token=token, ca=str(other.ca), connect_timeout=3).probe()
        # each daemon has its own authority: the first one's does not vouch for the second daemon
        first = tmp_path / f"{infos[0]['name']}.pem"
        assert not AgentClient(infos[1]["ws"], token=token, ca=str(first), connect_timeout=5).probe()
        assert all(c.probe() for c in fleet.clients), "the daemons kept serving their TLS clients"
    finally:
        fleet.close()
    deadline = time.monotonic() + 30
    while _daemon_pids(fleet.fleet_id) and time.monotonic() < deadline:
        time.sleep(0.5)
    assert _daemon_pids(fleet.fleet_id) == [], "the daemons stopped with their fleet"
    assert not Path(fleet.ca_dir).exists(), "the pinned authorities went with the fleet"


N_TRIALS = 24


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_removing_a_worker_node_loses_no_trial_and_runs_none_twice(cluster: Any, tmp_path: Path) -> None:
    """A worker node is killed while its agents run trials. The experiment holds (its engine thread
    waits in ``on_trial``, so no new trial is asked) until Ray has restarted the dead node's actors
    on the nodes left and the engine has taken them back: without the hold the experiment could end
    — and stop its fleet, restarting actors included — before Ray's restart (node death detected,
    then a new daemon started in the restarted actor) is done, which is what made this check flaky."""
    ray.init(address=cluster.address, namespace="mios", log_to_driver=False)
    problem = load_problem(PROBLEM)
    store = open_store(str(tmp_path / "learn.sqlite"))
    removed: dict[str, Any] = {}
    done = threading.Event()  # the test is over: the helper thread must not touch Ray any more

    def remove(node: Any, moved: list[Any], slots: list[Any]) -> None:
        # kill the node while every agent on it is inside a trial: each one's failure is what
        # sends the engine to ask its actor where the daemon is now
        deadline = time.monotonic() + 60
        while any(s.busy is None for s in slots) and time.monotonic() < deadline and not done.is_set():
            time.sleep(0.02)
        removed["busy"] = [s.busy for s in slots]
        cluster.remove_node(node, allow_graceful=False)  # SIGKILL: the node dies, nothing drains
        removed["at"] = time.time()
        # Ray restarts the dead node's actors elsewhere (each starts a new daemon there); until the
        # old worker process notices that its raylet is gone it may still answer: ask again
        after = []
        deadline = time.monotonic() + HOLD_S
        for c in moved:
            info: dict[str, Any] = {"node_id": removed["node_id"]}
            while time.monotonic() < deadline and not done.is_set():
                with contextlib.suppress(ray.exceptions.RayError):  # the actor is being restarted
                    info = ray.get(c._actor.info.remote(), timeout=max(deadline - time.monotonic(), 1))
                if info["node_id"] != removed["node_id"]:
                    break
                time.sleep(0.5)
            after.append(info)
        removed["after"] = after
        removed["restarted_s"] = time.time() - removed["at"]

    def on_trial(doc: dict[str, Any], engine: Any) -> None:
        n = len(engine.finished)
        if n == 2 and not removed:
            clients = [s.client for s in engine.slots]
            by_node = {n.node_id: n for n in cluster.worker_nodes}
            victim = next(c.info["node_id"] for c in clients if c.info["node_id"] in by_node)
            slots = [s for s in engine.slots if s.client.info["node_id"] == victim]
            moved = [s.client for s in slots]
            removed.update(node_id=victim, pids=[c.info["pid"] for c in moved], urls=[c.url for c in moved])
            removed["thread"] = threading.Thread(target=remove, args=(by_node[victim], moved, slots))
            removed["thread"].start()
        elif n == 3 and "thread" in removed:
            # the hold: Ray restarts the actors, then each moved agent rejoins at its new address
            removed["thread"].join(HOLD_S + 70)
            slots = [s for s in engine.slots if s.url in removed["urls"]]
            deadline = time.monotonic() + 60  # probes back off to 8 s
            while time.monotonic() < deadline and not all(
                s.healthy and _node_of(s.client.location) != removed["node_id"][:12] for s in slots
            ):
                time.sleep(0.1)
            removed["held_until"] = time.time()

    cfg = EngineConfig(lease_margin_s=20.0, agent_wait_s=120)
    # random search: never waits for a generation, so every healthy agent always has a trial
    # enough trials after the hold that the rejoined agents surely get some: with the faster cycle
    # the three other agents could finish 9 remaining trials before a rejoined one reconnected
    opts = RunOptions(
        algorithm="random", trials=N_TRIALS, seed=4, prior="none", engine=cfg, validation_seeds=0
    )
    try:
        exp = Experiment(problem, [f"ray://{cluster.address}?agents=4"], store, opts, on_trial=on_trial)
        fleet = exp.pool._closers and exp.clients[0].fleet  # type: ignore[attr-defined]
        summary = exp.run()
    finally:
        done.set()
        if "thread" in removed:
            removed["thread"].join(30)
        if "node_id" in removed:  # put the cluster back for other tests
            cluster.add_node(**_node(3))
    timing = {k: removed.get(k) for k in ("busy", "restarted_s")}
    assert "at" in removed, "the node was removed"
    assert all(b is not None for b in removed["busy"]), f"the node died with its agents in trials: {timing}"
    assert exp.engine is not None
    trials = exp.engine.finished
    assert [t["id"] for t in trials] == list(range(N_TRIALS)), "every trial finished exactly once"
    assert summary["trials"] == N_TRIALS and summary["state"] == "finished"
    assert summary["retried"] >= len(removed["pids"]), "the dead node's trials were run again elsewhere"
    stored = store.trials(exp.key)
    assert [t["id"] for t in stored] == list(range(N_TRIALS)) and all(t["status"] == "done" for t in stored)
    assert store.get("state", exp.key)["told"] == N_TRIALS
    victim = removed["node_id"][:12]
    late = [t for t in trials if t["started_at"] > removed["at"]]
    assert late and all(_node_of(t["agent"]) != victim for t in late), "nothing ran on the dead node"
    # the daemons of the dead node died with it (no orphan still holding a trial or a port)
    for pid in removed["pids"]:
        assert (
            not Path(f"/proc/{pid}").exists()
            or Path(f"/proc/{pid}/stat").read_text().split(") ")[-1][0] == "Z"
        )
    # Ray restarted their actors on the nodes left, each with a new daemon, within the hold
    assert len(removed["after"]) == len(removed["pids"]) >= 1, timing
    for info in removed["after"]:
        assert info["node_id"] != removed["node_id"], f"actor not restarted elsewhere within {HOLD_S:.0f} s"
        assert info["reconstructed"] and info["alive"] and info["pid"] not in removed["pids"]
    # each moved agent rejoined at its new address and ran trials there
    for url in removed["urls"]:
        i = int(url.rsplit("agent", 1)[1])
        places = summary["agents"][i].split(" -> ")
        assert len(places) >= 2 and _node_of(places[0]) == victim and _node_of(places[-1]) != victim
        there = [t for t in trials if t["agent"] == places[-1] and t["started_at"] >= removed["held_until"]]
        assert there, f"{url} ran no trial after it rejoined at {places[-1]}"
    deadline = time.monotonic() + 30
    while _daemon_pids(fleet.fleet_id) and time.monotonic() < deadline:
        time.sleep(0.5)
    assert fleet.actors == [] and _daemon_pids(fleet.fleet_id) == [], "the fleet stopped with its experiment"
    ray.shutdown()
