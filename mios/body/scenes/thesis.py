"""The thesis's three insertions (seed lines 1728–1745): `cylinder`, `puzzle`, `key`.

- `cylinder`: an aluminium cylinder, 20 mm diameter, into a 35 mm deep hole with a clearance far
  below 0.1 mm (default 0.02 mm radial) and a 0.5 mm chamfer on the cylinder (``peg_chamfer``),
  none on the hole;
- `puzzle`: an equilateral triangle piece, 75 mm side, into a 5 mm deep hole, < 0.1 mm
  clearance (default 0.05 mm), no chamfers;
- `key`: a key blade into a lock 2.3 mm deep, with chamfers on the key and the lock.

Each hole is a convex polygon of wall boxes standing on the table (the cylinder's a regular
``hole_segments``-gon whose apothem is the peg radius plus the clearance), every inner face
exactly at the clearance; the held part is a friction grasp (:mod:`mios.body.grasp`) at
``grasp_force``. Contacts are near-rigid (`CONTACT_SOLREF`, `CONTACT_SOLIMP`): at these
clearances MuJoCo's default soft contact would let a tilted peg squeeze through walls it should
jam against. Objects everywhere: ``hole`` (the TCP pose with the part fully inserted) and
``hole_approach`` (10 mm above the rim), as in the `insertion` scene. Each reset moves the hole
by a seeded random offset; everything is deterministic for a seed.

The physics verdict (``context.physics.success``): the part's tip at least 90 % of the hole
depth down the hole (`DEPTH_SUCCESS`).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import mujoco
import numpy as np

from mios.body.scenes.base import (
    ENV_CONAFFINITY,
    ENV_CONTYPE,
    R_DOWN,
    InitialState,
    ParamSpec,
    SceneObjectPose,
    add_box,
    add_table,
    ik_down,
    pose_col_major,
    quat_mul,
    quat_z,
)

HOLE_XY = (0.5, 0.0)
WALL_M = 0.015
APPROACH_CLEARANCE_M = 0.010
START_HEIGHT_M = 0.05
DEPTH_SUCCESS = 0.9
#: the cylinder's chamfer mesh: sides of its rings, and the collar by which it overlaps the cylinder
CHAMFER_SEGMENTS = 256
CHAMFER_COLLAR_M = 0.0005
LATERAL_IN_HOLE_M = 0.01  # the tip within this of the hole axis counts as in the hole
# near-rigid contacts between the part and the hole (see the module docstring; measured in the
# README's "round hole" section): time constant 4 steps, impedance 0.99 reached within 0.1 mm.
# MuJoCo clamps timeconst to ≥ 2 timesteps (its documented stability floor, `refsafe`). At that
# floor (2 ms here) each step removes the whole penetration, and a peg pressed on the rim
# chattered with a 4 ms period and force spikes of 40–120 N that tripped f_max on every entry.
CONTACT_SOLREF = (0.004, 1.0)
CONTACT_SOLIMP = (0.99, 0.995, 0.0001, 0.5, 2.0)
GRASP_SOLREF = (0.002, 1.0)
GRASP_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)


def add_polygon_hole(
    body: mujoco.MjsBody,
    poly: list[tuple[float, float]],
    clearance: float,
    depth: float,
    chamfer: float,
    friction: float,
    prefix: str = "wall",
) -> None:
    """Wall boxes around the convex polygon ``poly`` (CCW, hole frame) grown by ``clearance``:
    each edge's wall has its inner face on the edge moved outward by the clearance, runs past the
    corners (outside every other edge, so it never narrows the hole), and is ``depth`` high; with
    ``chamfer`` > 0 the rim gets a 45° chamfer of that size."""
    n = len(poly)
    ch = min(chamfer, depth / 2, WALL_M / 2)
    for i in range(n):
        (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % n]
        tx, ty = x1 - x0, y1 - y0
        length = math.hypot(tx, ty)
        nx, ny = ty / length, -tx / length  # outward normal of a CCW polygon
        th = math.atan2(ny, nx)
        qz = quat_z(th)
        mx, my = (x0 + x1) / 2 + nx * clearance, (y0 + y1) / 2 + ny * clearance
        half_t = length / 2 + 2 * WALL_M

        def at(rho: float, z: float, mx: float = mx, my: float = my, nx: float = nx, ny: float = ny):
            return (mx + rho * nx, my + rho * ny, z)

        wall_h = depth - ch
        add_box(
            body, f"{prefix}{i}", (WALL_M / 2, half_t, wall_h / 2), at(WALL_M / 2, wall_h / 2), qz, friction
        )
        if ch > 0.0:
            ring_w = WALL_M - ch
            add_box(
                body,
                f"ring{i}",
                (ring_w / 2, half_t, ch / 2),
                at(ch + ring_w / 2, depth - ch / 2),
                qz,
                friction,
            )
            off = ch / (2 * math.sqrt(2))
            qy = (math.cos(math.pi / 8), 0.0, math.sin(math.pi / 8), 0.0)
            add_box(
                body,
                f"chamfer{i}",
                (ch / 2, half_t, ch * math.sqrt(2) / 2),
                at(ch / 2 + off, depth - ch / 2 - off),
                quat_mul(qz, qy),
                friction,
            )


def frustum_mesh(
    spec: mujoco.MjSpec,
    name: str,
    bottom: list[tuple[float, float]],
    top: list[tuple[float, float]],
    z0: float,
    z1: float,
) -> str:
    """A convex mesh: the polygon ``bottom`` at z0 and ``top`` at z1 (body frame of the part)."""
    mesh = spec.add_mesh()
    mesh.name = name
    verts = [(x, y, z0) for x, y in bottom] + [(x, y, z1) for x, y in top]
    mesh.uservert = np.array(verts, dtype=np.float64).ravel()
    return name


def _part_geom(g: mujoco.MjsGeom, friction: float) -> None:
    g.friction = np.array([friction, 0.005, 0.0001])
    g.condim = 4
    g.contype = ENV_CONTYPE
    g.conaffinity = ENV_CONAFFINITY
    g.rgba = np.array([0.8, 0.8, 0.9, 1.0])


class HoleScene:
    """Shared by the three: a held part (body ``part``, site ``part_grip`` where the TCP holds it,
    its insertion end ``tip_depth_m`` below the TCP along the tool axis) over a polygon hole."""

    name = "hole"
    graspable: tuple[str, ...] = ("part",)
    params: ClassVar[dict[str, ParamSpec]] = {}
    part_mass_kg = 0.05

    # --- to be given by each scene ---------------------------------------------------------------
    def polygon(self, p: dict[str, float]) -> list[tuple[float, float]]:
        raise NotImplementedError

    def build_part(self, spec: mujoco.MjSpec, part: mujoco.MjsBody, p: dict[str, float]) -> None:
        """Add the part's geoms to ``part``: its insertion end at z = 0 of the body frame, the part
        extending along +z (up, as it hangs in the hand)."""
        raise NotImplementedError

    def grip_height(self, p: dict[str, float]) -> float:
        """Height of the TCP above the part's insertion end, m."""
        raise NotImplementedError

    def grip_width(self, p: dict[str, float]) -> float:
        raise NotImplementedError

    # --- the scene protocol ----------------------------------------------------------------------
    def build(self, spec: mujoco.MjSpec, p: dict[str, float]) -> None:
        add_table(spec)
        block = spec.worldbody.add_body()
        block.name = "hole_block"
        block.pos = np.array([HOLE_XY[0], HOLE_XY[1], 0.0])
        add_polygon_hole(block, self.polygon(p), p["clearance"], p["hole_depth"], p["chamfer"], p["friction"])
        part = spec.worldbody.add_body()
        part.name = "part"
        part.add_freejoint()
        self.build_part(spec, part, p)
        # the grip site: TCP frame (z down along the part, toward its insertion end)
        site = part.add_site()
        site.name = "part_grip"
        site.pos = np.array([0.0, 0.0, self.grip_height(p)])
        site.quat = np.array([0.0, 1.0, 0.0, 0.0])  # 180° about x: site z points down the part
        tip = part.add_site()
        tip.name = "part_tip"
        tip.pos = np.array([0.0, 0.0, 0.0])

    def objects(self, p: dict[str, float]) -> list[SceneObjectPose]:
        h = self.grip_height(p)
        props = {"depth": p["hole_depth"], "clearance": p["clearance"]}
        return [
            SceneObjectPose("hole", pose_col_major(R_DOWN, np.array([*HOLE_XY, h])), props),
            SceneObjectPose(
                "hole_approach",
                pose_col_major(R_DOWN, np.array([*HOLE_XY, p["hole_depth"] + APPROACH_CLEARANCE_M + h])),
            ),
        ]

    def initial(self, p: dict[str, float]) -> InitialState:
        z = p["hole_depth"] + APPROACH_CLEARANCE_M + self.grip_height(p) + START_HEIGHT_M
        q = ik_down(HOLE_XY[0], HOLE_XY[1], round(z, 6))
        return InitialState(
            q=q, gripper_width_m=self.grip_width(p), grasped="part", grasp_force_N=p["grasp_force"]
        )

    def place(
        self, model: mujoco.MjModel, data: mujoco.MjData, p: dict[str, float], rng: np.random.Generator
    ) -> dict[str, Any]:
        m = p["offset_xy_max"]
        off = rng.uniform(-m, m, size=2) if m > 0 else np.zeros(2)
        ym = p["offset_yaw_max"]
        yaw = float(rng.uniform(-ym, ym)) if ym > 0 else 0.0
        bid = model.body("hole_block").id
        model.body_pos[bid] = [HOLE_XY[0] + off[0], HOLE_XY[1] + off[1], 0.0]
        model.body_quat[bid] = quat_z(yaw)
        part = model.body("part").id
        for gid in range(model.ngeom):
            if model.geom_bodyid[gid] in (bid, part):
                model.geom_friction[gid, 0] = p["friction"]
                model.geom_solref[gid] = CONTACT_SOLREF
                model.geom_solimp[gid] = CONTACT_SOLIMP
        eq = model.equality("grasp_part").id
        model.eq_solref[eq] = GRASP_SOLREF
        model.eq_solimp[eq] = GRASP_SOLIMP
        self._depth = p["hole_depth"]
        return {"hole_offset_xy": [float(off[0]), float(off[1])], "hole_yaw": yaw}

    def metrics(self, model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, float]:
        hole = data.xpos[model.body("hole_block").id]
        tip = data.site_xpos[model.site("part_tip").id]
        part = model.body("part").id
        R = data.xmat[part].reshape(3, 3)
        lateral = float(np.linalg.norm(tip[:2] - hole[:2]))
        depth = self._depth
        inside = lateral < LATERAL_IN_HOLE_M
        return {
            "peg_depth": float(depth - tip[2]) if inside else 0.0,
            "peg_lateral_error": lateral,
            "peg_tilt": float(math.acos(max(-1.0, min(1.0, R[2, 2])))),
            "hole_depth": float(depth),
        }

    def physics(self, p: dict[str, float], m: dict[str, float]) -> bool:
        """Success: the part's insertion end at least 90 % of the hole depth down the hole."""
        return bool(m["peg_depth"] >= DEPTH_SUCCESS * m["hole_depth"])


def _common(
    clearance: float, clear_min: float, depth: float, chamfer: float, xy: float
) -> dict[str, ParamSpec]:
    return {
        "clearance": ParamSpec(clearance, clear_min, 0.003, "m", geometry=True, doc="per side"),
        "hole_depth": ParamSpec(depth, 0.001, 0.05, "m", geometry=True),
        "chamfer": ParamSpec(chamfer, 0.0, 0.004, "m", geometry=True, doc="hole rim chamfer"),
        "friction": ParamSpec(0.3, 0.05, 1.0, "1"),
        "offset_xy_max": ParamSpec(xy, 0.0, 0.01, "m"),
        "offset_yaw_max": ParamSpec(0.0, 0.0, math.pi, "rad"),
        "grasp_force": ParamSpec(40.0, 1.0, 70.0, "N", doc="force the part is held with; it can slip"),
    }


class CylinderScene(HoleScene):
    """The thesis's aluminium cylinder (20 mm, 0.5 mm chamfer) in a 35 mm deep round hole."""

    name = "cylinder"
    params: ClassVar[dict[str, ParamSpec]] = {
        **_common(0.00002, 0.00001, 0.035, 0.0, 0.001),
        "peg_radius": ParamSpec(0.010, 0.004, 0.03, "m", geometry=True),
        "peg_length": ParamSpec(0.07, 0.04, 0.1, "m", geometry=True),
        "peg_chamfer": ParamSpec(0.0005, 0.0, 0.003, "m", geometry=True),
        # 96 sides: the corners reach Δ = (r + c)(1/cos(π/96) − 1) = 5.4 µm beyond the flats, a
        # quarter of the 0.02 mm clearance (48: 21.5 µm ≈ c; 12: 0.35 mm); scripts/bench_round_hole.py
        "hole_segments": ParamSpec(96, 8, 192, "1", geometry=True, doc="sides of the round hole"),
        "peg_mass": ParamSpec(0.06, 0.005, 1.0, "kg", geometry=True, doc="aluminium: 59 g at 20 x 70 mm"),
    }
    GRIP_FROM_TOP_M = 0.012

    def polygon(self, p: dict[str, float]) -> list[tuple[float, float]]:
        n = round(p["hole_segments"])
        R = p["peg_radius"] / math.cos(math.pi / n)  # circumradius: apothem = peg radius
        return [
            (R * math.cos(2 * math.pi * (i + 0.5) / n), R * math.sin(2 * math.pi * (i + 0.5) / n))
            for i in range(n)
        ]

    def build_part(self, spec: mujoco.MjSpec, part: mujoco.MjsBody, p: dict[str, float]) -> None:
        r, L, ch = p["peg_radius"], p["peg_length"], p["peg_chamfer"]
        g = part.add_geom()
        g.name = "peg"
        g.type = mujoco.mjtGeom.mjGEOM_CYLINDER
        g.size = np.array([r, (L - ch) / 2, 0.0])
        g.pos = np.array([0.0, 0.0, ch + (L - ch) / 2])
        g.mass = p["peg_mass"] * (L - ch) / L
        _part_geom(g, p["friction"])
        if ch > 0.0:
            # The chamfer is one convex mesh: a 45° cone from r − ch at the tip to r at z = ch, then
            # a collar at r up to z = ch + CHAMFER_COLLAR_M that overlaps the cylinder. Its rings are
            # polygons *circumscribing* those radii (apothem = radius; corners (1/cos(π/k) − 1)·r ≈
            # 0.8 µm outside), so the cylinder's sharp bottom edge at (r, ch) is covered everywhere.
            # A ring inscribed in r left that edge standing out as a flat shoulder r(1 − cos(π/k))
            # wide (12 µm at k = 64, more than half the 0.02 mm clearance) that rested flat on the
            # hole's rim: every peg stopped at the end of its chamfer.
            k = CHAMFER_SEGMENTS
            sec = 1.0 / math.cos(math.pi / k)
            ring = [
                (sec * math.cos(2 * math.pi * i / k), sec * math.sin(2 * math.pi * i / k)) for i in range(k)
            ]
            mesh = spec.add_mesh()
            mesh.name = "peg_chamfer"
            verts = (
                [(x * (r - ch), y * (r - ch), 0.0) for x, y in ring]
                + [(x * r, y * r, ch) for x, y in ring]
                + [(x * r, y * r, ch + CHAMFER_COLLAR_M) for x, y in ring]
            )
            mesh.uservert = np.array(verts, dtype=np.float64).ravel()
            c = part.add_geom()
            c.name = "peg_chamfer"
            c.type = mujoco.mjtGeom.mjGEOM_MESH
            c.meshname = "peg_chamfer"
            c.mass = p["peg_mass"] * ch / L
            _part_geom(c, p["friction"])

    def grip_height(self, p: dict[str, float]) -> float:
        return p["peg_length"] - self.GRIP_FROM_TOP_M

    def grip_width(self, p: dict[str, float]) -> float:
        return 2 * p["peg_radius"]


class PuzzleScene(HoleScene):
    """The thesis's puzzle: an equilateral triangle piece (75 mm side) into a 5 mm deep hole,
    < 0.1 mm clearance, no chamfers. The piece is 10 mm thick and carries a handle (16 mm wide
    between the fingers) that the gripper holds."""

    name = "puzzle"
    params: ClassVar[dict[str, ParamSpec]] = {
        **_common(0.00005, 0.00001, 0.005, 0.0, 0.001),
        "side": ParamSpec(0.075, 0.03, 0.1, "m", geometry=True, doc="triangle side"),
        "piece_mass": ParamSpec(0.05, 0.005, 0.5, "kg", geometry=True),
    }
    THICK_M = 0.010
    HANDLE = (0.030, 0.016, 0.030)  # x, y (between the fingers), z
    GRIP_BELOW_TOP_M = 0.010

    def _triangle(self, side: float) -> list[tuple[float, float]]:
        R = side / math.sqrt(3)  # circumradius; one vertex on +x
        return [(R * math.cos(a), R * math.sin(a)) for a in (0.0, 2 * math.pi / 3, 4 * math.pi / 3)]

    def polygon(self, p: dict[str, float]) -> list[tuple[float, float]]:
        return self._triangle(p["side"])

    def build_part(self, spec: mujoco.MjSpec, part: mujoco.MjsBody, p: dict[str, float]) -> None:
        tri = self._triangle(p["side"])
        mesh = frustum_mesh(spec, "piece", tri, tri, 0.0, self.THICK_M)
        g = part.add_geom()
        g.name = "piece"
        g.type = mujoco.mjtGeom.mjGEOM_MESH
        g.meshname = mesh
        g.mass = p["piece_mass"] * 0.8
        _part_geom(g, p["friction"])
        hx, hy, hz = self.HANDLE
        h = part.add_geom()
        h.name = "handle"
        h.type = mujoco.mjtGeom.mjGEOM_BOX
        h.size = np.array([hx / 2, hy / 2, hz / 2])
        h.pos = np.array([0.0, 0.0, self.THICK_M + hz / 2])
        h.mass = p["piece_mass"] * 0.2
        _part_geom(h, p["friction"])

    def grip_height(self, p: dict[str, float]) -> float:
        return self.THICK_M + self.HANDLE[2] - self.GRIP_BELOW_TOP_M

    def grip_width(self, p: dict[str, float]) -> float:
        return self.HANDLE[1]


class KeyScene(HoleScene):
    """The thesis's key: a blade (8 × 2 mm, 0.5 mm chamfered tip) into a lock slot 2.3 mm deep
    whose rim has a 0.5 mm chamfer; the gripper holds the key's bow."""

    name = "key"
    params: ClassVar[dict[str, ParamSpec]] = {
        **_common(0.0002, 0.00002, 0.0023, 0.0005, 0.001),
        "key_chamfer": ParamSpec(0.0005, 0.0, 0.001, "m", geometry=True),
        "key_mass": ParamSpec(0.01, 0.002, 0.1, "kg", geometry=True),
    }
    BLADE = (0.008, 0.002, 0.020)  # x, y, z (length)
    BOW = (0.024, 0.003, 0.020)
    GRIP_BELOW_TOP_M = 0.008

    def polygon(self, p: dict[str, float]) -> list[tuple[float, float]]:
        bx, by = self.BLADE[0] / 2, self.BLADE[1] / 2
        return [(-bx, -by), (bx, -by), (bx, by), (-bx, by)]

    def build_part(self, spec: mujoco.MjSpec, part: mujoco.MjsBody, p: dict[str, float]) -> None:
        bx, by, bz = self.BLADE[0] / 2, self.BLADE[1] / 2, self.BLADE[2]
        ch = min(p["key_chamfer"], by * 0.9)
        rect = [(-bx, -by), (bx, -by), (bx, by), (-bx, by)]
        inner = [(-(bx - ch), -(by - ch)), (bx - ch, -(by - ch)), (bx - ch, by - ch), (-(bx - ch), by - ch)]
        mesh = frustum_mesh(spec, "key_tip", inner if ch > 0 else rect, rect, 0.0, max(ch, 1e-4))
        tip = part.add_geom()
        tip.name = "key_tip"
        tip.type = mujoco.mjtGeom.mjGEOM_MESH
        tip.meshname = mesh
        tip.mass = p["key_mass"] * 0.05
        _part_geom(tip, p["friction"])
        blade = part.add_geom()
        blade.name = "key_blade"
        blade.type = mujoco.mjtGeom.mjGEOM_BOX
        z0 = max(ch, 1e-4)
        blade.size = np.array([bx, by, (bz - z0) / 2])
        blade.pos = np.array([0.0, 0.0, z0 + (bz - z0) / 2])
        blade.mass = p["key_mass"] * 0.35
        _part_geom(blade, p["friction"])
        ox, oy, oz = self.BOW
        bow = part.add_geom()
        bow.name = "key_bow"
        bow.type = mujoco.mjtGeom.mjGEOM_BOX
        bow.size = np.array([ox / 2, oy / 2, oz / 2])
        bow.pos = np.array([0.0, 0.0, bz + oz / 2])
        bow.mass = p["key_mass"] * 0.6
        _part_geom(bow, p["friction"])

    def grip_height(self, p: dict[str, float]) -> float:
        return self.BLADE[2] + self.BOW[2] - self.GRIP_BELOW_TOP_M

    def grip_width(self, p: dict[str, float]) -> float:
        return self.BOW[1]
