"""The thesis-grade insertion scenes over real physics: verdicts that can disagree, jamming.

- a weak grasp lets the peg slip up in the fingers while the robot believes it inserted: the
  robot's verdict and the scene's physics verdict disagree (a firm grasp: both succeed);
- a misaligned cylinder at the thesis's 0.02 mm clearance, without wiggle, jams: it stops short
  of the depth with the walls carrying the skill's whole push; the aligned one at 0.1 mm reaches
  the bottom;
- at the thesis's 0.02 mm a well-chosen parameter set (slow contact, no wiggle, stiff in rotation)
  inserts the cylinder to the bottom when the Franka Hand holds it at its continuous 70 N; at
  40 N the same set lets the peg pivot in the fingers on entry, and the tilted peg wedges;
- the family's 60 mm, 534 g aluminium peg at 70 N turns in the fingers under a ~0.45 Nm tilt
  wiggle (the grasp's whole pivot capacity, 0.52 Nm) and stops short; a 60 g peg of the same
  size carries the same wiggle to the bottom, and so does the heavy one without it, and in
  V-grooved fingertips the heavy one with it;
- every thesis scene has ``hole``/``hole_approach`` and a physics verdict.
"""

from __future__ import annotations

import math
from typing import Any

import pytest

from mios.body.mujoco_body import MujocoBody
from mios.core.loop import CoreLoop
from mios.skills.activity import SkillActivity
from mios.skills.registry import default_registry
from mios.skills.result import SkillResult
from tests.physics import make_loop

REG = default_registry()
NO_WIGGLE = [0.0] * 6


def insert(loop: CoreLoop, seed: int, limit_s: float = 15.0, **parameters: Any) -> SkillResult | None:
    info = loop.body.reset(seed=seed)
    loop.restart()
    objs = info["objects"]
    skill = REG.create(
        "insertion", {"Container": objs["hole"], "Approach": objs["hole_approach"]}, parameters
    )
    loop.start_activity(SkillActivity(skill))
    for _ in range(round(limit_s / loop.body.dt_s)):
        if skill.finished or loop.fault is not None:
            break
        loop.step()
    loop.step()
    return skill.result


def test_a_weak_grasp_slips_and_the_two_verdicts_disagree() -> None:
    weak = make_loop("insertion", grasp_force=3.0)
    res = insert(weak, seed=3)
    ph = weak.body.scene_physics()
    assert res is not None and res.success  # the robot: the end effector reached the hole's bottom
    assert ph is not None and not ph["success"]  # the scene: the peg slid up in the fingers
    assert ph["slip_z_m"] < -0.001 and ph["peg_depth"] < 0.9 * ph["hole_depth"]
    firm = make_loop("insertion")  # 40 N
    res = insert(firm, seed=3)
    ph = firm.body.scene_physics()
    assert res is not None and res.success and ph is not None and ph["success"]
    assert abs(ph["slip_z_m"]) < 5e-4


def test_a_misaligned_cylinder_jams_at_thesis_clearance_and_an_aligned_one_at_0_1_mm_goes_in() -> None:
    jam = make_loop("cylinder", offset_xy_max=0.0)  # 0.02 mm, the default
    # the skill's axial force on a peg that does not move: K_z · insert_lead + f_push (defaults)
    f_axial = 500.0 * 0.004 + 3.0
    res = insert(
        jam, seed=0, wiggle_a=NO_WIGGLE, v_contact_mps=0.005, dX_offset=[0, 0, 0, math.radians(1.0), 0, 0]
    )
    m = jam.body.scene_metrics()
    assert res is not None and not res.success
    assert m["peg_depth"] < 0.3 * m["hole_depth"], m  # stopped short, near the rim
    assert res.cost["contact_force_max"] >= f_axial  # the walls carry all of the push
    free = make_loop("cylinder", offset_xy_max=0.0, clearance=0.0001, grasp_force=70.0)
    insert(free, seed=0, wiggle_a=NO_WIGGLE, v_contact_mps=0.005)
    ph = free.body.scene_physics()
    assert ph is not None and ph["success"], ph


CHOSEN = {
    "v_contact_mps": 0.005,
    "wiggle_a": NO_WIGGLE,
    "K_insert": [1000.0, 1000.0, 500.0, 300.0, 300.0, 150.0],
    "f_push_N": 5.0,
    "t_max_s": 8.0,
}


def test_thesis_cylinder_goes_in_with_chosen_parameters_and_a_firm_grasp_and_wedges_if_it_pivots() -> None:
    firm = make_loop("cylinder", grasp_force=70.0)  # 0.02 mm, hole offset up to 1 mm
    res = insert(firm, seed=1001, **CHOSEN)
    ph = firm.body.scene_physics()
    # the peg's tip at the bottom of the 35 mm hole (the robot's own verdict may still fail it:
    # reaching the floor at the insertion speed can exceed f_max)
    assert ph is not None and ph["success"], ph
    assert res is not None
    weak = make_loop("cylinder", grasp_force=40.0)
    res = insert(weak, seed=1001, **CHOSEN)
    ph = weak.body.scene_physics()
    assert ph is not None and not ph["success"], ph
    assert ph["slip_angle_rad"] > 0.003, ph  # it turned in the fingers ...
    assert 0.0 < ph["peg_depth"] < 0.5 * ph["hole_depth"], ph  # ... and wedged part-way down


# the 60 mm family member's first CMA-ES answer (README, "The cylinder family"), rounded
WIDE = {
    "search_pitch_m": 0.001,
    "search_radius_m": 0.002,
    "v_contact_mps": 0.014,
    "f_push_N": 1.4,
    "insert_lead_m": 0.003,
    "dX_insert": [0.045, 0.12],
    "wiggle_a": [0.0, 0.0, 0.0, 0.45, 0.27, 0.0],
    "wiggle_f_Hz": [0.0, 0.0, 0.0, 0.5, 0.55, 0.0],
    "K_insert": [1000.0, 1600.0, 600.0, 116.0, 77.0, 150.0],
    "t_max_s": 8.0,
}


def test_a_heavy_wide_peg_turns_in_the_fingers_under_a_wiggle_that_a_light_one_carries() -> None:
    d60 = {"peg_radius": 0.03, "clearance": 0.00005, "offset_xy_max": 0.001, "grasp_force": 70.0}
    heavy = make_loop("cylinder", peg_mass=0.534, **d60)
    insert(heavy, seed=1117225019, **WIDE)
    ph = heavy.body.scene_physics()
    assert ph is not None and not ph["success"], ph
    assert ph["slip_angle_rad"] > 0.001, ph  # it turned in the fingers, then wedged
    light = make_loop("cylinder", peg_mass=0.06, **d60)
    insert(light, seed=1117225019, **WIDE)
    ph = light.body.scene_physics()
    assert ph is not None and ph["success"] and ph["slip_angle_rad"] < 1e-4, ph
    if heavy.fault is not None:
        heavy.clear_error()
    insert(heavy, seed=1117225019, **{**WIDE, "wiggle_a": NO_WIGGLE})
    ph = heavy.body.scene_physics()
    assert ph is not None and ph["success"] and ph["slip_angle_rad"] < 1e-4, ph


def test_v_grooved_fingertips_keep_the_heavy_peg_aligned_under_the_same_wiggle() -> None:
    """The 534 g peg of the test above, at the same 70 N and wiggle, held in 90° V-grooved pads
    (two contact lines per pad: 1.39 Nm of pivot capacity instead of 0.52 Nm): it does not turn
    in the hand and reaches the bottom, on the seed where the flat pads let it turn and on others
    (probe: 10/10 seeds against 6/10 with flat pads)."""
    d60 = {"peg_radius": 0.03, "clearance": 0.00005, "offset_xy_max": 0.001, "grasp_force": 70.0}
    grooved = make_loop("cylinder", peg_mass=0.534, pad_groove_deg=90.0, **d60)
    for seed in (1117225019, 2002, 2003):
        if grooved.fault is not None:
            grooved.clear_error()
        insert(grooved, seed=seed, **WIDE)
        ph = grooved.body.scene_physics()
        assert ph is not None and ph["success"] and ph["slip_angle_rad"] < 1e-3, (seed, ph)
    flat = make_loop("cylinder", peg_mass=0.534, **d60)
    insert(flat, seed=2002, **WIDE)
    ph = flat.body.scene_physics()
    assert ph is not None and not ph["success"] and ph["slip_angle_rad"] > 0.003, ph


@pytest.mark.parametrize("scene", ["cylinder", "puzzle", "key"])
def test_thesis_scenes_have_the_insertion_roles_and_a_physics_verdict(scene: str) -> None:
    body = MujocoBody(scene)
    info = body.reset(seed=2)
    assert {"hole", "hole_approach"} <= set(info["objects"])
    assert info["parameters"]["sensor_noise"]["value"] == 1.0 and "grasp_force" in info["parameters"]
    ph = body.scene_physics()
    assert ph is not None and ph["success"] is False and ph["object_grasped"] == 1.0
    assert body.reset(seed=2)["placement"] == info["placement"]  # deterministic for a seed
