"""Thesis Table 4.2 (Sec. 4.1): every library skill's robustness (success rate) and execution time
(and mean contact torque) over randomised goal poses, default parameters.

Each row is a thesis row (skill / task). A run resets the scene with its own seed; the scene moves
the objects by a random offset up to ``offset_xy_max`` while the taught poses stay where they were
taught (the thesis's artificial goal-pose errors e_x,y,z: ±3 mm for the cylinder, ±1 mm for the
key and the Ethernet plug, ±5 mm for grab/place; the scene's own limit where it has a smaller
one). Skills that need the object in hand or in the hole get the skills before them as an
untimed set-up. Success counts only when the robot says so and, for the insertion skill, the
scene's physics verdict (``context.physics.success``: the part at depth in its hole) agrees.
Thesis: 50 runs per row; ``--quick``: 1.
A thesis row without a skill or scene here is listed as missing (never faked); a registered
skill that no thesis row names is run from its ``list_skills`` example and listed as extra.

    .venv/bin/python scripts/experiments/table_4_2.py [--quick] [--n 50] [--only insertion]

Cells are ``ROW/RUN`` (ROW = ``skill:task``); results/table_4_2.json, results/table_4_2.png.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from harness import HOLE, Harness, cell_seed, common_parser, mean_sd, partial_note

from mios.body.scenes import SCENES
from mios.skills.registry import default_registry
from services.learning.engine import trial_seed

KEY = {"skill": "grab", "objects": {"Object": "key"}, "parameters": {}}
LOCK = {"Container": "lock", "Approach": "lock_approach"}
SLIDE = {"Approach": "mouse_approach", "Surface": "mouse", "Goal": "mouse_goal", "Retract": "mouse_retract"}
# thesis row -> (skill, scene, objects, parameters, set-up, offset e (m));
# thesis numbers: (robustness %, time mean, time sd | None, torque robustness %, torque mean, sd)
ROWS: dict[str, tuple[str, str, dict[str, str], dict[str, Any], list[dict[str, Any]], float]] = {
    "insertion:cylinder": ("insertion", "cylinder", HOLE, {}, [], 0.003),
    "insertion:key": ("insertion", "key", HOLE, {}, [], 0.001),
    "insertion:ethernet": ("insertion", "ethernet", HOLE, {}, [], 0.001),
    "extraction:cylinder": (
        "extraction",
        "cylinder",
        {"Approach": "hole_approach"},
        {},
        [{"skill": "insertion", "objects": HOLE, "parameters": {}}],
        0.003,
    ),
    "extraction:key": (
        "extraction",
        "key",
        {"Approach": "hole_approach"},
        {},
        [{"skill": "insertion", "objects": HOLE, "parameters": {}}],
        0.001,
    ),
    # the set-up plugs it in until the latch clicks: the skill's default 1 mm depth tolerance
    # stops 0.3 mm short of the click (the insertion row measures that), leaving nothing to pull
    "extraction:ethernet": (
        "extraction",
        "ethernet",
        {"Approach": "hole_approach"},
        {},
        [{"skill": "insertion", "objects": HOLE, "parameters": {"tol_depth_m": 0.0002}}],
        0.001,
    ),
    **{
        f"tip:{cap.replace('_', ' ')}": ("press", "panel", {"Button": cap}, {}, [], 0.001)
        for cap in ("enter_key", "red_button", "white_button")
    },
    **{
        f"press_mechanism:{m.replace('_', ' ')}": (
            "press_mechanism",
            "panel",
            {"Mechanism": m},
            {},
            [],
            0.005,
        )
        for m in ("pedal", "flip_switch", "user_stop")
    },
    **{
        f"slide_object:{surf}": ("slide", f"surface_{surf}", SLIDE, {}, [], 0.005)
        for surf in ("wood", "cloth", "foil")
    },
    **{
        f"drag:{surf}": (
            "drag",
            f"surface_{surf}",
            {"Handle": "box_handle", "Goal": "box_goal"},
            {},
            [],
            0.005,
        )
        for surf in ("wood", "cloth", "foil")
    },
    "move_mechanism:red lever": (
        "move_mechanism",
        "panel",
        {"Handle": "lever", "Goal": "lever_goal"},
        {},
        [],
        0.005,
    ),
    "grab:key (task board; thesis HDMI switch)": ("grab", "task_board", {"Object": "key"}, {}, [], 0.005),
    "place:key (task board; thesis HDMI switch)": (
        "place",
        "task_board",
        {"Goal": "key_storage"},
        {},
        [KEY],
        0.005,
    ),
    "cut:board": (
        "cut",
        "cutting",
        {"Approach": "cut_approach", "Surface": "cut_surface", "Goal": "cut_goal", "Retract": "cut_retract"},
        {},
        [],
        0.002,
    ),
    "turn:key": (
        "turn",
        "task_board",
        {},
        {"angle": 1.5707963267948966},
        [KEY, {"skill": "insertion", "objects": LOCK, "parameters": {}}],
        0.001,
    ),
}
THESIS: dict[str, list[Any]] = {
    "insertion:cylinder": [94, 1.76, 0.36, 92, 3.21, 0.35],
    "insertion:key": [100, 1.1, 0.18, 98, 2.97, 0.244],
    "insertion:ethernet": [100, 1.04, 0.19, 100, 2.0, 0.55],
    "extraction:cylinder": [100, 0.35, 0.05, 100, 6.03, 0.123],
    "extraction:key": [100, 0.31, 0.02, 100, 5.46, 1.277],
    "extraction:ethernet": [100, 0.23, 0.001, 100, 2.29, 0.023],
    "tip:enter key": [100, 0.82, 0.005, 100, 0.59, 0.013],
    "tip:red button": [100, 0.69, 0.034, 100, 1.41, 0.137],
    "tip:white button": [100, 0.69, 0.008, 100, 1.32, 0.023],
    "press_mechanism:pedal": [100, None, None, 100, 4.12, 0.223],
    "press_mechanism:flip switch": [100, None, None, 100, 1.6, 0.083],
    "press_mechanism:user stop": [100, None, None, 98, 3.39, 0.17],
    "slide_object:wood": [100, 1.21, 0.008, 100, 8.34, 0.125],
    "slide_object:cloth": [100, 1.21, 0.005, 100, 8.69, 0.098],
    "slide_object:foil": [100, 1.21, 0.005, 100, 9.56, 0.077],
    "drag:wood": [100, 1.02, 0.06, 100, 6.42, 0.04],
    "drag:cloth": [100, 1.09, 0.06, 100, 6.5, 0.016],
    "drag:foil": [100, 1.01, 0.008, 100, 11.86, 0.078],
    "move_mechanism:red lever": [100, 1.33, 0.036, 86, 4.0, 0.079],
    "grab:key (task board; thesis HDMI switch)": [100, 2.87, 0.005, None, None, None],
    "place:key (task board; thesis HDMI switch)": [100, 2.42, 0.064, None, None, None],
    "cut:board": [100, 1.69, 0.009, 100, 7.16, 0.502],  # thesis: carton (cloth 1.75, foil 1.72 s)
    "turn:key": [95, 0.71, 0.19, 100, 0.94, 0.345],
    "slide_off:battery case": [98, 1.13, 0.66, 96, 7.22, 0.623],
    "swipe:tablet": [100, 1.4, 0.17, 66, 3.1, 0.155],
    "bend:cables": [100, 1.99, 0.006, 100, 4.37, 0.195],
}
# thesis rows with no counterpart yet: the skill names they would have here
OTHER_THESIS_ROWS = {
    "swipe:tablet": "swipe",
    "bend:cables": "bend",
    "slide_off:battery case": "slide_off",
}


def main() -> int:
    ap = common_parser(__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, help="runs per row (default 50, quick 2)")
    args = ap.parse_args()
    n = args.n or (1 if args.quick else 50)
    reg = default_registry()
    described = {d["skill"]: d for d in reg.describe_all()}
    rows = dict(ROWS)
    for label, skill in OTHER_THESIS_ROWS.items():
        ex = (described.get(skill) or {}).get("example")
        if ex:
            rows[label] = (
                skill,
                ex["scene"],
                dict(ex.get("objects", {})),
                dict(ex.get("parameters", {})),
                [],
                0.005,
            )
    named = {r[0] for r in rows.values()}
    for skill, d in sorted(described.items()):
        ex = d.get("example")
        if skill not in named and ex:
            rows[f"{skill}:example (extra)"] = (
                skill,
                ex["scene"],
                dict(ex.get("objects", {})),
                dict(ex.get("parameters", {})),
                [dict(b) for b in ex.get("before", [])],
                0.0,
            )
    table: dict[str, Any] = {}
    cells: dict[str, Any] = {}
    with Harness("table_4_2", args) as h:
        for label, skill in OTHER_THESIS_ROWS.items():
            if label not in rows:
                h.missing(label, f"no skill {skill!r} with a list_skills example is registered")
        order = sorted(rows, key=lambda r: rows[r][1])  # one fleet per scene
        for label in order:
            skill, family, objects, params, setup, e = rows[label]
            if not h.wants(label):
                continue
            scene, stand_in = h.scene_for(family)
            if not h.available(label, scene):
                continue
            if skill not in described:
                h.missing(label, f"skill {skill!r} is not registered")
                continue
            spec = SCENES[scene].params  # type: ignore[attr-defined]
            over: dict[str, Any] = {}
            if "offset_xy_max" in spec and e > 0:
                over["offset_xy_max"] = min(e, spec["offset_xy_max"].max)

            def measure(
                skill: str = skill,
                objects: dict[str, str] = objects,
                params: dict[str, Any] = params,
                setup: list[dict[str, Any]] = setup,
                scene: str = scene,
                over: dict[str, Any] = over,
                label: str = label,
            ) -> dict[str, Any]:
                runs = []
                for k in range(n):
                    seed = trial_seed(cell_seed(h.seed, "table_4_2", label), k, stream=7)
                    res = h.run_skill(scene, skill, objects, params, over, seed, setup, t_max=30.0)
                    # the scene's physical verdict (context.physics) judges a peg/key in its hole:
                    # it applies to the insertion skill only (after an extraction it must be False)
                    phys = ((res.get("context") or {}).get("physics") or {}).get("success")
                    phys = phys if skill == "insertion" else None
                    ok = bool(res.get("success")) and phys is not False
                    terms = res.get("cost") or {}
                    runs.append(
                        {
                            "seed": seed,
                            "success": ok,
                            "robot_success": bool(res.get("success")),
                            "physics": phys,
                            "setup_failed": bool(res.get("setup_failed")),
                            # the skill's execution time (its time term: first cycle to termination,
                            # whole control periods), the same with or without set-up skills
                            "time_s": terms.get("time", res.get("duration")),
                            "contact_torque_Nm": terms.get("contact_torque"),
                        }
                    )
                return {"runs": runs}

            data = h.cell(label, measure)
            if data is None:
                continue
            runs = data["runs"]
            ok_runs = [r for r in runs if r["success"]]
            table[label] = {
                "skill": skill,
                "scene": scene,
                "stand_in": stand_in,
                "offset_xy_max": over.get("offset_xy_max"),
                "n": len(runs),
                "success_pct": 100.0 * len(ok_runs) / len(runs) if runs else None,
                "setup_failures": sum(r["setup_failed"] for r in runs),
                "time_s": mean_sd(r["time_s"] for r in ok_runs),
                "contact_torque_Nm": mean_sd(r["contact_torque_Nm"] for r in ok_runs),
                "thesis": THESIS.get(label),
            }
            cells[label] = runs
            t = table[label]
            print(
                f"{label}: {t['success_pct']:.0f} % time {t['time_s']} torque {t['contact_torque_Nm']}",
                flush=True,
            )
        doc = {
            "thesis_columns": [
                "time robustness %",
                "time mean s",
                "time sd s",
                "torque robustness %",
                "torque mean Nm",
                "torque sd Nm",
            ],
            "note": "thesis numbers were obtained after optimising each skill for the cost (time or contact "
            "torque, separately); here every row runs the skill's defaults",
            "settings": {"n": n},
            "table": table,
            "cells": cells,
        }
        return h.finish(doc, plot)


def _num(v: Any) -> float:
    return float("nan") if v is None else float(v)


def plot(doc: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(doc["table"])
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 0.45 * len(rows) + 1.5))
    y = np.arange(len(rows))
    sim_ok = [doc["table"][r]["success_pct"] or 0.0 for r in rows]
    th_ok = [_num((doc["table"][r]["thesis"] or [None])[0]) for r in rows]
    a1.barh(y - 0.2, sim_ok, 0.4, label="simulation")
    a1.barh(y + 0.2, th_ok, 0.4, label="thesis", alpha=0.6)
    a1.set_yticks(y, rows, fontsize=7)
    a1.set_xlabel("success (%)")
    a1.legend(fontsize=7)
    sim_t = [doc["table"][r]["time_s"]["mean"] or 0.0 for r in rows]
    sim_sd = [doc["table"][r]["time_s"]["sd"] or 0.0 for r in rows]
    th_t = [_num((doc["table"][r]["thesis"] or [None, None])[1]) for r in rows]
    a2.barh(y - 0.2, sim_t, 0.4, xerr=sim_sd, label="simulation")
    a2.barh(y + 0.2, th_t, 0.4, label="thesis", alpha=0.6)
    a2.set_yticks(y, [""] * len(rows))
    a2.set_xlabel("execution time (s)")
    fig.suptitle(
        f"Table 4.2 in simulation ({doc['mode']} mode, n = {doc['settings']['n']} per row){partial_note(doc)}"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
