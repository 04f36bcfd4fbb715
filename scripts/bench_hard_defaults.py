#!/usr/bin/env python3
"""Defaults' success on the thesis-grade insertion problems (issue 12): for each problem file, the
insertion skill with its default parameters (and the domain's pinned scalars) on N fresh seeds,
judged by the robot's verdict and by the scene's physics verdict, sensing noise on (the scenes'
default).

Usage: python scripts/bench_hard_defaults.py [--seeds 10] [--detail] [PROBLEM.toml ...]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mios.body.mujoco_body import MujocoBody  # noqa: E402
from mios.core.loop import CoreLoop  # noqa: E402
from mios.skills.activity import SkillActivity  # noqa: E402
from mios.skills.kernels import warm_up as warm_up_skill_kernels  # noqa: E402
from mios.skills.registry import default_registry  # noqa: E402
from services.learning.problem import load_problem  # noqa: E402

SCENE_OF = {"thesis_cylinder": "cylinder", "thesis_puzzle": "puzzle", "thesis_key": "key"}


def run(problem_path: Path, seeds: int, detail: bool = False) -> dict[str, object]:
    pr = load_problem(problem_path)
    cylinder = pr.name.startswith(("cylinder_d", "thesis_cylinder"))  # the family, cylinder_vgroove
    scene = SCENE_OF.get(pr.name, "cylinder" if cylinder else "insertion")
    overrides = dict(pr.scene)
    loop = CoreLoop(MujocoBody(scene, overrides=overrides), warm_ups=(warm_up_skill_kernels,))
    reg = default_registry()
    robot = physics = 0
    # the skill's defaults, the problem's t_max and the domain's pinned scalars (min == max)
    params: dict[str, object] = {"t_max_s": pr.t_max}
    for name, bounds in pr.domain.items():
        lo, hi = bounds
        if isinstance(lo, int | float) and lo == hi:
            params[name] = float(lo)
    for seed in range(1000, 1000 + seeds):
        if loop.fault is not None:
            loop.clear_error()
        info = loop.body.reset(seed=seed, overrides=overrides)
        loop.restart()
        objs = info["objects"]
        sk = reg.create("insertion", {"Container": objs["hole"], "Approach": objs["hole_approach"]}, params)
        loop.start_activity(SkillActivity(sk))
        for _ in range(round((pr.t_max + 5.0) / loop.body.dt_s)):
            if sk.finished or loop.fault is not None:
                break
            loop.step()
        loop.step()
        ph = loop.body.scene_physics()
        robot += bool(sk.result and sk.result.success)
        physics += bool(ph and ph["success"])
        if detail:
            r = sk.result
            err = None if r is None or r.error is None else r.error.to_dict()
            row = {
                "seed": seed,
                "robot": bool(r and r.success),
                "physics": bool(ph and ph["success"]),
                "t_s": None if r is None else round(r.duration_s, 3),
                "error": None if err is None else str(err.get("message", err)),
                "peg_depth_mm": None if not ph else round(1000 * float(ph.get("peg_depth", 0.0)), 2),
                "peg_tilt_mrad": None if not ph else round(1000 * float(ph.get("peg_tilt", 0.0)), 1),
            }
            print(json.dumps(row), flush=True)
    return {
        "problem": str(problem_path.relative_to(ROOT)),
        "scene": scene,
        "n": seeds,
        "robot_success": robot / seeds,
        "physics_success": physics / seeds,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--detail", action="store_true", help="also print one line per seed")
    ap.add_argument("problems", nargs="*", type=Path)
    a = ap.parse_args()
    probs = a.problems or [ROOT / "config/problems" / n for n in ("cylinder.toml", "puzzle.toml", "key.toml")]
    for p in probs:
        t0 = time.perf_counter()
        r = run(Path(p).resolve(), a.seeds, a.detail)
        r["wall_s"] = round(time.perf_counter() - t0, 1)
        print(json.dumps(r), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
