"""Where a learning trial's wall time goes in the thesis experiments, and what a full run costs.

For the problems the experiments learn (the key, the puzzle, the cylinder of Fig. 4.4 and Tables
4.3/4.4; Fig. 4.12's smallest and largest cylinders; Table 4.7's task-board problems with their
set-up skills), ``--trials`` trials each on a real fast-mode daemon through the engine's own
``AgentClient.run_trial``: the skill's defaults for the first two, then points drawn uniformly
from the problem's learned domain (what a search tries early on, failures included). Per trial:

- ``reset``: the ``reset_scene`` call (the scene rebuilt, then settled until at rest);
- ``run``: the trial's task, set-up skills included (one task), from ``start_task`` to its result;
- ``robot``: the robot time of that task (set-up skills + the skill under test) and how many
  trials ran to ``t_max`` (a failure costs the whole t_max of robot time);
- ``us/robot-ms``: wall microseconds per millisecond of robot time (one control period) inside
  the task; its ratio to the contact-free ``move`` on the task board measured in the same run is
  the price of the scene's contacts.

Then the same ``--trials`` key trials on two daemons at once (two threads, as the engine runs a
generation on two agents) against one: the throughput ratio, which says what a second agent buys
on this machine at its present load. The learning service's own overhead per trial (optimiser,
store, knowledge base) is the cell wall time minus the trials' wall time in the experiments'
checkpoints (``timing`` in every learning cell), printed by ``--checkpoints``.

The machine is shared: every absolute figure comes with the load average; ratios are measured in
the same run. Writes ``<out>/trial_time.json``.

    PYTHONPATH=. .venv/bin/python scripts/experiments/trial_time.py [--trials 8] [--out results]
        [--problems key,cyl10,...] [--checkpoints results]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import fig_4_12
import table_4_7
from harness import insertion_problem, task_problem

from services.learning.agents import AgentClient, TrialRequest
from services.learning.engine import trial_seed
from services.learning.fleet import Fleet
from services.learning.problem import LearningProblem, cost_from_result
from services.learning.space import ParameterSpace

# problem name -> (scene, builder); t_max as the experiments use it
T_MAX = 15.0


def _t47(name: str) -> tuple[str, LearningProblem]:
    skill, objects, _fixed, setup = table_4_7.PROBLEMS[name]
    p = insertion_problem(f"tt_{name}", {}, 5.0, 1, objects=objects, domain={}, setup=setup, skill=skill)
    return "task_board", p


PROBLEMS: dict[str, Any] = {
    "board-move": lambda: _t47("move"),
    "key": lambda: ("key", task_problem("tt_key", "key", T_MAX, 1)[0]),
    "puzzle": lambda: ("puzzle", task_problem("tt_puzzle", "puzzle", T_MAX, 1)[0]),
    "cylinder": lambda: ("cylinder", task_problem("tt_cyl", "cylinder", T_MAX, 1)[0]),
    "cyl10": lambda: ("cylinder", fig_4_12.problem_for("cyl10", "cylinder", T_MAX, 1)),
    "cyl60": lambda: ("cylinder", fig_4_12.problem_for("cyl60", "cylinder", T_MAX, 1)),
    "board-grab": lambda: _t47("grab"),
    "board-place": lambda: _t47("place"),
}
BASELINE = "board-move"


def _load() -> float:
    return round(os.getloadavg()[0], 2)


def _space(client: AgentClient, problem: LearningProblem) -> tuple[ParameterSpace, dict[str, Any]]:
    desc = client.skill(problem.skill)
    params = desc.get("parameters", {})
    domain = {k: [list(v) if isinstance(v, tuple) else v for v in b] for k, b in problem.domain.items()}
    space = ParameterSpace.from_skill(params, domain or None, skill=problem.skill, learn=problem.learn)
    fixed: dict[str, Any] = {}
    t = params.get("t_max_s")
    if isinstance(t, dict) and "t_max_s" not in space.names:
        fixed["t_max_s"] = min(float(t.get("max", np.inf)), problem.t_max)
    return space, fixed


def _requests(
    problem: LearningProblem, space: ParameterSpace, fixed: dict[str, Any], n: int
) -> list[TrialRequest]:
    rng = np.random.default_rng(20261215)
    out = []
    for i in range(n):
        x = space.default_x() if i < 2 else rng.uniform(0.0, 1.0, space.dim)
        out.append(
            TrialRequest(
                trial=i,
                attempt=0,
                seed=trial_seed(7, i),
                skill=problem.skill,
                objects=problem.objects,
                parameters={**fixed, **space.to_params(x)},
                scene=problem.scene,
                lease_s=problem.t_max + 120.0,
                setup=problem.setup,
            )
        )
    return out


def _robot_s(result: dict[str, Any]) -> float:
    """Robot time of the whole task: the set-up skills' and the skill under test's."""
    setup = (result.get("setup") or {}).get("skills") or []
    own = float(result.get("duration") or 0.0)
    return own + sum(float(s.get("duration") or 0.0) for s in setup)


def measure(name: str, n: int) -> dict[str, Any]:
    scene, problem = PROBLEMS[name]()
    with Fleet(1, Path(tempfile.mkdtemp(prefix="trial-time-")), scene=scene, timeout=900.0) as fleet:
        client = AgentClient(fleet.urls[0])
        try:
            space, fixed = _space(client, problem)
            reqs = _requests(problem, space, fixed, n)
            load0 = _load()
            rows = []
            for req in reqs:
                out = client.run_trial(req)
                res = dict(out.result)
                cost, ok = cost_from_result(res, problem)
                own = res.get("duration")
                t_max_out = not ok and own is not None and float(own) >= problem.t_max - 0.01
                rows.append(
                    {
                        "reset_s": out.reset_s,
                        "run_s": out.run_s,
                        "total_s": out.total_s,
                        "robot_s": _robot_s(res),
                        "success": ok,
                        "t_max_out": bool(t_max_out),
                        "cost": cost,
                    }
                )
            load1 = _load()
        finally:
            client.close()
    run = sum(r["run_s"] for r in rows)
    robot = sum(r["robot_s"] for r in rows)
    failed = [r for r in rows if not r["success"]]
    return {
        "scene": scene,
        "t_max_s": problem.t_max,
        "set_up_skills": len(problem.setup),
        "trials": n,
        "successes": n - len(failed),
        "t_max_failures": sum(r["t_max_out"] for r in rows),
        "reset_s_mean": float(np.mean([r["reset_s"] for r in rows])),
        "run_s_mean": float(np.mean([r["run_s"] for r in rows])),
        "total_s_mean": float(np.mean([r["total_s"] for r in rows])),
        "robot_s_mean": robot / n,
        "us_per_robot_ms": 1000.0 * run / max(robot, 1e-9),
        "failed_share_of_wall": sum(r["total_s"] for r in failed)
        / max(sum(r["total_s"] for r in rows), 1e-9),
        "load_1m": [load0, load1],
        "rows": rows,
    }


def parallel(name: str, n: int) -> dict[str, Any]:
    """The same trials on one daemon, then split over two run at once: wall time each way."""
    scene, problem = PROBLEMS[name]()
    with Fleet(2, Path(tempfile.mkdtemp(prefix="trial-time-par-")), scene=scene, timeout=900.0) as fleet:
        clients = [AgentClient(u) for u in fleet.urls]
        try:
            space, fixed = _space(clients[0], problem)
            reqs = _requests(problem, space, fixed, n)
            clients[1].run_trial(reqs[0])  # both daemons warm
            load0 = _load()
            t0 = time.monotonic()
            one = [dict(clients[0].run_trial(r).result) for r in reqs]
            t_one = time.monotonic() - t0
            two: dict[int, dict[str, Any]] = {}

            def worker(c: AgentClient, part: list[TrialRequest]) -> None:
                for r in part:
                    two[r.trial] = dict(c.run_trial(r).result)

            t0 = time.monotonic()
            threads = [threading.Thread(target=worker, args=(c, reqs[i::2])) for i, c in enumerate(clients)]
            for th in threads:
                th.start()
            for th in threads:
                th.join()
            t_two = time.monotonic() - t0
            load1 = _load()
        finally:
            for c in clients:
                c.close()
    same = all(one[i].get("cost") == two[i].get("cost") for i in range(n))
    return {
        "problem": name,
        "trials": n,
        "one_agent_s": t_one,
        "two_agents_s": t_two,
        "throughput_ratio": t_one / t_two,
        "same_results": same,
        "load_1m": [load0, load1],
    }


def checkpoints(folder: Path) -> dict[str, Any]:
    """Per experiment (cells with ``timing``): trials, wall of the cells, of the trials in them,
    and the rest (the learning service's own work per trial)."""
    out: dict[str, Any] = {}
    for path in sorted(folder.glob("*.cells.jsonl")):
        n = cell_wall = trial_wall = reset = 0.0
        for line in path.read_text().splitlines():
            rec = json.loads(line) if line.strip() else {}
            t = (rec.get("data") or {}).get("timing") if "cell" in rec else None
            if not t:
                continue
            n += len(t["total_s"])
            cell_wall += float(rec["wall_s"])
            trial_wall += sum(x for x in t["total_s"] if x)
            reset += sum(x for x in t["reset_s"] if x)
        if n:
            out[path.name.split(".")[0]] = {
                "trials": int(n),
                "cell_wall_s_per_trial": cell_wall / n,
                "trial_wall_s_per_trial": trial_wall / n,
                "reset_s_per_trial": reset / n,
                "service_overhead_s_per_trial": (cell_wall - trial_wall) / n,
            }
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=8, help="trials per problem (the first two: defaults)")
    ap.add_argument(
        "--problems", default=",".join(PROBLEMS), help=f"comma-separated, of: {', '.join(PROBLEMS)}"
    )
    ap.add_argument("--parallel", default="key", help="problem for the one-vs-two-agents run ('' to skip)")
    ap.add_argument(
        "--checkpoints", help="a results folder: the service's overhead per trial from its checkpoints"
    )
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[2] / "results"))
    args = ap.parse_args()
    names = [p for p in args.problems.split(",") if p]
    unknown = [p for p in names if p not in PROBLEMS]
    if unknown:
        raise SystemExit(f"unknown problem(s) {unknown}; valid: {', '.join(PROBLEMS)}")
    if args.trials < 1:
        raise SystemExit("--trials must be >= 1")
    doc: dict[str, Any] = {"started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "problems": {}}
    print(f"{'problem':38s} {'ok':>5s} {'t_max':>5s} {'reset s':>8s} {'run s':>7s} {'robot s':>8s} "
          f"{'us/robot-ms':>11s} {'x move':>6s} {'fail %wall':>10s}  load")  # fmt: skip
    base = None
    for name in names:
        m = measure(name, args.trials)
        doc["problems"][name] = m
        if name == BASELINE:
            base = m["us_per_robot_ms"]
        ratio = f"{m['us_per_robot_ms'] / base:6.2f}" if base else "     -"
        print(
            f"{name:38s} {m['successes']:2d}/{m['trials']:<2d} {m['t_max_failures']:5d} "
            f"{m['reset_s_mean']:8.3f} "
            f"{m['run_s_mean']:7.3f} {m['robot_s_mean']:8.2f} {m['us_per_robot_ms']:11.1f} {ratio} "
            f"{100 * m['failed_share_of_wall']:9.0f}%  {m['load_1m']}",
            flush=True,
        )
    if args.parallel:
        p = parallel(args.parallel, args.trials)
        doc["parallel"] = p
        print(
            f"{args.parallel}: {p['trials']} trials on one daemon {p['one_agent_s']:.1f} s, on two at once "
            f"{p['two_agents_s']:.1f} s: throughput x{p['throughput_ratio']:.2f} "
            f"(same results: {p['same_results']}; load {p['load_1m']})"
        )
    if args.checkpoints:
        doc["checkpoints"] = checkpoints(Path(args.checkpoints))
        for name, c in doc["checkpoints"].items():
            print(
                f"{name}: {c['trials']} trials, cell wall {c['cell_wall_s_per_trial']:.3f} s a trial, "
                "of which "
                f"the trial {c['trial_wall_s_per_trial']:.3f} s (reset {c['reset_s_per_trial']:.3f}), "
                f"the service {c['service_overhead_s_per_trial'] * 1000:.1f} ms"
            )
    doc["machine"] = f"{os.cpu_count()} cores, shared with other sessions"
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "trial_time.json").write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {out / 'trial_time.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
