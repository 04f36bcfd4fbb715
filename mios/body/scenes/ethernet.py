"""`ethernet`: an RJ45-like plug into a socket whose latch clicks (thesis table 4.2, Ethernet rows).

The plug is a 11.6 × 6.4 mm block, 36 mm long, held by the friction grasp across its 6.4 mm
(fingers high up, clear of the latch). On its +y face, 5.55 mm above the tip, sits the latch: a
tab on a slide joint along the plug's y axis (``latch_k`` N/m spring, travel ``latch_travel``
out of the face) shaped as a wedge — a lead-in ramp at ``ramp_deg`` from the plug axis, a 1 mm
flat, and a catch face at ``catch_deg`` from the axis.

The socket is a 12 mm deep rectangular hole (``clearance`` per side, a rim chamfer) with a
channel in its +y wall for the tab and, across the channel's mouth, a 2 mm lip. Going in, the
lip rides up the ramp and presses the tab into the plug (the spring force times the ramp's
slope, plus friction, is the insertion force peak); once the tab's outer corner is past the lip's
underside, 0.7 mm before the tip reaches the bottom, the tab springs back into the channel below
the lip: the force drops (the click) and the plug is held. Pulling out, the lip meets the catch
face and has to cam the tab in against the spring over a steeper slope: with the defaults (k = 3
N/mm, 1 mm travel, 60°) that takes about 3 N × tan 60° plus friction ≈ 7–13 N, so a firm
pull releases it (a real RJ45 latch is pressed by a finger; the thesis's robot extracted the plug
without one, so its socket released to a pull too). ``catch_deg`` = 89 makes a catch that no
pull the grasp can hold releases.

Objects: ``hole`` (the TCP pose with the plug fully in) and ``hole_approach`` (10 mm above the
rim), as in the other insertion scenes; each reset moves the socket by a seeded random offset.
The physics verdict: the plug's tip at least 90 % of the socket depth down and the latch
engaged (the tab sprung back to within a third of its travel, its corner below the lip).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import mujoco
import numpy as np

from mios.body.scenes.base import ParamSpec, add_box, add_table
from mios.body.scenes.thesis import (
    CONTACT_SOLIMP,
    CONTACT_SOLREF,
    DEPTH_SUCCESS,
    HOLE_XY,
    HoleScene,
    _common,
    _part_geom,
    add_polygon_hole,
)

PLUG_X_M = 0.0116  # width (along x)
PLUG_Y_M = 0.0064  # thickness, held across it (along y); the latch is on the +y face
PLUG_LEN_M = 0.036
GRIP_BELOW_TOP_M = 0.010
TAB_WIDTH_M = 0.004
TAB_Z_M = 0.00555  # the ramp's foot above the tip
FLAT_M = 0.001
TAB_BACK_M = 0.0005  # the tab reaches this far into the plug (its slot), so it never leaves a gap
CHANNEL_SPARE_M = 0.0003  # channel depth beyond the tab's travel, and width beyond the tab's
LIP_M = 0.002
LATCHED_FRACTION = 1.0 / 3.0
LATCH_ARMATURE_KG = 0.25
CATCH_SLACK_M = 0.0003  # the tab back to within this fraction of its travel: engaged


def _tab_profile(p: dict[str, float]) -> tuple[list[tuple[float, float]], float, float]:
    """The tab's (y, z) outline in the latch frame (y out of the plug face, z up from the ramp's
    foot), its outer corner's height and its total length."""
    t = p["latch_travel"]
    ramp = t / math.tan(math.radians(p["ramp_deg"]))
    catch = t / math.tan(math.radians(p["catch_deg"]))
    corner = ramp + FLAT_M
    top = corner + max(catch, 5e-5)
    outline = [(-TAB_BACK_M, 0.0), (0.0, 0.0), (t, ramp), (t, corner), (0.0, top), (-TAB_BACK_M, top)]
    return outline, corner, top


class EthernetScene(HoleScene):
    """An RJ45-like plug with a spring latch into a socket with a lip (see the module docstring)."""

    name = "ethernet"
    graspable: tuple[str, ...] = ("part",)
    params: ClassVar[dict[str, ParamSpec]] = {
        **_common(0.0001, 0.00002, 0.012, 0.0005, 0.001),
        "latch_k": ParamSpec(3000.0, 100.0, 30000.0, "N/m", doc="latch spring stiffness"),
        "latch_travel": ParamSpec(
            0.001, 0.0003, 0.0015, "m", geometry=True, doc="tab height out of the face"
        ),
        "ramp_deg": ParamSpec(20.0, 10.0, 60.0, "deg", geometry=True, doc="lead-in ramp from the plug axis"),
        "catch_deg": ParamSpec(60.0, 20.0, 89.0, "deg", geometry=True, doc="catch face from the plug axis"),
        "plug_mass": ParamSpec(0.01, 0.002, 0.1, "kg", geometry=True),
    }

    # --- geometry --------------------------------------------------------------------------------
    def _rect(self, p: dict[str, float]) -> list[tuple[float, float]]:
        """The socket's outline before the channel's shoulders: the plug's, grown on +y by the
        channel depth (the shoulders fill it back beside the channel)."""
        bx, by = PLUG_X_M / 2, PLUG_Y_M / 2
        ch = p["latch_travel"] + CHANNEL_SPARE_M
        return [(-bx, -by), (bx, -by), (bx, by + ch), (-bx, by + ch)]

    def polygon(self, p: dict[str, float]) -> list[tuple[float, float]]:
        return self._rect(p)

    def build(self, spec: mujoco.MjSpec, p: dict[str, float]) -> None:
        add_table(spec)
        block = spec.worldbody.add_body()
        block.name = "hole_block"
        block.pos = np.array([HOLE_XY[0], HOLE_XY[1], 0.0])
        c, depth, fr = p["clearance"], p["hole_depth"], p["friction"]
        add_polygon_hole(block, self._rect(p), c, depth, p["chamfer"], fr)
        by = PLUG_Y_M / 2
        ch = p["latch_travel"] + CHANNEL_SPARE_M
        half_ch = TAB_WIDTH_M / 2 + CHANNEL_SPARE_M
        # shoulders: the +y wall back at the plug's face beside the channel, the whole depth
        y0, y1 = by + c, by + ch + c
        sx = (PLUG_X_M / 2 + c - half_ch) / 2
        for sign, name in ((1.0, "shoulder_r"), (-1.0, "shoulder_l")):
            add_box(
                block,
                name,
                (sx, (y1 - y0) / 2, depth / 2),
                (sign * (half_ch + sx), (y0 + y1) / 2, depth / 2),
                friction=fr,
            )
        # the lip across the channel's mouth: the tab rides under it going in and catches on it
        add_box(
            block,
            "lip",
            (half_ch, (y1 - y0) / 2, LIP_M / 2),
            (0.0, (y0 + y1) / 2, depth - LIP_M / 2),
            friction=fr,
        )
        part = spec.worldbody.add_body()
        part.name = "part"
        part.add_freejoint()
        self.build_part(spec, part, p)
        site = part.add_site()
        site.name = "part_grip"
        site.pos = np.array([0.0, 0.0, self.grip_height(p)])
        site.quat = np.array([0.0, 1.0, 0.0, 0.0])
        tip = part.add_site()
        tip.name = "part_tip"
        tip.pos = np.array([0.0, 0.0, 0.0])

    def build_part(self, spec: mujoco.MjSpec, part: mujoco.MjsBody, p: dict[str, float]) -> None:
        bx, by = PLUG_X_M / 2, PLUG_Y_M / 2
        g = part.add_geom()
        g.name = "plug"
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.size = np.array([bx, by, PLUG_LEN_M / 2])
        g.pos = np.array([0.0, 0.0, PLUG_LEN_M / 2])
        g.mass = p["plug_mass"]
        _part_geom(g, p["friction"])
        latch = part.add_body()
        latch.name = "latch"
        latch.pos = np.array([0.0, by, TAB_Z_M])
        j = latch.add_joint()
        j.name = "latch"
        j.type = mujoco.mjtJoint.mjJNT_SLIDE
        j.axis = np.array([0.0, 1.0, 0.0])
        j.range = np.array([-p["latch_travel"], 0.0])
        j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.stiffness = np.array([p["latch_k"], 0.0, 0.0])  # MuJoCo 4: [linear, higher orders]
        # MuJoCo's contact stiffness scales with the effective mass at the contact (solref's time
        # constant): a bare 0.5 g tab lets the lip sink 0.6 mm into it at the spring's 3 N. The
        # armature gives the tab's one DOF the inertia that makes the lip near-rigid against it
        # (~60 kN/m), critically damped: the tab follows the lip without chatter (17 Hz free)
        j.armature = LATCH_ARMATURE_KG
        j.damping = np.array([2.0 * math.sqrt(p["latch_k"] * LATCH_ARMATURE_KG), 0.0, 0.0])
        outline, _, _ = _tab_profile(p)
        w = TAB_WIDTH_M / 2
        mesh = spec.add_mesh()
        mesh.name = "latch_tab"
        mesh.uservert = np.array([(x, y, z) for x in (-w, w) for y, z in outline], dtype=np.float64).ravel()
        tab = latch.add_geom()
        tab.name = "latch_tab"
        tab.type = mujoco.mjtGeom.mjGEOM_MESH
        tab.meshname = "latch_tab"
        tab.mass = 0.0005
        _part_geom(tab, p["friction"])

    def grip_height(self, p: dict[str, float]) -> float:
        return PLUG_LEN_M - GRIP_BELOW_TOP_M

    def grip_width(self, p: dict[str, float]) -> float:
        return PLUG_Y_M

    # --- per reset -------------------------------------------------------------------------------
    def place(
        self, model: mujoco.MjModel, data: mujoco.MjData, p: dict[str, float], rng: np.random.Generator
    ) -> dict[str, Any]:
        out = super().place(model, data, p, rng)
        latch = model.body("latch").id
        for gid in range(model.ngeom):
            if model.geom_bodyid[gid] == latch:
                model.geom_friction[gid, 0] = p["friction"]
                model.geom_solref[gid] = CONTACT_SOLREF
                model.geom_solimp[gid] = CONTACT_SOLIMP
        model.jnt_stiffness[model.joint("latch").id] = p["latch_k"]
        _, corner, _ = _tab_profile(p)
        self._travel = p["latch_travel"]
        self._corner = corner
        return out

    def metrics(self, model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, float]:
        out = super().metrics(model, data)
        jid = model.joint("latch").id
        deflection = -float(data.qpos[model.jnt_qposadr[jid]])  # ≥ 0: pressed into the plug
        block = data.xpos[model.body("hole_block").id]
        tip = data.site_xpos[model.site("part_tip").id]
        corner_z = float(tip[2] - block[2]) + TAB_Z_M + self._corner  # in the socket's frame
        # (a pull presses the catch face onto the lip: it sits up to a few 0.1 mm into it)
        below_lip = corner_z < out["hole_depth"] - LIP_M + CATCH_SLACK_M
        sprung = deflection <= LATCHED_FRACTION * self._travel
        out["latch_deflection"] = deflection
        out["latch_engaged"] = 1.0 if (below_lip and sprung and out["peg_depth"] > 0.0) else 0.0
        return out

    def physics(self, p: dict[str, float], m: dict[str, float]) -> bool:
        """Success: the plug 90 % of the socket depth down and its latch engaged (it clicked)."""
        return bool(m["peg_depth"] >= DEPTH_SUCCESS * m["hole_depth"] and m["latch_engaged"] == 1.0)
