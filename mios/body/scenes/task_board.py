"""The `task_board` scene: the thesis's human-study board (§4.3.1) — key, lock and button.

A board on the table carries three mechanisms, all real MuJoCo physics (no trigger volumes):

- **key storage**: a slot block in which the key (a free body: flat blade, thin round neck, flat
  bow) stands on its blade tip. The gripper closes across the bow's thickness (base y).
- **lock**: a fixed faceplate with a key-shaped (rectangular, chamfered) slot above a cylinder
  on a hinge joint (axis = base z, limits ±90°, small return spring and friction) whose own slot
  takes the blade. While any part of the blade is still in the faceplate the faceplate's slot
  walls block the key's rotation; only once the blade is fully inserted (below the faceplate)
  does the thin neck sit in the faceplate, and the key can turn the cylinder by contact.
- **button**: a cap on a preloaded spring slide joint (travel ``button_travel_max``) pushing a
  drag indicator (a slide body held by friction, as in a maximum-reading gauge) that stays at the
  deepest travel reached — so the scene reports a press after the fact, like the board's
  micro-controller did.

Each reset moves the whole board by a random lateral offset drawn from the seed (up to
``offset_xy_max``) while the taught poses stay where they were taught.

Taught objects are end-effector (TCP) poses, gripper pointing down (rotation diag(1,-1,-1)):
`key` (the grasp pose of the key standing in its slot), `key_storage` (the TCP pose that puts the
key back: the same grasp with the blade tip on the slot's floor), `lock` (the TCP pose with the key
fully inserted: blade tip on the cylinder's floor), `lock_approach` (the tip 10 mm above the
faceplate), `button` (the TCP — the closed fingertips — on the unpressed cap's top surface).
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

BOARD_XY = (0.48, 0.0)  # nominal board centre, base frame
BOARD_HALF = (0.09, 0.22, 0.006)  # board plate half extents, m
BOARD_TOP_Z = 2 * BOARD_HALF[2]
KEY_XY = (0.44, -0.15)  # nominal storage slot centre
LOCK_XY = (0.50, 0.0)
BUTTON_XY = (0.44, 0.15)
START_XYZ = (0.47, 0.0, 0.26)  # initial TCP position, above the board

# key geometry (key frame: origin at the blade tip's centre, z up the key, blade width along x)
BLADE = (0.010, 0.003, 0.020)  # width (x), thickness (y), length (z)
NECK_RADIUS = 0.0014
NECK_LEN = 0.012
BOW = (0.024, 0.008, 0.020)  # width (x), thickness (y) = grasp width, height (z)
GRASP_FROM_TIP = BLADE[2] + NECK_LEN + 0.006  # the TCP is this far above the blade tip
# lock geometry (heights above the board top)
CYL_FLOOR_Z = 0.0035  # the cylinder's slot floor
CYL_WALL = 0.003
FACE_BOTTOM_Z = CYL_FLOOR_Z + BLADE[2] + 0.003  # 3 mm: the key turns 2 mm short of the floor too
FACE_THICK = 0.006
FACE_WALL = 0.012
LOCK_APPROACH_M = 0.010
STORAGE_DEPTH = 0.012
STORAGE_WALL = 0.006
STORAGE_SOLREF = (0.01, 1.0)  # a wooden block: a little softer than the metal lock
# button geometry
CAP_HALF = (0.008, 0.008, 0.004)
CAP_TOP_Z = 0.016
INDICATOR_GAP = 0.0002
ENV_LOW_Z = 0.0005  # moving parts float this far above the board (no contact with it)
CONTACT_SOLREF = (0.004, 1.0)  # stiffer than MuJoCo's default: millimetre clearances matter here
WELD_SOLREF = (0.004, 1.0)  # the grasp holds the key firmly (a 30 N grasp on a flat bow) ...
KEY_SOLIMP = (0.99, 0.999, 0.0005, 0.5, 2.0)
WELD_SOLIMP = (0.999, 0.9999, 0.001, 0.5, 2.0)  # ... also for a light key: a near-hard constraint
FRICTION_GEOMS = ("key_", "storage_", "face_", "cyl_", "board_plate")


def add_slot_walls(
    body: mujoco.MjsBody,
    prefix: str,
    base: tuple[float, float, float],
    half: tuple[float, float],
    height: float,
    wall: float,
    chamfer: float,
    friction: float,
    solref: tuple[float, float] = (0.004, 1.0),
) -> None:
    """Four wall boxes around a rectangular slot (half extents ``half``, base centre ``base``).

    With ``chamfer`` > 0 the slot's top edges get a 45° chamfer of that size (inclined boxes), so
    that a blade slightly off the slot is guided in rather than stopped on the rim.
    """
    x0, y0, z0 = base
    first = len(body.geoms)
    top = z0 + height
    ch = min(chamfer, height / 2, wall / 2)
    # (radial direction angle, apothem, tangential half length)
    sides = (
        (0.0, half[0], half[1] + wall),
        (math.pi, half[0], half[1] + wall),
        (math.pi / 2, half[1], half[0] + wall),
        (-math.pi / 2, half[1], half[0] + wall),
    )
    for i, (th, a, t_half) in enumerate(sides):
        cs, sn = math.cos(th), math.sin(th)
        qz = quat_z(th)

        def at(rho: float, z: float, cs: float = cs, sn: float = sn) -> tuple[float, float, float]:
            return (x0 + rho * cs, y0 + rho * sn, z)

        wall_h = height - ch
        add_box(
            body,
            f"{prefix}_wall{i}",
            (wall / 2, t_half, wall_h / 2),
            at(a + wall / 2, z0 + wall_h / 2),
            qz,
            friction,
        )
        if ch > 0.0:
            ring_w = wall - ch
            add_box(
                body,
                f"{prefix}_ring{i}",
                (ring_w / 2, t_half, ch / 2),
                at(a + ch + ring_w / 2, top - ch / 2),
                qz,
                friction,
            )
            off = ch / (2 * math.sqrt(2))
            qy = (math.cos(math.pi / 8), 0.0, math.sin(math.pi / 8), 0.0)  # 45° about the local y axis
            add_box(
                body,
                f"{prefix}_chamfer{i}",
                (ch / 2, t_half - ch, ch * math.sqrt(2) / 2),
                at(a + ch / 2 + off, top - ch / 2 - off),
                quat_mul(qz, qy),
                friction,
            )
    for g in body.geoms[first:]:
        g.solref = np.array(solref)


class TaskBoardScene:
    name = "task_board"
    graspable = ("key",)
    params: ClassVar[dict[str, ParamSpec]] = {
        "lock_clearance": ParamSpec(0.0005, 0.0001, 0.002, "m", geometry=True, doc="per side, blade in lock"),
        "storage_clearance": ParamSpec(0.0015, 0.0003, 0.004, "m", geometry=True, doc="per side"),
        "storage_chamfer": ParamSpec(0.0025, 0.0, 0.003, "m", geometry=True, doc="storage slot chamfer"),
        "chamfer": ParamSpec(0.0015, 0.0, 0.004, "m", geometry=True, doc="faceplate slot chamfer"),
        "friction": ParamSpec(0.3, 0.05, 1.0, "1", doc="key, lock and storage surfaces"),
        "lock_friction": ParamSpec(0.01, 0.0, 0.5, "Nm", doc="cylinder's dry friction torque"),
        "lock_spring": ParamSpec(0.1, 0.0, 0.5, "Nm/rad", doc="cylinder's return spring"),
        "button_stiffness": ParamSpec(800.0, 100.0, 5000.0, "N/m"),
        "button_preload": ParamSpec(1.5, 0.0, 10.0, "N", doc="spring force at rest"),
        "button_travel_max": ParamSpec(0.005, 0.002, 0.01, "m", geometry=True),
        "button_press_travel": ParamSpec(0.003, 0.0005, 0.009, "m", doc="travel that counts as a press"),
        "key_mass": ParamSpec(0.015, 0.003, 0.1, "kg", geometry=True),
        "offset_xy_max": ParamSpec(0.001, 0.0, 0.005, "m", doc="random board offset per reset"),
    }

    def __init__(self) -> None:
        self._press_travel = self.params["button_press_travel"].default

    def build(self, spec: mujoco.MjSpec, p: dict[str, float]) -> None:
        add_table(spec)
        board = spec.worldbody.add_body()
        board.name = "board"
        board.pos = np.array([BOARD_XY[0], BOARD_XY[1], 0.0])
        plate = add_box(board, "board_plate", BOARD_HALF, (0.0, 0.0, BOARD_HALF[2]), friction=p["friction"])
        plate.rgba = np.array([0.35, 0.3, 0.25, 1.0])
        self._build_storage(board, p)
        self._build_lock(board, p)
        self._build_button(board, p)
        self._build_key(spec, p)

    @staticmethod
    def _local(xy: tuple[float, float], z: float = 0.0) -> tuple[float, float, float]:
        return (xy[0] - BOARD_XY[0], xy[1] - BOARD_XY[1], BOARD_TOP_Z + z)

    def _build_storage(self, board: mujoco.MjsBody, p: dict[str, float]) -> None:
        c = p["storage_clearance"]
        half = (BLADE[0] / 2 + c, BLADE[1] / 2 + c)
        add_slot_walls(
            board,
            "storage",
            self._local(KEY_XY),
            half,
            STORAGE_DEPTH,
            STORAGE_WALL,
            p["storage_chamfer"],
            p["friction"],
            solref=STORAGE_SOLREF,
        )

    def _build_lock(self, board: mujoco.MjsBody, p: dict[str, float]) -> None:
        c = p["lock_clearance"]
        half = (BLADE[0] / 2 + c, BLADE[1] / 2 + c)
        add_slot_walls(
            board,
            "face",
            self._local(LOCK_XY, FACE_BOTTOM_Z),
            half,
            FACE_THICK,
            FACE_WALL,
            p["chamfer"],
            p["friction"],
        )
        cyl = board.add_body()
        cyl.name = "lock_cylinder"
        cyl.pos = np.array(self._local(LOCK_XY))
        hinge = cyl.add_joint()
        hinge.name = "lock_hinge"
        hinge.type = mujoco.mjtJoint.mjJNT_HINGE
        hinge.axis = np.array([0.0, 0.0, 1.0])
        hinge.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        hinge.range = np.array([-math.pi / 2, math.pi / 2])
        hinge.damping[0] = 0.005
        hinge.armature = 1e-4
        hinge.solref_limit = np.array([0.004, 1.0])
        wall_h = FACE_BOTTOM_Z - 0.0005 - CYL_FLOOR_Z
        add_slot_walls(cyl, "cyl", (0.0, 0.0, CYL_FLOOR_Z), half, wall_h, CYL_WALL, 0.0, p["friction"])
        floor_half = (half[0] + CYL_WALL, half[1] + CYL_WALL, (CYL_FLOOR_Z - ENV_LOW_Z) / 2)
        floor = add_box(
            cyl, "cyl_floor", floor_half, (0.0, 0.0, ENV_LOW_Z + floor_half[2]), friction=p["friction"]
        )
        floor.solref = np.array(CONTACT_SOLREF)
        for g in cyl.geoms:
            g.rgba = np.array([0.8, 0.65, 0.2, 1.0])
            g.mass = 0.005

    def _build_button(self, board: mujoco.MjsBody, p: dict[str, float]) -> None:
        travel = p["button_travel_max"]
        cap = board.add_body()
        cap.name = "button_cap"
        cap.pos = np.array(self._local(BUTTON_XY, CAP_TOP_Z - CAP_HALF[2]))
        slide = cap.add_joint()
        slide.name = "button_slide"
        slide.type = mujoco.mjtJoint.mjJNT_SLIDE
        slide.axis = np.array([0.0, 0.0, 1.0])
        slide.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        slide.range = np.array([-travel, 0.0])
        slide.damping[0] = 2.0
        slide.solref_limit = np.array([0.004, 1.0])  # a firm stop, not a soft spring
        g = add_box(cap, "button_cap", CAP_HALF, (0.0, 0.0, 0.0), friction=0.8)
        g.contype = ENV_CONTYPE | 4  # bit 4: pushes the drag indicator
        g.mass = 0.01
        g.rgba = np.array([0.85, 0.1, 0.1, 1.0])
        ind = board.add_body()
        ind.name = "button_indicator"
        ind.gravcomp = 1.0
        ind_half = (0.003, 0.003, 0.002)
        ind.pos = np.array(self._local(BUTTON_XY, CAP_TOP_Z - 2 * CAP_HALF[2] - INDICATOR_GAP - ind_half[2]))
        drag = ind.add_joint()
        drag.name = "button_indicator_slide"
        drag.type = mujoco.mjtJoint.mjJNT_SLIDE
        drag.axis = np.array([0.0, 0.0, 1.0])
        drag.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        drag.range = np.array([-travel - 0.001, 0.0])
        drag.frictionloss = 0.3
        gi = ind.add_geom()
        gi.name = "button_indicator"
        gi.type = mujoco.mjtGeom.mjGEOM_BOX
        gi.size = np.array(ind_half)
        gi.contype = 0
        gi.conaffinity = 4
        gi.mass = 0.002
        gi.rgba = np.array([0.9, 0.9, 0.9, 1.0])
        housing = board.add_geom()  # visual only: the slide's limits are the hard stops
        housing.name = "button_housing"
        housing.type = mujoco.mjtGeom.mjGEOM_BOX
        housing.size = np.array([0.014, 0.014, 0.003])
        housing.pos = np.array(self._local(BUTTON_XY, 0.003))
        housing.contype = housing.conaffinity = 0
        housing.rgba = np.array([0.2, 0.2, 0.2, 1.0])

    def _build_key(self, spec: mujoco.MjSpec, p: dict[str, float]) -> None:
        key = spec.worldbody.add_body()
        key.name = "key"
        key.add_freejoint()
        parts = (
            (
                "key_blade",
                mujoco.mjtGeom.mjGEOM_BOX,
                (BLADE[0] / 2, BLADE[1] / 2, BLADE[2] / 2),
                BLADE[2] / 2,
                0.6,
            ),
            (
                "key_neck",
                mujoco.mjtGeom.mjGEOM_CYLINDER,
                (NECK_RADIUS, NECK_LEN / 2, 0.0),
                BLADE[2] + NECK_LEN / 2,
                0.1,
            ),
            (
                "key_bow",
                mujoco.mjtGeom.mjGEOM_BOX,
                (BOW[0] / 2, BOW[1] / 2, BOW[2] / 2),
                BLADE[2] + NECK_LEN + BOW[2] / 2,
                0.3,
            ),
        )
        for name, gtype, size, z, share in parts:
            g = key.add_geom()
            g.name = name
            g.type = gtype
            g.size = np.array(size)
            g.pos = np.array([0.0, 0.0, z])
            g.mass = p["key_mass"] * share
            g.friction = np.array([p["friction"], 0.005, 0.0001])
            g.condim = 4
            g.contype = ENV_CONTYPE
            g.conaffinity = ENV_CONAFFINITY
            g.solref = np.array(CONTACT_SOLREF)
            # a light key welded to the heavy arm: MuJoCo's default impedance would let its
            # contacts yield by millimetres (the blade would turn through the faceplate's walls);
            # a near-hard impedance, dominating the mix (also with the soft finger pads), does not
            g.solmix = 20.0
            g.solimp = np.array(KEY_SOLIMP)
            g.rgba = np.array([0.75, 0.75, 0.8, 1.0])

    # --- taught objects and the initial state ----------------------------------------------------
    @staticmethod
    def _tcp(xy: tuple[float, float], z: float) -> tuple[float, ...]:
        return pose_col_major(R_DOWN, np.array([xy[0], xy[1], BOARD_TOP_Z + z]))

    def objects(self, p: dict[str, float]) -> list[SceneObjectPose]:
        key_props = {"width": BOW[1], "grasp_from_tip": GRASP_FROM_TIP}
        lock_props = {
            "depth": FACE_BOTTOM_Z + FACE_THICK - CYL_FLOOR_Z,
            "angle_range": [-math.pi / 2, math.pi / 2],
        }
        approach_z = FACE_BOTTOM_Z + FACE_THICK + LOCK_APPROACH_M + GRASP_FROM_TIP
        return [
            SceneObjectPose("key", self._tcp(KEY_XY, GRASP_FROM_TIP), key_props),
            SceneObjectPose("key_storage", self._tcp(KEY_XY, GRASP_FROM_TIP), {"depth": STORAGE_DEPTH}),
            SceneObjectPose("lock", self._tcp(LOCK_XY, CYL_FLOOR_Z + GRASP_FROM_TIP), lock_props),
            SceneObjectPose("lock_approach", self._tcp(LOCK_XY, approach_z)),
            SceneObjectPose(
                "button",
                self._tcp(BUTTON_XY, CAP_TOP_Z),
                {"travel_max": p["button_travel_max"], "press_travel": p["button_press_travel"]},
            ),
        ]

    def initial(self, p: dict[str, float]) -> InitialState:
        q = ik_down(*START_XYZ)
        return InitialState(q=q, gripper_width_m=0.08, grasped=None)

    def place(
        self, model: mujoco.MjModel, data: mujoco.MjData, p: dict[str, float], rng: np.random.Generator
    ) -> dict[str, Any]:
        m = p["offset_xy_max"]
        off = rng.uniform(-m, m, size=2) if m > 0 else np.zeros(2)
        model.body_pos[model.body("board").id] = [BOARD_XY[0] + off[0], BOARD_XY[1] + off[1], 0.0]
        key = model.body("key").id
        for gid in range(model.ngeom):
            if model.geom(gid).name.startswith(FRICTION_GEOMS):
                model.geom_friction[gid, 0] = p["friction"]
        hinge = model.joint("lock_hinge").id
        model.dof_frictionloss[model.jnt_dofadr[hinge]] = p["lock_friction"]
        model.jnt_stiffness[hinge] = p["lock_spring"]
        slide = model.joint("button_slide").id
        k = p["button_stiffness"]
        model.jnt_stiffness[slide] = k
        model.qpos_spring[model.jnt_qposadr[slide]] = p["button_preload"] / k
        weld = model.equality("grasp_key").id
        model.eq_solref[weld] = WELD_SOLREF
        model.eq_solimp[weld] = WELD_SOLIMP
        adr = model.jnt_qposadr[model.body_jntadr[key]]
        data.qpos[adr : adr + 3] = [KEY_XY[0] + off[0], KEY_XY[1] + off[1], BOARD_TOP_Z]
        data.qpos[adr + 3 : adr + 7] = quat_z(0.0)
        self._press_travel = p["button_press_travel"]
        return {"board_offset_xy": [float(off[0]), float(off[1])]}

    # --- physical outcome ------------------------------------------------------------------------
    def metrics(self, model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, float]:
        key = model.body("key").id
        R = data.xmat[key].reshape(3, 3)
        tip = data.xpos[key]  # the key frame's origin is the blade tip's centre
        board = data.xpos[model.body("board").id]
        lock_xy = board[:2] + np.array(LOCK_XY) - np.array(BOARD_XY)
        key_xy = board[:2] + np.array(KEY_XY) - np.array(BOARD_XY)
        face_top = BOARD_TOP_Z + FACE_BOTTOM_Z + FACE_THICK
        in_lock = float(np.linalg.norm(tip[:2] - lock_xy)) < 0.004
        in_storage = float(np.linalg.norm(tip[:2] - key_xy)) < 0.006 and tip[2] < BOARD_TOP_Z + STORAGE_DEPTH
        hinge = model.joint("lock_hinge").id
        slide = model.joint("button_slide").id
        ind = model.joint("button_indicator_slide").id
        travel = -float(data.qpos[model.jnt_qposadr[slide]])
        dragged = -float(data.qpos[model.jnt_qposadr[ind]])
        max_travel = dragged + INDICATOR_GAP if dragged > 1e-5 else max(0.0, travel)
        press = model.jnt_range[slide][0]  # −travel_max
        eq = model.equality("grasp_key").id
        return {
            "key_depth": max(0.0, float(face_top - tip[2])) if in_lock else 0.0,
            "key_full_depth": float(face_top - BOARD_TOP_Z - CYL_FLOOR_Z),
            "key_lateral_error": float(np.linalg.norm(tip[:2] - lock_xy)),
            "key_tilt": float(math.acos(max(-1.0, min(1.0, R[2, 2])))),
            "key_in_storage": 1.0 if in_storage else 0.0,
            "key_grasped": 1.0 if data.eq_active[eq] else 0.0,
            "lock_angle": float(data.qpos[model.jnt_qposadr[hinge]]),
            "button_travel": max(0.0, travel),
            "button_max_travel": max_travel,
            "button_travel_max": -float(press),
            "button_pressed": 1.0 if max_travel >= self._press_travel else 0.0,
        }
