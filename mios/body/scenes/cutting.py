"""The `cutting` scene: a knife held in the gripper above a soft cutting board (thesis §3.1.1.2).

The board is a box on the table whose contact is compliant (``board_softness`` = MuJoCo's contact
time constant: the knife's edge sinks millimetres into it under a few newtons, as into carton or
cloth), with low friction along the cut. The knife is a thin blade (along base x, the cutting
direction) held at its spine: the scene marks the grip with the site ``knife_grip`` so the body
starts in the hand, welded, like the insertion scene's peg.

Each reset moves the board by a random offset up to ``offset_xy_max`` laterally and up to
``offset_z_max`` in height (the thesis's e_x,y,z), while the taught poses stay where they were taught.

Taught objects (TCP poses, gripper pointing down): `cut_approach` (the edge 20 mm above the
board's nominal top at the start of the cut), `cut_surface` (the edge on the nominal top at the
start), `cut_goal` (the edge on the nominal top, ``cut_length`` further along +x), `cut_retract`
(50 mm above `cut_goal`).
"""

from __future__ import annotations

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
)

BOARD_XY = (0.5, 0.0)
BOARD_HALF = (0.10, 0.08, 0.01)
BOARD_TOP_Z = 2 * BOARD_HALF[2]
BLADE_HALF = (0.03, 0.001, 0.02)  # knife blade: length along x, thickness, height
GRIP_BELOW_SPINE = 0.008  # the TCP is this far below the blade's spine
EDGE_FROM_TCP = 2 * BLADE_HALF[2] - GRIP_BELOW_SPINE
START_X = BOARD_XY[0] - 0.06
APPROACH_M = 0.02
RETRACT_M = 0.05


class CuttingScene:
    name = "cutting"
    graspable = ("knife",)
    params: ClassVar[dict[str, ParamSpec]] = {
        "board_softness": ParamSpec(0.03, 0.005, 0.2, "s", doc="contact time constant: larger = softer"),
        "board_friction": ParamSpec(0.2, 0.02, 1.0, "1"),
        "cut_length": ParamSpec(0.1, 0.02, 0.14, "m"),
        "offset_xy_max": ParamSpec(0.002, 0.0, 0.01, "m"),
        "offset_z_max": ParamSpec(0.002, 0.0, 0.01, "m"),
        "knife_mass": ParamSpec(0.05, 0.01, 0.3, "kg", geometry=True),
    }

    def build(self, spec: mujoco.MjSpec, p: dict[str, float]) -> None:
        add_table(spec)
        board = spec.worldbody.add_body()
        board.name = "cutting_board"
        board.pos = np.array([BOARD_XY[0], BOARD_XY[1], 0.0])
        g = add_box(board, "cutting_board", BOARD_HALF, (0.0, 0.0, BOARD_HALF[2]))
        g.solimp = np.array([0.5, 0.95, 0.01, 0.5, 2.0])  # the impedance grows over 10 mm of depth
        g.rgba = np.array([0.75, 0.65, 0.45, 1.0])
        knife = spec.worldbody.add_body()
        knife.name = "knife"
        knife.add_freejoint()
        blade = knife.add_geom()
        blade.name = "knife_blade"
        blade.type = mujoco.mjtGeom.mjGEOM_BOX
        blade.size = np.array(BLADE_HALF)
        blade.mass = p["knife_mass"]
        blade.condim = 4
        blade.contype = ENV_CONTYPE
        blade.conaffinity = ENV_CONAFFINITY
        blade.rgba = np.array([0.8, 0.8, 0.85, 1.0])
        grip = knife.add_site()
        grip.name = "knife_grip"
        grip.pos = np.array([0.0, 0.0, BLADE_HALF[2] - GRIP_BELOW_SPINE])
        grip.quat = np.array([0.0, 1.0, 0.0, 0.0])  # TCP frame: z down into the blade, x along it

    def _tcp(self, x: float, edge_z: float) -> tuple[float, ...]:
        return pose_col_major(R_DOWN, np.array([x, BOARD_XY[1], edge_z + EDGE_FROM_TCP]))

    def objects(self, p: dict[str, float]) -> list[SceneObjectPose]:
        x_goal = START_X + p["cut_length"]
        props = {"normal": [0.0, 0.0, 1.0], "length": p["cut_length"]}
        return [
            SceneObjectPose("cut_approach", self._tcp(START_X, BOARD_TOP_Z + APPROACH_M)),
            SceneObjectPose("cut_surface", self._tcp(START_X, BOARD_TOP_Z), props),
            SceneObjectPose("cut_goal", self._tcp(x_goal, BOARD_TOP_Z)),
            SceneObjectPose("cut_retract", self._tcp(x_goal, BOARD_TOP_Z + RETRACT_M)),
        ]

    def initial(self, p: dict[str, float]) -> InitialState:
        z = BOARD_TOP_Z + APPROACH_M + EDGE_FROM_TCP + 0.06
        return InitialState(
            q=ik_down(START_X, BOARD_XY[1], round(z, 6)), gripper_width_m=0.002, grasped="knife"
        )

    def place(
        self, model: mujoco.MjModel, data: mujoco.MjData, p: dict[str, float], rng: np.random.Generator
    ) -> dict[str, Any]:
        m_xy, m_z = p["offset_xy_max"], p["offset_z_max"]
        off = rng.uniform(-m_xy, m_xy, size=2) if m_xy > 0 else np.zeros(2)
        dz = float(rng.uniform(-m_z, m_z)) if m_z > 0 else 0.0
        model.body_pos[model.body("cutting_board").id] = [BOARD_XY[0] + off[0], BOARD_XY[1] + off[1], dz]
        g = model.geom("cutting_board").id
        model.geom_solref[g] = [p["board_softness"], 1.0]
        model.geom_friction[g, 0] = p["board_friction"]
        model.geom_friction[model.geom("knife_blade").id, 0] = p["board_friction"]
        return {"board_offset_xyz": [float(off[0]), float(off[1]), dz]}

    def metrics(self, model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, float]:
        board, blade = model.geom("cutting_board").id, model.geom("knife_blade").id
        top = float(data.geom_xpos[board][2] + BOARD_HALF[2])
        R = data.geom_xmat[blade].reshape(3, 3)
        c = data.geom_xpos[blade]
        edge = c - R[:, 2] * BLADE_HALF[2]  # centre of the cutting edge
        force = 0.0
        f6 = np.zeros(6)
        for i in range(data.ncon):
            con = data.contact[i]
            if {int(con.geom[0]), int(con.geom[1])} == {board, blade}:
                mujoco.mj_contactForce(model, data, i, f6)
                force += float(f6[0])
        return {
            "knife_edge_x": float(edge[0]),
            "knife_edge_y": float(edge[1]),
            "knife_depth": max(0.0, top - float(edge[2])),
            "knife_contact_force_N": force,
            "board_top_z": top,
            "knife_grasped": 1.0 if data.eq_active[model.equality("grasp_knife").id] else 0.0,
        }
