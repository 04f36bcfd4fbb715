"""Optimiser overhead per trial: ask + tell time of each learning service, no robot in the loop.

Runs every optimiser for ``--trials`` trials (default 130, the thesis's experiment size) at
``--dim`` (default 6) on a seeded synthetic objective with an unknown constraint, asking
``--agents`` points at a time as an engine with that many agents would, and prints the mean and
max ask+tell time per trial next to random search as the baseline. Goal: <= 1 ms per trial for
CMA-ES. The objective's own time is not counted.

    .venv/bin/python scripts/bench_optimizers.py [--dim 6] [--trials 130] [--seeds 3] [--agents 1]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from services.learning.optimizers import OPTIMIZER_NAMES, make_optimizer


def objective(x: np.ndarray, centre: np.ndarray) -> tuple[float, bool]:
    cost = float(np.sum((x - centre) ** 2))
    ok = bool(np.linalg.norm(x - 0.5) < 0.5)
    return (cost, True) if ok else (1.0 + cost, False)


def bench(name: str, dim: int, trials: int, seed: int, agents: int) -> tuple[list[float], float]:
    centre = np.random.default_rng(1000 + seed).uniform(0.25, 0.75, dim)
    opt = make_optimizer(name, dim, seed)
    per_trial: list[float] = []
    while opt.n_told < trials:
        t0 = time.perf_counter()
        xs = opt.ask(min(agents, trials - opt.n_told))
        t_ask = time.perf_counter() - t0
        results = [objective(x, centre) for x in xs]
        t0 = time.perf_counter()
        opt.tell(xs, [c for c, _ in results], [s for _, s in results])
        t_tell = time.perf_counter() - t0
        per_trial.extend([(t_ask + t_tell) / len(xs)] * len(xs))
    best = opt.best
    return per_trial, (best.cost if best is not None else float("nan"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dim", type=int, default=6)
    ap.add_argument("--trials", type=int, default=130)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--agents", type=int, default=1, help="points asked at a time")
    ap.add_argument("--json", action="store_true", help="also print one JSON line with the figures")
    args = ap.parse_args()

    names = ["random"] + [n for n in OPTIMIZER_NAMES if n != "random"]
    rows = {}
    for name in names:
        times: list[float] = []
        bests = []
        for seed in range(args.seeds):
            t, b = bench(name, args.dim, args.trials, seed, args.agents)
            times.extend(t)
            bests.append(b)
        rows[name] = {
            "mean_ms": 1e3 * float(np.mean(times)),
            "p95_ms": 1e3 * float(np.percentile(times, 95)),
            "max_ms": 1e3 * float(np.max(times)),
            "total_s": float(np.sum(times)) / args.seeds,
            "median_best_cost": float(np.median(bests)),
        }
    base = rows["random"]["mean_ms"]
    print(
        f"optimiser overhead per trial (ask+tell), dim {args.dim}, {args.trials} trials, "
        f"{args.seeds} seeds, {args.agents} point(s) per ask"
    )
    head = ("algorithm", "mean", "p95", "max", "per run", "x random", "best cost")
    print(f"{head[0]:<9} {head[1]:>10} {head[2]:>10} {head[3]:>10} {head[4]:>9} {head[5]:>9} {head[6]:>10}")
    for name, r in rows.items():
        print(
            f"{name:<9} {r['mean_ms']:>8.3f}ms {r['p95_ms']:>8.3f}ms {r['max_ms']:>8.2f}ms "
            f"{r['total_s']:>8.3f}s {r['mean_ms'] / base:>8.0f}x {r['median_best_cost']:>10.4f}"
        )
    cma = rows["cmaes"]["mean_ms"]
    print(f"goal CMA-ES <= 1 ms per trial: {'met' if cma <= 1.0 else 'NOT met'} ({cma:.3f} ms)")
    if args.json:
        print(json.dumps({"dim": args.dim, "trials": args.trials, "agents": args.agents, "results": rows}))


if __name__ == "__main__":
    main()
