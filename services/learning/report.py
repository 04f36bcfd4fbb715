"""Experiment output files: ``trials.jsonl``, ``validation.jsonl``, ``summary.json`` and
``learning_curve.png``.

The learning curve shows the best-so-far cost Q_c,m (eq. 2.31) averaged over repeats with its
90 % confidence band (eq. 2.33), below it the successful trials per episode in % (thesis table
4.4; ALSR per episode, eq. 2.34) and, when the experiment ran its validation stage, the validated
success rate of every candidate and the defaults with their 95 % Wilson intervals, the
recommended one marked. Repeats are the experiments of the same problem and algorithm with other
seeds found in the store; with a single repeat the band has zero width. Curves of different
lengths are cut to the shortest.

Public API
----------
``write_outputs(out_dir, summary, trials, repeats=None, generation=13, validation_runs=None)
-> dict[str, Path]``
``write_trials(path, trials)``, ``write_validation(path, runs)``,
``plot_learning_curve(path, repeats, generation, title, summary=None)``
``curve_data(repeats, generation) -> dict`` (the numbers behind the plot).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mios.errors import LearningError
from services.learning.metrics import alsr, best_so_far, mean_with_ci

_TRIAL_FIELDS = (
    "id", "x", "parameters", "cost", "success", "terms", "duration", "heuristic", "state", "error",
    "agent", "seed", "attempt", "reset_s", "run_s", "total_s", "started_at", "finished_at",
)  # fmt: skip


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def write_trials(path: Path, trials: Sequence[Mapping[str, Any]]) -> None:
    lines = [
        json.dumps({"trial": t["id"], **{k: t.get(k) for k in _TRIAL_FIELDS if k != "id"}}, allow_nan=False)
        for t in trials
        if t.get("status", "done") == "done"
    ]
    _atomic_write(path, "".join(line + "\n" for line in lines))


_VALIDATION_FIELDS = (
    "candidate", "label", "parameters", "seed", "seed_index", "cost", "success", "robot_success",
    "physics_success", "terms", "duration", "state", "error", "agent", "attempt", "total_s",
    "started_at", "finished_at",
)  # fmt: skip


def write_validation(path: Path, runs: Sequence[Mapping[str, Any]]) -> None:
    lines = [
        json.dumps({"run": r["id"], **{k: r.get(k) for k in _VALIDATION_FIELDS}}, allow_nan=False)
        for r in runs
        if r.get("status", "done") == "done"
    ]
    _atomic_write(path, "".join(line + "\n" for line in lines))


def curve_data(repeats: Sequence[Sequence[Mapping[str, Any]]], generation: int) -> dict[str, Any]:
    runs = [[t for t in r if t.get("status", "done") == "done"] for r in repeats]
    runs = [r for r in runs if r]
    if not runs:
        raise LearningError("no finished trials to plot")
    n = min(len(r) for r in runs)
    costs = np.array([[float(t["cost"]) for t in r[:n]] for r in runs])
    succ = np.array([[bool(t["success"]) for t in r[:n]] for r in runs], dtype=float)
    q = np.array([best_so_far(c) for c in costs])
    mean, half = mean_with_ci(q, confidence=0.9)
    g = max(1, int(generation))
    rate = alsr(succ)
    gens = [float(rate[i : i + g].mean()) for i in range(0, n, g)]
    return {
        "trials": n,
        "repeats": len(runs),
        "best_so_far_mean": mean.tolist(),
        "best_so_far_ci90": half.tolist(),
        "generation": g,
        "success_rate_per_generation": gens,
    }


def plot_learning_curve(
    path: Path,
    repeats: Sequence[Sequence[Mapping[str, Any]]],
    generation: int,
    title: str,
    summary: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = curve_data(repeats, generation)
    mean = np.asarray(data["best_so_far_mean"])
    half = np.asarray(data["best_so_far_ci90"])
    t = np.arange(1, mean.size + 1)
    cands = list((summary or {}).get("candidates") or [])
    rows = 3 if cands else 2
    fig, axes = plt.subplots(
        rows, 1, figsize=(7, 8.5 if cands else 6), sharex=False, height_ratios=(2, 1, 1.2)[:rows]
    )
    ax1, ax2 = axes[0], axes[1]
    ax1.plot(t, mean, color="tab:blue", label=f"best-so-far cost (mean of {data['repeats']})")
    ax1.fill_between(t, mean - half, mean + half, color="tab:blue", alpha=0.25, label="90 % confidence")
    ax1.set_xlabel("trial")
    ax1.set_ylabel("cost Q_c,m")
    ax1.set_title(title)
    ax1.legend(loc="upper right")
    ax1.grid(alpha=0.3)
    rates = data["success_rate_per_generation"]
    ax2.bar(np.arange(1, len(rates) + 1), np.asarray(rates) * 100.0, color="tab:green")
    ax2.set_xlabel(f"episode ({data['generation']} trials)")
    ax2.set_ylabel("successful trials %")
    ax2.set_ylim(0, 100)
    ax2.grid(alpha=0.3)
    if cands:
        ax3 = axes[2]
        chosen = (summary or {}).get("best_candidate")
        rate = [100.0 * float(c["validation"]["success_rate"] or 0.0) for c in cands]
        lo = [100.0 * float(c["validation"]["ci95"][0]) for c in cands]
        hi = [100.0 * float(c["validation"]["ci95"][1]) for c in cands]
        err = np.array([np.subtract(rate, lo), np.subtract(hi, rate)])
        colors = ["tab:orange" if c["label"] == chosen else "tab:gray" for c in cands]
        pos = np.arange(len(cands))
        ax3.bar(pos, rate, yerr=err, color=colors, capsize=4)
        labels = []
        for c in cands:
            t = c["validation"]["mean_time"]
            n_c = c["validation"]["n"]
            labels.append(f"{c['label']}\n{'-' if t is None else f'{t:.2f} s'} ({n_c})")
        few = len(cands) <= 5
        ax3.set_xticks(pos, labels, fontsize=8 if few else 6, rotation=0 if few else 30)
        n = cands[0]["validation"]["n"]
        ax3.set_ylabel("validated success %")
        ax3.set_ylim(0, 105)
        ax3.set_title(f"validation on up to {n} fresh seeds (seeds run in brackets; racing drops a "
                      "candidate early; 95 % Wilson; recommended in orange)", fontsize=8)  # fmt: skip
        ax3.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return data


def write_outputs(
    out_dir: str | os.PathLike[str],
    summary: Mapping[str, Any],
    trials: Sequence[Mapping[str, Any]],
    repeats: Sequence[Sequence[Mapping[str, Any]]] | None = None,
    generation: int = 13,
    validation_runs: Sequence[Mapping[str, Any]] | None = None,
) -> dict[str, Path]:
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise LearningError(f"cannot create --out {out}: {exc.strerror or exc}") from exc
    paths = {
        "trials": out / "trials.jsonl",
        "summary": out / "summary.json",
        "curve": out / "learning_curve.png",
    }
    write_trials(paths["trials"], trials)
    if validation_runs is not None:
        paths["validation"] = out / "validation.jsonl"
        write_validation(paths["validation"], validation_runs)
    _atomic_write(paths["summary"], json.dumps(dict(summary), indent=2, allow_nan=False) + "\n")
    if any(t.get("status", "done") == "done" for t in trials):
        title = f"{summary.get('experiment')} ({summary.get('algorithm')})"
        plot_learning_curve(paths["curve"], list(repeats or [trials]), generation, title, summary)
    else:
        paths.pop("curve")
    return paths
