"""Learning service end to end against real simulated daemons (fast mode, loopback).

In one run:
1. optimiser overhead per trial (ask + tell, CMA-ES and the others; scripts/bench_optimizers.py);
2. trials/s of the engine with 1 and 2 agents (``--rate-trials`` random-search trials each);
3. the insertion problem (config/problems/insertion.toml, peg radius 5 mm = 10 mm peg), CMA-ES,
   ``--trials`` trials x ``--seeds`` seeds: median trials to first success, final-generation
   success rate, wall time, and the verification of each seed's best parameters on
   ``--verify`` fresh scene seeds against the skill's defaults (success rate, mean time);
4. level-1 transfer 10 mm -> 12 mm peg: per seed, ``--prior auto`` on peg_radius 0.006 from the
   10 mm experiment vs a cold start; learning effort LE (eq. 2.35) and the learning effort ratio
   LER (eq. 2.36, which removes the bias b of the minimum reachable cost), median over seeds.

Goals (issue 6): CMA-ES overhead <= 1 ms/trial; 130 trials <= 60 s with 2 agents; learned
parameters >= 90 % success on fresh seeds and faster than the defaults; transfer cuts LE >= 30 %.

    .venv/bin/python scripts/bench_learning.py [--trials 130] [--seeds 5] [--verify 20] [--agents 2]

Prints a table and, last, one JSON line with every figure.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import threading
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

from bench_optimizers import bench as bench_optimizer  # noqa: E402

from services.learning.agents import AgentClient, TrialRequest  # noqa: E402
from services.learning.engine import trial_seed  # noqa: E402
from services.learning.experiment import Experiment, RunOptions  # noqa: E402
from services.learning.fleet import Fleet  # noqa: E402
from services.learning.metrics import learning_effort, learning_effort_ratio  # noqa: E402
from services.learning.problem import LearningProblem, cost_from_result, load_problem, parse_problem  # noqa: E402
from services.learning.store import open_store  # noqa: E402

PROBLEM = ROOT / "config" / "problems" / "insertion.toml"


def problem_with(radius: float, name: str) -> LearningProblem:
    base = load_problem(PROBLEM).to_dict()
    doc = {k: v for k, v in base.items() if k not in ("source", "failure")}
    doc["failure"] = base["failure"]
    doc["name"] = name
    doc["scene"] = {**base["scene"], "peg_radius": radius}
    doc = {k: v for k, v in doc.items() if v is not None}
    return parse_problem({"problem": doc}, source=f"{PROBLEM} (peg_radius {radius})")


def run(
    problem: LearningProblem, urls: list[str], db: str, seed: int, prior: str, **kw: Any
) -> dict[str, Any]:
    store = open_store(db)
    try:
        exp = Experiment(problem, urls, store, RunOptions(seed=seed, prior=prior, fresh=True, **kw))
        summary = exp.run()
        summary["_trials"] = exp.engine.finished if exp.engine else []
        return summary
    finally:
        store.close()


def verify(problem: LearningProblem, urls: list[str], params: dict[str, Any], n: int) -> dict[str, Any]:
    """Run ``params`` on ``n`` fresh scene seeds spread over the agents: success rate, mean time."""
    fixed = {"t_max_s": problem.t_max, **params}
    results: list[tuple[bool, float]] = []
    lock = threading.Lock()
    todo = list(range(n))

    def worker(url: str) -> None:
        client = AgentClient(url)
        while True:
            with lock:
                if not todo:
                    break
                i = todo.pop()
            req = TrialRequest(i, 0, trial_seed(10_000, i, stream=7), problem.skill, problem.objects, fixed,
                               problem.scene, problem.t_max + 30.0)  # fmt: skip
            out = client.run_trial(req)
            cost, ok = cost_from_result(out.result, problem)
            with lock:
                results.append((ok, float(out.result.get("duration") or cost)))
        client.close()

    threads = [threading.Thread(target=worker, args=(u,)) for u in urls]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    ok_times = [d for ok, d in results if ok]
    return {
        "success_rate": sum(ok for ok, _ in results) / max(len(results), 1),
        "mean_time_s": float(np.mean(ok_times)) if ok_times else None,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=130)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--verify", type=int, default=20, help="fresh scene seeds per verification")
    ap.add_argument("--agents", type=int, default=2)
    ap.add_argument("--rate-trials", type=int, default=20)
    ap.add_argument("--population", type=int, default=13, help="CMA-ES population (130 = 10 x 13, thesis)")
    args = ap.parse_args()
    fig: dict[str, Any] = {}

    t, _ = bench_optimizer("cmaes", 8, 130, 0, args.agents)
    fig["cmaes_overhead_ms"] = 1e3 * float(np.mean(t))
    for name in ("psp", "pso", "lhs", "random"):
        t, _ = bench_optimizer(name, 8, 130, 0, args.agents)
        fig[f"{name}_overhead_ms"] = 1e3 * float(np.mean(t))

    tmp = Path(tempfile.mkdtemp(prefix="bench-learning-"))
    with Fleet(args.agents, tmp / "fleet") as fleet:
        urls = fleet.urls
        p10 = problem_with(0.005, "peg10")
        p12 = problem_with(0.006, "peg12")
        for k in sorted({1, args.agents}):
            s = run(p10, urls[:k], str(tmp / f"rate{k}.sqlite"), 0, "none", algorithm="random",
                    trials=args.rate_trials)  # fmt: skip
            fig[f"trials_per_s_{k}_agents"] = s["trials_per_s"]
        first, final, walls, verif, le_cold, le_prior, ler = [], [], [], [], [], [], []
        defaults = verify(p10, urls, {}, args.verify)
        for seed in range(args.seeds):
            db = str(tmp / f"kb{seed}.sqlite")
            s = run(p10, urls, db, seed, "none", trials=args.trials, population=args.population)
            tr = s.pop("_trials")
            gen = s["generation"]
            first.append(s["first_success"] or float("inf"))
            final.append(float(np.mean([t["success"] for t in tr[-gen:]])))
            walls.append(s["wall_s"])
            verif.append(verify(p10, urls, s["best_parameters"], args.verify) if s["successes"] else None)
            warm = run(p12, urls, db, seed, "auto", trials=args.trials, population=args.population)
            cold = run(p12, urls, str(tmp / f"cold{seed}.sqlite"), seed, "none", trials=args.trials,
                       population=args.population)  # fmt: skip
            c_warm = [t["cost"] for t in warm.pop("_trials")]
            c_cold = [t["cost"] for t in cold.pop("_trials")]
            le_prior.append(learning_effort(c_warm))
            le_cold.append(learning_effort(c_cold))
            ler.append(learning_effort_ratio(c_cold, c_warm))  # eq. 2.36: the bias b removed
            print(f"seed {seed}: first success {s['first_success']}, final gen {final[-1]:.0%}, "
                  f"{s['wall_s']:.1f} s, best {s['best_cost']}, verify {verif[-1]}, "
                  f"LE 12mm prior {le_prior[-1]:.1f} cold {le_cold[-1]:.1f}, LER {ler[-1]:.3f} "
                  f"(prior from {warm['prior']})",
                  flush=True)  # fmt: skip
    ok_verif = [v for v in verif if v is not None]
    fig.update(
        insertion_trials=args.trials,
        seeds=args.seeds,
        median_trials_to_first_success=float(np.median(first)),
        median_final_generation_success=float(np.median(final)),
        median_wall_s=float(np.median(walls)),
        verify_learned_success=float(np.median([v["success_rate"] for v in ok_verif])) if ok_verif else None,
        verify_learned_time_s=float(np.median([v["mean_time_s"] for v in ok_verif if v["mean_time_s"]]))
        if ok_verif
        else None,
        verify_default_success=defaults["success_rate"],
        verify_default_time_s=defaults["mean_time_s"],
        le_cold_median=float(np.median(le_cold)),
        le_prior_median=float(np.median(le_prior)),
        le_reduction=1.0 - float(np.median(le_prior)) / float(np.median(le_cold)),
        le_ratio_median=float(np.median(np.array(le_prior) / np.array(le_cold))),
        ler_median=float(np.median(ler)),
        ler_effort_cut=1.0 - float(np.median(ler)),
    )
    print("\nfigure                               value        goal")
    goals = {
        "cmaes_overhead_ms": "<= 1 ms",
        "trials_per_s_2_agents": ">= 2.17/s (130 in 60 s)",
        "median_wall_s": "<= 60 s (130 trials)",
        "verify_learned_success": ">= 0.9",
        "verify_learned_time_s": "< default",
        "le_reduction": "(raw LE, incl. the floor b)",
        "ler_effort_cut": ">= 0.3 (1 - LER, eq. 2.36)",
    }
    for k, v in fig.items():
        val = f"{v:.4g}" if isinstance(v, float) else str(v)
        print(f"{k:<36} {val:<12} {goals.get(k, '')}")
    print(json.dumps(fig))


if __name__ == "__main__":
    main()
