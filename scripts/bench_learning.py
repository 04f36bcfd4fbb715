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

5. results you can trust (issue 11): on the scene variants config/problems/insertion_variant_a.toml
   and _b.toml (no test tunes against them; no [problem.domain], so the skill's learnable set is
   searched), CMA-ES, PSP and HiREPS (the thesis's comparison, ``--algorithms``), ``--trials`` x
   ``--seeds`` each, with the validation stage: the recommended parameters (``{}`` when the
   defaults win) and the defaults on ``--verify`` fresh seeds of their own (an independent check,
   seed stream 7, seeds neither the search nor the validation saw; the same for every row):
   success rate, mean time ratio recommended / defaults, whether the recommendation is worse than
   the defaults there (lower success, or equal success and slower; ``worse_p`` the one-sided
   Fisher exact p of a lower success rate, so that one seed in 20 is not read as a finding), and
   the gap between the reported ``validation.success_rate`` and that check; next to it the old
   answer (the single best search trial) on the same seeds, which is what the service used to
   recommend. Each row lists every validated candidate (the shrunk ones and the seeds ``n`` it
   ran before racing dropped it), ``validation_runs`` and the winner's ``best_candidate_source``.
   Seeds are the outer loop; ``--out`` (default results/bench_learning_trust) .json
   and .png are rewritten after every row, marked ``partial`` until the last one;
   ``--resume`` continues a stopped run's file (same configuration), ``--replot FILE.json`` cuts
   a stopped run's file to its complete seeds and redraws it.

Goals (issue 6): CMA-ES overhead <= 1 ms/trial; 130 trials <= 60 s with 2 agents; learned
parameters >= 90 % success on fresh seeds and faster than the defaults; transfer cuts LE >= 30 %.
Goals (issue 11): recommended >= 90 % success on 20 fresh seeds, mean time <= 0.9x the defaults',
validation error <= 10 points.

    .venv/bin/python scripts/bench_learning.py [--trials 130] [--seeds 5] [--verify 20] [--agents 2]
        [--only all|core|trust] [--quick]

``--quick``: section 5 only, variant A, CMA-ES, 26 trials, 1 seed, 5 validation and check seeds
(written to results/bench_learning_quick.*).

Prints a table and, last, one JSON line with every figure.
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

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

from bench_optimizers import bench as bench_optimizer  # noqa: E402

from services.learning.agents import AgentClient, TrialRequest  # noqa: E402
from services.learning.engine import EngineConfig, trial_seed  # noqa: E402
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


LEASE_MARGIN_S = 300.0  # wall time beyond t_max per trial (a loaded machine simulates slowly)


def run(
    problem: LearningProblem, urls: list[str], db: str, seed: int, prior: str, **kw: Any
) -> dict[str, Any]:
    store = open_store(db)
    try:
        cfg = EngineConfig(lease_margin_s=LEASE_MARGIN_S, agent_wait_s=LEASE_MARGIN_S)
        exp = Experiment(
            problem, urls, store, RunOptions(seed=seed, prior=prior, fresh=True, engine=cfg, **kw)
        )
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
                               problem.scene, problem.t_max + LEASE_MARGIN_S)  # fmt: skip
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


VARIANTS = {
    "a": ROOT / "config" / "problems" / "insertion_variant_a.toml",
    "b": ROOT / "config" / "problems" / "insertion_variant_b.toml",
}


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.3f}"


def _compare(check: dict[str, Any], defaults: dict[str, Any]) -> dict[str, Any]:
    """The recommendation against the defaults on the same check seeds (paired: same scenes).

    ``worse`` is strict: a lower success rate, or the same rate and a longer mean time."""
    d_points = 100.0 * (check["success_rate"] - defaults["success_rate"])
    ratio = (
        check["mean_time_s"] / defaults["mean_time_s"]
        if check["mean_time_s"] and defaults["mean_time_s"]
        else None
    )
    worse = d_points < -1e-9 or (abs(d_points) <= 1e-9 and ratio is not None and ratio > 1.0)
    return {
        "success_vs_defaults_points": round(d_points, 2),
        "time_ratio": ratio,
        "worse_than_defaults": worse,
    }


def worse_p(row: dict[str, Any], n: int) -> float:
    """One-sided Fisher exact p that the recommendation succeeds less often than the defaults on
    the ``n`` check seeds (1.0 when it succeeds at least as often): is a lower rate more than
    the noise of ``n`` seeds?"""
    from scipy.stats import fisher_exact

    k_rec, k_def = round(row["check_success"] * n), round(row["defaults_check_success"] * n)
    if k_rec >= k_def:
        return 1.0
    return float(fisher_exact([[k_rec, n - k_rec], [k_def, n - k_def]], alternative="less")[1])


def _group_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    ratios = [r["time_ratio"] for r in rows if r["time_ratio"] is not None]
    naive = [r["naive_check_success"] for r in rows if r["naive_check_success"] is not None]
    return {
        "count": len(rows),
        "median_check_success": float(np.median([r["check_success"] for r in rows])),
        "min_check_success": float(np.min([r["check_success"] for r in rows])),
        "median_time_ratio": float(np.median(ratios)) if ratios else None,
        "max_time_ratio": float(np.max(ratios)) if ratios else None,
        "median_validation_error_points": float(np.median([r["validation_error_points"] for r in rows])),
        "max_validation_error_points": float(np.max([r["validation_error_points"] for r in rows])),
        "learned_share": float(np.mean([r["best_source"] == "learned" for r in rows])),
        "worse_than_defaults": int(sum(r["worse_than_defaults"] for r in rows)),
        "significantly_worse_success": int(sum(r.get("worse_p", 1.0) < 0.05 for r in rows)),
        "min_worse_p": float(np.min([r.get("worse_p", 1.0) for r in rows])),
        "goal_success_met": int(sum(r["check_success"] >= 0.9 for r in rows)),
        "goal_time_met": int(sum(r["time_ratio"] is not None and r["time_ratio"] <= 0.9 for r in rows)),
        "goal_validation_error_met": int(sum(r["validation_error_points"] <= 10.0 for r in rows)),
        "naive_median_check_success": float(np.median(naive)) if naive else None,
        "naive_worse_than_defaults": int(sum(bool(r.get("naive_worse_than_defaults")) for r in rows)),
    }


def trust_figures(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Every figure of section 5 from its rows: overall and per variant x algorithm."""
    if not rows:
        return {}
    out = {f"trust_{k}": v for k, v in _group_summary(rows).items()}
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(f"{r['variant']}/{r['algorithm']}", []).append(r)
    out["trust_groups"] = {g: _group_summary(rs) for g, rs in groups.items()}
    return out


def plot_trust(
    path: Path, rows: list[dict[str, Any]], defaults: dict[str, dict[str, Any]], title: str
) -> None:
    """Per variant x algorithm, one point per seed: check success, time ratio, validation error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = sorted(
        {(r["variant"], r["algorithm"]) for r in rows}, key=lambda g: (g[0], ALGO_ORDER.get(g[1], 9))
    )
    pos = {g: i for i, g in enumerate(groups)}
    fig, axes = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    panels = (
        ("check success %", lambda r: 100.0 * r["check_success"], lambda r: 100.0 * r["naive_check_success"]
         if r["naive_check_success"] is not None else None, 90.0),
        ("mean time / defaults'", lambda r: r["time_ratio"], lambda r: r.get("naive_time_ratio"), 0.9),
        ("|validation - check| points", lambda r: r["validation_error_points"], None, 10.0),
    )  # fmt: skip
    for ax, (label, val, naive, goal) in zip(axes, panels, strict=True):
        for r in rows:
            g = pos[(r["variant"], r["algorithm"])]
            jit = 0.06 * (r["seed"] - 2)
            v = val(r)
            if v is not None:
                ax.plot(g + jit, v, "o", color="tab:orange" if r["best_source"] == "learned" else "tab:gray")
            n = naive(r) if naive else None
            if n is not None:
                ax.plot(g + jit + 0.3, n, "x", color="tab:red")
        ax.axhline(goal, color="tab:green", ls="--", lw=1)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for v, d in defaults.items():
        ds = [pos[g] for g in groups if g[0] == v]
        if ds and d["success_rate"] is not None:
            axes[0].hlines(100.0 * d["success_rate"], min(ds) - 0.3, max(ds) + 0.3, color="tab:blue", lw=2)
    axes[0].set_ylim(-5, 105)
    axes[0].set_xlim(-0.5, len(groups) - 0.5)
    axes[0].set_title(title, fontsize=9)
    axes[2].set_xticks(range(len(groups)), [f"{v.upper()} / {a}" for v, a in groups])
    axes[0].plot([], [], "o", color="tab:orange", label="recommended (learned)")
    axes[0].plot([], [], "o", color="tab:gray", label="recommended = defaults")
    axes[0].plot([], [], "x", color="tab:red", label="old answer: best single trial")
    axes[0].plot([], [], "-", color="tab:blue", label="defaults")
    axes[0].plot([], [], "--", color="tab:green", label="goal")
    axes[0].legend(fontsize=7, loc="lower left", ncol=3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


ALGO_ORDER = {"cmaes": 0, "psp": 1, "hireps": 2}


def _write_results(prefix: Path, doc: dict[str, Any], png: bool) -> None:
    prefix.parent.mkdir(parents=True, exist_ok=True)
    js = prefix.with_name(prefix.name + ".json")
    tmp = js.with_name(js.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    tmp.replace(js)
    if png and doc["rows"]:
        c = doc["config"]
        title = (
            f"issue 11: {c['trials']} trials, seeds {doc['seeds_done']} of {c['seeds']}, "
            f"{c['validation_seeds']} validation + {c['check_seeds']} check seeds"
            + (" (partial)" if doc["partial"] else "")
            + (f" (stopped: {c['seeds']} of {c['seeds_planned']} seeds)" if "seeds_planned" in c else "")
        )
        plot_trust(prefix.with_name(prefix.name + ".png"), doc["rows"], doc["defaults_check"], title)


def replot(path: Path) -> None:
    """Figures and PNG again from a results file; a partial one is cut to its complete seeds (the
    rows of a seed do not depend on the other seeds: fresh stores, the same check seeds), so it
    then stands for a run with ``--seeds`` = the seeds done. Its rows of the cut seed are kept
    under ``incomplete_seed_rows``."""
    doc = json.loads(path.read_text(encoding="utf-8"))
    if doc.get("partial"):
        done = int(doc["seeds_done"])
        rows = [*doc["rows"], *doc.get("incomplete_seed_rows", [])]
        doc["rows"] = [r for r in rows if r["seed"] < done]
        doc["incomplete_seed_rows"] = [r for r in rows if r["seed"] >= done]
        doc["stopped_after_seeds"] = done
        doc["config"]["seeds_planned"] = doc["config"].get("seeds_planned", doc["config"]["seeds"])
        doc["config"]["seeds"] = done
        doc["partial"] = False
    for r in doc["rows"]:
        r["worse_p"] = worse_p(r, int(doc["config"]["check_seeds"]))
    doc["figures"] = trust_figures(doc["rows"])
    prefix = path.with_name(path.name.removesuffix(".json"))
    _write_results(prefix, doc, png=True)
    print(json.dumps(doc["figures"], indent=1))


def trust(args: argparse.Namespace, tmp: Path) -> dict[str, Any]:
    """Section 5: validated recommendations on scene variants, checked on seeds of their own.

    Seeds are the outer loop (every variant x algorithm gets seed 0 first), and the results file
    is rewritten after every row, so a run stopped early leaves a balanced, marked-partial result."""
    variants = ["a"] if args.quick else args.variants.split(",")
    algorithms = ["cmaes"] if args.quick else args.algorithms.split(",")
    trials = 26 if args.quick else args.trials
    seeds = 1 if args.quick else args.seeds
    vseeds = 5 if args.quick else args.validation_seeds  # None: the problem's own (20)
    top_k = 2 if args.quick else args.validation_top_k
    n_check = 5 if args.quick else args.verify
    prefix = Path(
        args.out or ROOT / "results" / ("bench_learning_quick" if args.quick else "bench_learning_trust")
    )
    rows: list[dict[str, Any]] = []
    first = load_problem(VARIANTS[variants[0]])
    config = {
        "trials": trials, "seeds": seeds, "variants": variants, "algorithms": algorithms,
        "validation_seeds": vseeds if vseeds is not None else first.validation_seeds,
        "validation_top_k": top_k if top_k is not None else first.validation_top_k,
        "check_seeds": n_check, "agents": args.agents, "population": args.population,
        "check_seed_stream": 7, "command": " ".join(sys.argv),
    }  # fmt: skip
    t0 = time.monotonic()
    defaults: dict[str, dict[str, Any]] = {}
    total = len(variants) * len(algorithms) * seeds
    earlier: list[dict[str, Any]] = []  # the runs this one continues (--resume)
    if args.resume:
        old = json.loads(prefix.with_name(prefix.name + ".json").read_text(encoding="utf-8"))
        same = {k: v for k, v in config.items() if k not in ("command", "seeds")}
        if {k: old["config"].get(k) for k in same} != same:
            raise SystemExit(f"--resume: {prefix}.json was run with another configuration: {old['config']}")
        rows = list(old["rows"])
        defaults = dict(old["defaults_check"])
        earlier = [*old.get("earlier_runs", []),
                   {"started_utc": old["started_utc"], "wall_s": old["wall_s"], "rows": len(rows),
                    "command": old["config"]["command"]}]  # fmt: skip
        print(f"resuming {prefix}.json: {len(rows)} of {total} rows done", flush=True)
    have = {(r["seed"], r["variant"], r["algorithm"]) for r in rows}
    row_t0, rows_before = time.monotonic(), len(rows)

    def save(partial: bool, seeds_done: int) -> None:  # after every row: a stopped run leaves its rows
        doc = {
            "partial": partial, "seeds_done": seeds_done, "config": config,
            "started_utc": started, "wall_s": round(time.monotonic() - t0, 1), "earlier_runs": earlier,
            "load_average_at_end": list(os.getloadavg()), "defaults_check": defaults,
            "figures": trust_figures(rows), "rows": rows,
        }  # fmt: skip
        _write_results(prefix, doc, png=True)

    started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    with Fleet(args.agents, tmp / "fleet-trust", timeout=600) as fleet:
        urls = fleet.urls
        problems = {v: load_problem(VARIANTS[v]) for v in variants}
        for v in variants:
            if v not in defaults:  # a resumed run keeps the defaults' check of the first one
                defaults[v] = verify(problems[v], urls, {}, n_check)
            print(f"variant {v}: defaults on {n_check} check seeds: {defaults[v]}", flush=True)
        for seed in range(seeds):
            for v in variants:
                problem = problems[v]
                for algo in algorithms:
                    if (seed, v, algo) in have:
                        continue
                    t_row = time.monotonic()
                    s = run(problem, urls, str(tmp / f"trust-{v}-{algo}-{seed}.sqlite"), seed, "none",
                            algorithm=algo, trials=trials, population=args.population,
                            validation_seeds=vseeds, validation_top_k=top_k)  # fmt: skip
                    tr = s.pop("_trials")
                    best_trial = min((t for t in tr if t["success"]), key=lambda t: t["cost"], default=None)
                    rec = s["best_parameters"]
                    # the defaults' own parameters on the same check seeds: measured once per variant
                    check = defaults[v] if not rec else verify(problem, urls, rec, n_check)
                    naive = None
                    if best_trial is not None:
                        same = best_trial["parameters"] == rec
                        naive = check if same else verify(problem, urls, best_trial["parameters"], n_check)
                    cmp = _compare(check, defaults[v])
                    ncmp = _compare(naive, defaults[v]) if naive is not None else None
                    row = {
                        "variant": v, "algorithm": algo, "seed": seed, "best_source": s["best_source"],
                        "best_candidate": s.get("best_candidate"), "search_successes": s["successes"],
                        "success_per_episode": s["success_per_episode"],
                        "validation_success": s["validation"]["success_rate"],
                        "validation_time_s": s["validation"]["mean_time"],
                        "validation_ci95": s["validation"]["ci95"],
                        "defaults_validation_success": s["defaults_validation"]["success_rate"],
                        "defaults_validation_time_s": s["defaults_validation"]["mean_time"],
                        "candidates": [
                            {"label": c["label"], "source": c["source"], "n": c["validation"]["n"],
                             "success_rate": c["validation"]["success_rate"],
                             "mean_time_s": c["validation"]["mean_time"]}
                            for c in s.get("candidates") or []
                        ],
                        "check_success": check["success_rate"], "check_time_s": check["mean_time_s"],
                        "check_is_defaults_run": not rec,
                        "defaults_check_success": defaults[v]["success_rate"],
                        "defaults_check_time_s": defaults[v]["mean_time_s"],
                        **cmp,
                        "naive_check_success": None if naive is None else naive["success_rate"],
                        "naive_check_time_s": None if naive is None else naive["mean_time_s"],
                        "naive_time_ratio": None if ncmp is None else ncmp["time_ratio"],
                        "naive_worse_than_defaults": None if ncmp is None else ncmp["worse_than_defaults"],
                        "best_trial_cost": None if best_trial is None else best_trial["cost"],
                        "recommended_parameters": rec,
                        "wall_s": s["wall_s"], "validation_wall_s": s.get("validation_wall_s"),
                        "validation_runs": s.get("validation_runs"),
                        "best_candidate_source": next((c["source"] for c in s.get("candidates") or []
                                                       if c["label"] == s.get("best_candidate")), None),
                        "row_wall_s": round(time.monotonic() - t_row, 1),
                    }  # fmt: skip
                    row["validation_error_points"] = 100.0 * abs(
                        row["validation_success"] - check["success_rate"]
                    )
                    row["worse_p"] = worse_p(row, n_check)
                    rows.append(row)
                    done = len(rows)
                    el = time.monotonic() - t0
                    per = (time.monotonic() - row_t0) / (done - rows_before)
                    print(f"[{done}/{total}] {el:.0f} s elapsed, ~{per * (total - done):.0f} s to go",
                          flush=True)  # fmt: skip
                    print(json.dumps(row), flush=True)
                    save(partial=done < total, seeds_done=done // (len(variants) * len(algorithms)))
    figs = trust_figures(rows)
    return {
        "trust_rows": rows,
        "trust_trials": trials,
        "trust_seeds": seeds,
        "trust_check_seeds": n_check,
        "trust_wall_s": round(time.monotonic() - t0, 1),
        **figs,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=130)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--verify", type=int, default=20, help="fresh scene seeds per verification")
    ap.add_argument("--agents", type=int, default=2)
    ap.add_argument("--rate-trials", type=int, default=20)
    ap.add_argument("--population", type=int, default=13, help="CMA-ES population (130 = 10 x 13, thesis)")
    ap.add_argument("--only", choices=("all", "core", "trust"), default="all", help="sections 1-4, 5, or all")
    ap.add_argument("--quick", action="store_true", help="a small section 5 only (see the docstring)")
    ap.add_argument("--variants", default="a,b", help="section 5: scene variants (a, b)")
    ap.add_argument("--algorithms", default="cmaes,psp,hireps", help="section 5: algorithms")
    ap.add_argument("--out", help="section 5: results file prefix (.json and .png appended); "
                    "default results/bench_learning_trust (--quick: ..._quick)")  # fmt: skip
    ap.add_argument("--replot", metavar="JSON", help="section 5: re-derive the figures and the PNG of a "
                    "results file; of a stopped run, from its complete seeds only; runs nothing")  # fmt: skip
    ap.add_argument("--resume", action="store_true", help="section 5: continue the --out file of a stopped "
                    "run of the same configuration (its rows and its defaults' check are kept)")  # fmt: skip
    ap.add_argument("--validation-seeds", type=int, help="section 5: default the problem's (20)")
    ap.add_argument("--validation-top-k", type=int, help="section 5: default the problem's (3)")
    ap.add_argument("--lease-margin", type=float, default=300.0, help="s of wall time beyond t_max per trial")
    args = ap.parse_args()
    fig: dict[str, Any] = {}
    global LEASE_MARGIN_S
    LEASE_MARGIN_S = args.lease_margin
    if args.replot:
        replot(Path(args.replot))
        return
    if args.quick:
        args.only = "trust"
    tmp = Path(tempfile.mkdtemp(prefix="bench-learning-"))
    if args.only in ("all", "trust"):
        fig.update(trust(args, tmp))
        summary = {k: v for k, v in fig.items() if k not in ("trust_rows", "trust_groups")}
        print("\nfigure (section 5)                   value")
        for k, v in summary.items():
            print(f"{k:<36} {v:.4g}" if isinstance(v, float) else f"{k:<36} {v}")
        print("\nvariant/algorithm  check success (median, min)  time ratio (median, max)  "
              "validation error (median, max)  worse than defaults  learned")  # fmt: skip
        for g, f in fig.get("trust_groups", {}).items():
            err = f"{f['median_validation_error_points']:.0f}, {f['max_validation_error_points']:.0f}"
            print(f"{g:<18} {f['median_check_success']:.2f}, {f['min_check_success']:.2f}"
                  f"{'':<18} {_fmt(f['median_time_ratio'])}, {_fmt(f['max_time_ratio'])}"
                  f"{'':<14} {err:<30} {f['worse_than_defaults']} of {f['count']}"
                  f"{'':<14} {f['learned_share']:.0%}")  # fmt: skip
        if args.only == "trust":
            print(json.dumps(fig))
            return
    core(args, fig, tmp)


def core(args: argparse.Namespace, fig: dict[str, Any], tmp: Path) -> None:

    t, _ = bench_optimizer("cmaes", 8, 130, 0, args.agents)
    fig["cmaes_overhead_ms"] = 1e3 * float(np.mean(t))
    for name in ("psp", "pso", "lhs", "random"):
        t, _ = bench_optimizer(name, 8, 130, 0, args.agents)
        fig[f"{name}_overhead_ms"] = 1e3 * float(np.mean(t))

    with Fleet(args.agents, tmp / "fleet") as fleet:
        urls = fleet.urls
        p10 = problem_with(0.005, "peg10")
        p12 = problem_with(0.006, "peg12")
        for k in sorted({1, args.agents}):
            s = run(p10, urls[:k], str(tmp / f"rate{k}.sqlite"), 0, "none", algorithm="random",
                    trials=args.rate_trials, validation_seeds=0)  # fmt: skip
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
            warm = run(p12, urls, db, seed, "auto", trials=args.trials, population=args.population,
                       validation_seeds=0)  # fmt: skip
            cold = run(p12, urls, str(tmp / f"cold{seed}.sqlite"), seed, "none", trials=args.trials,
                       population=args.population, validation_seeds=0)  # fmt: skip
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
