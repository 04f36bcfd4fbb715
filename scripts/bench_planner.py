"""Team-level planner benchmark (thesis §4.4.1), with baselines measured in the same run.

    .venv/bin/python scripts/bench_planner.py [--seeds 5] [--reps 20] [--binary-seeds 3]

1. The thesis's eight-part, three-agent example with cost tables C1 and C2 (config/plans/):
   expanded states and search time with the default heuristic, next to the same A* with the
   previous bound (``critical_path_basic``), the thesis's own heuristic (eq. 2.20) and h = 0
   (uniform-cost search) as baselines. Thesis: 74 / 6 nodes expanded, 40 / 2 ms (Intel i7-3770,
   Windows 7).
2. A strongly connected 10-part assembly (every split of every subset is an action: 28 501
   actions), two workers, random integer costs 1–20, no hand-over cost; ``--seeds`` instances.
   Thesis: 15 s on average.
3. A binary assembly of 32 parts (a complete binary tree of 31 joins), two workers, random costs
   1–20. Thesis: 3.5 s on average. Smaller binary assemblies (8, 16 parts) are solved too.

Every family row runs the default heuristic and the baseline ``critical_path_basic`` on the same
instance and prints the ratio (expanded states, CPU time); every plan's cost is checked against
the baselines (all heuristics are consistent, so each A* is optimal and they must agree). Times
are wall time and the process's CPU time of ``Search.run`` (search and plan reconstruction; the
thesis table adds the search's own ``time_s`` and, since the thesis does not say what its times
include, the CPU time with the set-up: parsing, compiling the graph, building the bound's tables);
on a shared, loaded machine the CPU time is the fairer figure, and the ratios against the same-run
baseline the fairest. The load average is printed.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

from mios.planning import PlanningError, compile_graph, load_problem, parse_problem
from mios.planning.generators import binary, strongly_connected
from mios.planning.search import Plan, Search

ROOT = Path(__file__).resolve().parent.parent


def timed(
    search: Search, heuristic: str, cap: int | None = None, engine: str = "auto"
) -> tuple[Plan | None, float, float]:
    c0, t0 = time.process_time(), time.perf_counter()
    try:
        p = search.run(heuristic, cap, engine)
    except PlanningError:
        p = None
    return p, time.perf_counter() - t0, time.process_time() - c0


def thesis_example(reps: int) -> None:
    print("\n## Thesis example (8 parts, r1, r2, h; hand-over 8 s), median of", reps, "runs")
    print(
        f"{'metric':<6} {'heuristic':<14} {'cost':>6} {'expanded':>9} {'generated':>9} {'wall ms':>9} "
        f"{'cpu ms':>8} {'search ms':>9}   thesis"
    )
    thesis = {"C1": (74, 40.0), "C2": (6, 2.0)}
    for metric in ("C1", "C2"):
        g = compile_graph(load_problem(ROOT / "config" / "plans" / f"thesis_{metric.lower()}.json"))
        s = Search(g)
        costs = set()
        rows = {}
        for label, h, engine in (
            ("critical_path", "critical_path", "compiled"),
            ("  basic", "critical_path_basic", "compiled"),
            ("  (python)", "critical_path", "python"),
            ("thesis (py)", "thesis", "python"),
            ("zero (py)", "zero", "python"),
        ):
            runs = [timed(s, h, None, engine) for _ in range(reps)]
            p = runs[0][0]
            assert p is not None
            costs.add(p.cost)
            wall = statistics.median(r[1] for r in runs) * 1e3
            cpu = statistics.median(r[2] for r in runs) * 1e3
            # the search's own time (time_s, perf_counter around the search loop), without the
            # plan's reconstruction into named steps
            own = statistics.median(r[0].time_s for r in runs if r[0] is not None) * 1e3
            rows[label] = (p, wall, cpu)
            ref = f"{thesis[metric][0]} nodes, {thesis[metric][1]:g} ms" if h == "critical_path" else ""
            print(
                f"{metric:<6} {label:<14} {p.cost:>6g} {p.expanded:>9} {p.generated:>9} "
                f"{wall:>9.2f} {cpu:>8.2f} {own:>9.2f}   {ref}"
            )
        if len(costs) != 1:
            raise SystemExit(f"{metric}: heuristics disagree on the optimal cost: {costs}")
        # set-up included: parse and validate the file, compile the graph, build the bound's tables
        # and search (the kernel itself is loaded once per process, outside every timing)
        path = ROOT / "config" / "plans" / f"thesis_{metric.lower()}.json"
        doc = json.loads(path.read_text())
        setup = []
        for _ in range(reps):
            c0 = time.process_time()
            Search(compile_graph(parse_problem(doc))).run("critical_path", None, "compiled")
            setup.append(time.process_time() - c0)
        e2e = statistics.median(setup) * 1e3
        p, wall, cpu = rows["critical_path"]
        b, _, bcpu = rows["  basic"]
        zero = rows["zero (py)"][0]
        t_ms = thesis[metric][1]
        print(
            f"       → optimal cost {p.cost:g}; {zero.expanded / p.expanded:.1f}× fewer expansions "
            f"than uniform-cost; against the basic bound (same run) {b.expanded / p.expanded:.1f}× "
            f"fewer expansions, {bcpu / max(cpu, 1e-9):.2f}× the cpu; "
            f"{t_ms / wall:.1f}× (wall) / {t_ms / max(cpu, 1e-6):.1f}× (cpu) "
            f"faster than the thesis's {t_ms:g} ms; with the set-up (parse, compile, tables, "
            f"search) {e2e:.2f} ms cpu, {t_ms / max(e2e, 1e-6):.1f}×"
        )


def family(title: str, make, seeds: int, thesis_s: float, check_zero: bool, baseline: bool = True) -> None:  # type: ignore[no-untyped-def]
    print(f"\n## {title}: {seeds} seeds (thesis: {thesis_s:g} s on average)")
    walls, cpus, base_cpus, base_exp, exps = [], [], [], [], []
    for seed in range(seeds):
        d = make(seed)
        t0 = time.perf_counter()
        g = compile_graph(parse_problem(d))
        s = Search(g)
        build = time.perf_counter() - t0
        p, wall, cpu = timed(s, "critical_path")
        assert p is not None
        walls.append(wall)
        cpus.append(cpu)
        exps.append(p.expanded)
        extra = ""
        if baseline:
            b, _, bcpu = timed(s, "critical_path_basic")
            assert b is not None
            if abs(b.cost - p.cost) > 1e-9:
                raise SystemExit(f"seed {seed}: cost {p.cost} ≠ the basic bound's {b.cost}")
            base_cpus.append(bcpu)
            base_exp.append(b.expanded)
            extra += (
                f"; basic bound: {b.expanded} expanded, {bcpu:.3f} s cpu (h0 {b.h0:g}) → "
                f"{b.expanded / p.expanded:.1f}× the states, {bcpu / max(cpu, 1e-9):.1f}× the cpu"
            )
        if check_zero:
            z, _, _ = timed(s, "zero")
            assert z is not None
            if abs(z.cost - p.cost) > 1e-9:
                raise SystemExit(f"seed {seed}: A* cost {p.cost} ≠ uniform-cost {z.cost}")
            extra += f"; uniform-cost agrees ({z.expanded} expansions)"
        print(
            f"  seed {seed}: cost {p.cost:g} in {len(p.steps)} steps, h0 {p.h0:g}, {p.expanded} expanded, "
            f"{p.generated} generated, {wall:.3f} s wall, {cpu:.3f} s cpu (graph {build:.2f} s){extra}"
        )
    mw, mc = statistics.mean(walls), statistics.mean(cpus)
    line = (
        f"  → mean {mw:.3f} s wall, {mc:.3f} s cpu (max {max(cpus):.3f} s): "
        f"{thesis_s / mw:.1f}× (wall) / {thesis_s / max(mc, 1e-9):.1f}× (cpu) faster than the thesis's "
        f"{thesis_s:g} s"
    )
    if base_cpus:
        line += (
            f"; against the basic bound: {statistics.mean(base_exp) / statistics.mean(exps):.1f}× fewer "
            f"states, {statistics.mean(base_cpus) / max(mc, 1e-9):.1f}× less cpu (means)"
        )
    print(line)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--reps", type=int, default=20)
    ap.add_argument("--binary-seeds", type=int, default=3)
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs (shared machine)")
    # load (or compile) the kernels once, outside every timing: the packed search, and the bound
    # alone (the Python engine's, for states that do not fit an int64)
    Search(compile_graph(parse_problem(binary(1)))).run()
    Search(compile_graph(parse_problem(strongly_connected(7, seed=9)))).run()
    thesis_example(args.reps)
    family(
        "Strongly connected, 7 parts (checked against uniform-cost search)",
        lambda s: strongly_connected(7, seed=s),
        args.seeds,
        15.0,
        True,
    )
    family(
        "Strongly connected, 10 parts, 2 workers, random costs 1–20",
        lambda s: strongly_connected(10, seed=s),
        args.seeds,
        15.0,
        False,
    )
    family(
        "Binary, 8 parts (checked against uniform-cost search)",
        lambda s: binary(3, seed=s),
        args.seeds,
        3.5,
        True,
    )
    family("Binary, 16 parts", lambda s: binary(4, seed=s), args.seeds, 3.5, False)
    family(
        "Binary, 32 parts, 2 workers, random costs 1–20",
        lambda s: binary(5, seed=s),
        args.binary_seeds,
        3.5,
        False,
    )
    print(f"\nload average {os.getloadavg()[0]:.1f} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
