"""The `ethernet` scene (Table 4.2's Ethernet rows) over real physics: the latch clicks.

- pushed home, the plug's tab is pressed in by the socket's lip (the axial force on the lip
  rises on the lead-in ramp), then springs back behind it: the force drops to nothing, the latch
  is engaged and the scene's verdict says the plug is in;
- the insertion skill's default 1 mm depth tolerance stops before the click: the robot reports
  success, the scene does not (the two verdicts disagree, as on the key);
- a pull releases the default 60° catch (the extraction skill's defaults get it out), a square
  catch (89°) holds the plug against the skill's 40 N force limit.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
import pytest

from mios.body.mujoco_body import MujocoBody
from mios.body.scenes import SCENES
from mios.core.loop import CoreLoop
from mios.skills.activity import SkillActivity
from mios.skills.registry import default_registry
from mios.skills.result import SkillResult
from tests.physics import make_loop

REG = default_registry()
HOME = {"tol_depth_m": 0.0002}  # push until the tip is within 0.2 mm of the socket's bottom


def lip_force_z_N(body: MujocoBody) -> float:
    """Axial (world z) force of the socket's lip on the latch tab: > 0 resists the plug going in."""
    m, d = body.model, body.data
    lip, tab = m.geom("lip").id, m.geom("latch_tab").id
    total, f = 0.0, np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        if {int(c.geom[0]), int(c.geom[1])} == {lip, tab}:
            mujoco.mj_contactForce(m, d, i, f)
            w = np.asarray(c.frame).reshape(3, 3).T @ f[:3]  # force on geom[1], world frame
            total += float(w[2]) if int(c.geom[1]) == tab else -float(w[2])
    return total


def run(
    loop: CoreLoop, skill: str, objects: dict[str, Any], params: dict[str, Any], limit_s: float = 15.0
) -> tuple[SkillResult | None, list[tuple[float, float, float]]]:
    """Run a skill; (its result, per step: plug depth m, latch deflection m, lip force N)."""
    sk = REG.create(skill, objects, params)
    loop.start_activity(SkillActivity(sk))
    trace = []
    for _ in range(round(limit_s / loop.body.dt_s)):
        if sk.finished or loop.fault is not None:
            break
        loop.step()
        m = loop.body.scene_metrics()
        trace.append((m["peg_depth"], m["latch_deflection"], lip_force_z_N(loop.body)))
    loop.step()
    return sk.result, trace


def insert(loop: CoreLoop, seed: int, **params: Any) -> tuple[SkillResult | None, list[Any], dict[str, Any]]:
    info = loop.body.reset(seed=seed)
    loop.restart()
    o = info["objects"]
    res, trace = run(loop, "insertion", {"Container": o["hole"], "Approach": o["hole_approach"]}, params)
    return res, trace, o


def test_the_scene_is_registered_with_the_insertion_roles_and_a_verdict() -> None:
    assert "ethernet" in SCENES
    body = MujocoBody("ethernet")
    info = body.reset(seed=1)
    assert {"hole", "hole_approach"} <= set(info["objects"])
    ph = body.scene_physics()
    assert ph is not None and ph["success"] is False and ph["latch_engaged"] == 0.0
    assert ph["latch_deflection"] == pytest.approx(0.0, abs=1e-6)  # the tab stands out at rest


@pytest.mark.parametrize("seed", [0, 1])
def test_pushed_home_the_latch_clicks_the_force_peaks_then_drops(seed: int) -> None:
    loop = make_loop("ethernet")
    travel = loop.body.params["latch_travel"]
    res, trace, _ = insert(loop, seed, **HOME)
    ph = loop.body.scene_physics()
    assert res is not None and res.success and ph is not None and ph["success"], (res, ph)
    defl = np.array([t[1] for t in trace])
    force = np.array([t[2] for t in trace])
    k_max = int(np.argmax(defl))
    assert defl[k_max] > 0.6 * travel  # the lip pressed the tab into the plug ...
    assert defl[-1] < travel / 3 and ph["latch_engaged"] == 1.0  # ... and it sprang back: clicked
    peak = float(force[: k_max + 1].max())
    assert peak > 1.0  # pressing the tab in costs force along the insertion axis
    assert abs(force[-1]) < 0.1 * peak  # after the click the lip no longer resists
    depth_at_click = trace[int(np.argmax(defl[k_max:] < travel / 3)) + k_max][0]
    assert depth_at_click > 0.9 * ph["hole_depth"]  # the click comes at the end of the stroke


def test_the_default_depth_tolerance_stops_before_the_click() -> None:
    loop = make_loop("ethernet")
    res, _, _ = insert(loop, 0)
    ph = loop.body.scene_physics()
    assert res is not None and res.success  # the robot: within its 1 mm of the socket's bottom
    assert ph is not None and not ph["success"] and ph["latch_engaged"] == 0.0  # the scene: not latched
    assert ph["latch_deflection"] > loop.body.params["latch_travel"] / 3  # the tab still pressed in


def test_a_pull_releases_the_60_degree_catch_and_a_square_catch_holds() -> None:
    out = {}
    for catch in (60.0, 89.0):
        loop = make_loop("ethernet", catch_deg=catch)
        res, _, o = insert(loop, 0, **HOME)
        assert res is not None and res.success and loop.body.scene_metrics()["latch_engaged"] == 1.0
        ext, trace = run(loop, "extraction", {"Approach": o["hole_approach"]}, {})
        out[catch] = (ext, min(t[2] for t in trace), loop.body.scene_metrics())
    ext, pull, m = out[60.0]
    assert ext is not None and ext.success and m["peg_depth"] < 0.0  # the tip above the rim
    assert -30.0 < pull < -3.0  # the catch held against a pull of a few N to ~13 N, then let go
    ext, pull, m = out[89.0]
    assert ext is not None and not ext.success and ext.error is not None
    assert ext.error.code == "f_max_exceeded"  # the skill's 40 N limit, not the latch, gave way
    assert m["peg_depth"] > 0.9 * m["hole_depth"] and m["latch_engaged"] == 1.0  # still latched
