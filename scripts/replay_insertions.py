"""Replay insertion trials of a learning run in-process, tracing the part in the hand.

For each chosen row of a run's ``trials.jsonl`` (``--trials``) or ``validation.jsonl``
(``--label``) it resets the problem's scene with the row's seed, runs the insertion with the row's
parameters and prints the outcome with what the verdicts do not show: the peg's final depth, the
grasp's peak load (the friction limit surface's normalised load, > 1: the part slips), when and
how deep it first slipped, and how far it turned in the fingers (README, "Why d50 and d60 fall
short"). ``--scene`` overrides scene parameters on top of the problem's (e.g. a lighter peg).

    .venv/bin/python scripts/replay_insertions.py config/problems/cylinder_family/d60.toml \\
        OUT/validation.jsonl --label "cmaes answer" --scene '{"peg_mass": 0.06}'
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mios.body.mujoco_body import MujocoBody
from mios.core.loop import CoreLoop
from mios.skills.activity import SkillActivity
from mios.skills.kernels import warm_up
from mios.skills.registry import SkillRegistry, default_registry
from services.learning.problem import load_problem


def replay(
    loop: CoreLoop, reg: SkillRegistry, overrides: dict[str, Any], row: dict[str, Any], t_max: float
) -> str:
    if loop.fault is not None:
        loop.clear_error()
    info = loop.body.reset(seed=int(row["seed"]), overrides=overrides)
    loop.restart()
    objs = info["objects"]
    skill = reg.create(
        "insertion",
        {"Container": objs["hole"], "Approach": objs["hole_approach"]},
        {"t_max_s": t_max, **row["parameters"]},
    )
    loop.start_activity(SkillActivity(skill))
    dt = loop.body.dt_s
    peak, first = 0.0, ""
    for n in range(1, round((t_max + 5.0) / dt)):
        if skill.finished or loop.fault is not None:
            break
        loop.step()
        m = loop.body.scene_metrics()
        load = m.get("grasp_load", 0.0)
        if load > 1.0 and not first:
            first = f"first slip at {n * dt:.2f} s, {m['peg_depth'] * 1000:.1f} mm down"
        peak = max(peak, load)
    loop.step()
    ph = loop.body.scene_physics() or {}
    res = skill.result
    err = res.error.to_dict().get("message", "") if res is not None and res.error else ""
    return (
        f"seed {row['seed']}: physics {'ok' if ph.get('success') else 'FAIL'}, robot "
        f"{'ok' if res is not None and res.success else 'FAIL'}, "
        f"{res.duration_s if res is not None else float('nan'):.2f} s, depth "
        f"{ph.get('peg_depth', 0.0) * 1000:.1f} mm, turned in the hand "
        f"{ph.get('slip_angle_rad', 0.0) * 1000:.1f} mrad, peak grasp load {peak:.2f}"
        f"{', ' + first if first else ''}{'; ' + err if err else ''}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("problem")
    ap.add_argument("rows", help="a run's trials.jsonl or validation.jsonl")
    ap.add_argument("--trials", default="", help="comma-separated trial numbers (trials.jsonl)")
    ap.add_argument("--label", default="", help="a validated candidate's label (validation.jsonl)")
    ap.add_argument("--scene", default="{}", help="JSON scene overrides on top of the problem's")
    ap.add_argument("--t-max", type=float, default=None, help="the skill's t_max (default: the problem's)")
    a = ap.parse_args()
    prob = load_problem(a.problem)
    overrides = {**prob.scene, **json.loads(a.scene)}
    rows = [json.loads(line) for line in Path(a.rows).read_text().splitlines() if line.strip()]
    if a.trials:
        keep = {int(t) for t in a.trials.split(",")}
        rows = [r for r in rows if r.get("trial") in keep]
    if a.label:
        rows = [r for r in rows if r.get("label") == a.label]
    if not rows:
        sys.exit("no rows chosen: give --trials N,... (trials.jsonl) or --label L (validation.jsonl)")
    loop = CoreLoop(MujocoBody("cylinder", overrides=overrides), warm_ups=(warm_up,))
    reg = default_registry()
    for row in rows:
        print(replay(loop, reg, overrides, row, prob.t_max if a.t_max is None else a.t_max), flush=True)


if __name__ == "__main__":
    main()
