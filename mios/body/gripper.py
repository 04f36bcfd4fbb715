"""The simulated Franka Hand: width servo, speed-limited motion, force-limited grasp, detection.

Finger 1 is driven by a position servo; the URDF's mimic equality couples finger 2. A grasp
closes at the requested speed and squeezes with the requested force; it succeeds when the fingers
stall on an object within [width - ε_inner, width + ε_outer]. A successful grasp of a graspable
body holds it with friction at the grasp force (:mod:`mios.body.grasp`): a stiff weld between hand
and object whose set-point slips when the load exceeds what friction at that force can carry, so
the object can slide, turn in the hand or fall out (then the fingers close on nothing and the
grasp is lost); opening the gripper releases it. The fingertips are flat pads (the Franka Hand's
own) or pads with a V-groove (``pad_groove_rad``, set from the scene parameter ``pad_groove_deg``),
which seat a round part on two lines per pad (:func:`mios.body.grasp.groove_contact`).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from mios.body import grasp as gk
from mios.body.panda_mjcf import GRIPPER_ACTUATOR, GRIPPER_FORCE_MAX_N
from mios.body.protocol import GripperStatus
from mios.body.scenes.base import ENV_CONAFFINITY, HELD_CONAFFINITY
from mios.control.command import GripperRequest
from mios.errors import ValidationError
from mios.jit import entry
from mios.model.assets import FINGER_JOINTS

WIDTH_MAX_M = 0.08
SPEED_MAX_MPS = 0.1
STALL_SPEED_MPS = 0.002
STALL_CYCLES = 30
FINGER_COUPLING_SOLREF = (0.004, 1.0)


class SimGripper:
    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, graspable: tuple[str, ...]) -> None:
        self.m, self.d = model, data
        self._act = model.actuator(GRIPPER_ACTUATOR).id
        j1, j2 = (model.joint(n).id for n in FINGER_JOINTS)
        self._q = (model.jnt_qposadr[j1], model.jnt_qposadr[j2])
        self._v = (model.jnt_dofadr[j1], model.jnt_dofadr[j2])
        # the finger rows, read every cycle: a view of this data's qpos (MuJoCo's arrays live as
        # long as the data; each ``data.qpos`` access builds a new array object, ~0.3 µs)
        self._qpos, self._qvel, self._ctrl = data.qpos, data.qvel, data.ctrl
        self._qij = (int(self._q[0]), int(self._q[1]))
        self._vij = (int(self._v[0]), int(self._v[1]))
        self._act_i = int(self._act)
        self._dt_s = float(model.opt.timestep)
        self._finger_bodies = {model.body("panda_leftfinger").id, model.body("panda_rightfinger").id}
        self._hand = model.body("panda_hand").id
        self._stiffen_finger_coupling()
        self._objects = {model.body(n).id: n for n in graspable}
        self._welds = {n: model.equality(f"grasp_{n}").id for n in graspable}
        self.compensate_load = True
        self.grasped: str | None = None
        self.grasp_force_N = 0.0
        self.friction = gk.GRASP_FRICTION
        #: the included angle of a V-groove in the fingertip pads (rad; π: the Franka Hand's flat
        #: pads). Scene parameter ``pad_groove_deg``; it shapes the hold of round parts only.
        self.pad_groove_rad = math.pi
        self._tcp = model.body("panda_hand_tcp").id
        self._blk = np.zeros(gk.block_size(model.neq))
        self._prm = self._blk[: gk.P_SIZE]
        self._st = self._blk[gk.OFF_ST : gk.OFF_ST + gk.S_SIZE]
        self._tcp_h = self._blk[gk.OFF_TCP : gk.OFF_TCP + 3]
        rows = {int(mujoco.mjtEq.mjEQ_CONNECT): 3, int(mujoco.mjtEq.mjEQ_WELD): 6}
        for e in range(model.neq):  # constraint rows of each equality (joint, tendon: 1)
            self._blk[gk.OFF_ROWS + e] = rows.get(int(model.eq_type[e]), 1)
        self._held: int | None = None  # the held object's body
        # views into MuJoCo's arrays that stay valid for the model's life (not the efc arena)
        self._views = (data.eq_active, data.xpos, data.xmat, model.eq_data)
        # efc_force is re-fetched each cycle (its size changes with the contacts), same type
        self._k_slip = entry(gk.slip_step, data.efc_force, *self._views, self._blk)
        self._req: GripperRequest | None = None
        self._target = 0.0  # servo set-point per finger, m
        self._goal = 0.0
        self._stall = 0
        self.lost_object = False  # an object slid out of the fingers since the last reset/grasp
        self.last_action: str | None = None
        self.last_success: bool | None = None

    def _stiffen_finger_coupling(self) -> None:
        """The hand's rack couples the fingers rigidly: make the URDF mimic's joint equality stiff.

        With MuJoCo's default (soft) equality an object off the hand's centre is grasped with the
        fingers millimetres apart from each other's mirror image, and the object ends up off-centre.
        """
        m = self.m
        j1, j2 = (m.joint(n).id for n in FINGER_JOINTS)
        for eq in range(m.neq):
            if m.eq_type[eq] == mujoco.mjtEq.mjEQ_JOINT and {int(m.eq_obj1id[eq]), int(m.eq_obj2id[eq])} == {
                j1,
                j2,
            }:
                m.eq_solref[eq] = FINGER_COUPLING_SOLREF

    def width(self) -> float:
        q, (i, j) = self._qpos, self._qij
        return float(q[i] + q[j])

    def reset(
        self,
        width_m: float,
        grasped: str | None,
        grasp_force_N: float = GRIPPER_FORCE_MAX_N,
        pad_groove_rad: float = math.pi,
    ) -> None:
        self.pad_groove_rad = pad_groove_rad
        half = width_m / 2
        self.d.qpos[self._q[0]] = half
        self.d.qpos[self._q[1]] = half
        self._req = None
        self._target = self._goal = half
        self.d.ctrl[self._act] = half
        self.m.actuator_forcerange[self._act] = [-GRIPPER_FORCE_MAX_N / 2, GRIPPER_FORCE_MAX_N / 2]
        self._release()
        self.lost_object = False
        if grasped is not None:
            self._place_in_hand(grasped)
            self._weld(grasped, grasp_force_N)
            f = min(grasp_force_N, GRIPPER_FORCE_MAX_N) / 2
            self.m.actuator_forcerange[self._act] = [-f, f]

    def _place_in_hand(self, name: str) -> None:
        """Put a free body into the hand for a scene that starts with it grasped.

        A scene marks where the hand holds an object with a site ``<name>_grip`` on the object's
        body: the body is placed so that this site's frame coincides with the TCP frame. Without
        such a site the body is a peg: its axis along the tool z axis, the TCP ``GRIP_FROM_TOP_M``
        below its top face (the insertion scene).
        """
        m, d = self.m, self.d
        mujoco.mj_kinematics(m, d)
        bid = m.body(name).id
        tcp = m.body("panda_hand_tcp").id
        R_tcp = d.xmat[tcp].reshape(3, 3)
        grip = self._grip_site(name)
        if grip is None:
            from mios.body.scenes.insertion import GRIP_FROM_TOP_M

            half_len = float(m.geom_size[m.body_geomadr[bid]][1])
            R = R_tcp
            pos = d.xpos[tcp] + R[:, 2] * (half_len - GRIP_FROM_TOP_M)
        else:
            # body pose = TCP pose · (site pose in the body)⁻¹
            flat = np.zeros(9)
            mujoco.mju_quat2Mat(flat, m.site_quat[grip])
            R = R_tcp @ flat.reshape(3, 3).T
            pos = d.xpos[tcp] - R @ m.site_pos[grip]
        adr = m.jnt_qposadr[m.body_jntadr[bid]]
        d.qpos[adr : adr + 3] = pos
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R).ravel())
        d.qpos[adr + 3 : adr + 7] = quat
        mujoco.mj_kinematics(m, d)

    def _grip_site(self, name: str) -> int | None:
        try:
            sid = int(self.m.site(f"{name}_grip").id)
        except KeyError:
            return None
        return sid if self.m.site_bodyid[sid] == self.m.body(name).id else None

    def _weld(self, name: str, force_N: float) -> None:
        """Hold ``name`` where it is relative to the hand, by friction at ``force_N`` per pad."""
        m, d = self.m, self.d
        bid = m.body(name).id
        eq = self._welds[name]
        R1 = d.xmat[self._hand].reshape(3, 3)
        p_rel = R1.T @ (d.xpos[bid] - d.xpos[self._hand])
        q1, q2, q1inv, qrel = np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(4)
        mujoco.mju_mat2Quat(q1, d.xmat[self._hand])
        mujoco.mju_mat2Quat(q2, d.xmat[bid])
        mujoco.mju_negQuat(q1inv, q1)
        mujoco.mju_mulQuat(qrel, q1inv, q2)
        m.eq_data[eq, :] = 0.0
        m.eq_data[eq, 3:6] = p_rel
        m.eq_data[eq, 6:10] = qrel
        m.eq_data[eq, 10] = 1.0
        d.eq_active[eq] = 1
        self._set_held_contacts(bid, held=True)
        self.grasped = name
        self._start_friction(bid, eq, force_N)

    def _start_friction(self, bid: int, eq: int, force_N: float) -> None:
        """Set up the friction grasp's parameter and state blocks for the object just welded."""
        m, d = self.m, self.d
        R_h = d.xmat[self._hand].reshape(3, 3)
        self._tcp_h[:] = R_h.T @ (d.xpos[self._tcp] - d.xpos[self._hand])
        x0, x1, z0, z1, line = self._patch(bid)
        prm = self._prm
        prm[:] = 0.0
        prm[gk.P_MU], prm[gk.P_FG], prm[gk.P_W] = self.friction, force_N, max(self.width(), 1e-3)
        prm[gk.P_GT], prm[gk.P_GR], prm[gk.P_DT] = gk.SLIP_GAIN_T, gk.SLIP_GAIN_R, m.opt.timestep
        prm[gk.P_X0], prm[gk.P_X1], prm[gk.P_Z0], prm[gk.P_Z1] = x0, x1, z0, z1
        prm[gk.P_LINE] = gk.LINE_CONTACT_WIDTH_M if line else 0.0
        if line:
            groove = gk.groove_contact(0.5 * (x1 - x0), self.pad_groove_rad)
            prm[gk.P_GA], prm[gk.P_GCOS], prm[gk.P_GTAN] = groove
        # the body's load compensation is a fictitious force on the object: the fingers carry it
        prm[gk.P_WEIGHT] = (
            float(m.body_subtreemass[bid]) * -float(m.opt.gravity[2]) if self.compensate_load else 0.0
        )
        prm[gk.P_OBJ], prm[gk.P_HAND], prm[gk.P_EQ], prm[gk.P_TS] = bid, self._hand, eq, m.eq_data[eq, 10]
        self._st[:] = 0.0
        self.grasp_force_N = float(force_N)
        self._held = bid

    def _patch(self, bid: int) -> tuple[float, float, float, float, bool]:
        """The object's extent in the pad plane (grasp frame x, z, relative to the TCP) where it
        lies between the pads, and whether it touches them along a line (a round object)."""
        m, d = self.m, self.d
        R_h = d.xmat[self._hand].reshape(3, 3)
        x0 = z0 = math.inf
        x1 = z1 = -math.inf
        line = True
        for g in range(m.body_geomadr[bid], m.body_geomadr[bid] + m.body_geomnum[bid]):
            R_g = d.geom_xmat[g].reshape(3, 3)
            c, h = m.geom_aabb[g, :3], m.geom_aabb[g, 3:]
            corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h + c
            pts = (R_h.T @ ((R_g @ corners.T).T + d.geom_xpos[g] - d.xpos[self._tcp]).T).T
            gx0, gx1, gz0, gz1 = pts[:, 0].min(), pts[:, 0].max(), pts[:, 2].min(), pts[:, 2].max()
            if (
                gx1 < -gk.PAD_HALF_X_M
                or gx0 > gk.PAD_HALF_X_M
                or gz1 < -gk.PAD_HALF_Z_M
                or gz0 > gk.PAD_HALF_Z_M
            ):
                continue
            x0, x1, z0, z1 = min(x0, gx0), max(x1, gx1), min(z0, gz0), max(z1, gz1)
            round_types = (int(mujoco.mjtGeom.mjGEOM_CYLINDER), int(mujoco.mjtGeom.mjGEOM_CAPSULE))
            round_along_z = int(m.geom_type[g]) in round_types and abs(float((R_h.T @ R_g)[2, 2])) > 0.99
            line = line and round_along_z
        if not math.isfinite(x0):  # nothing between the pads: hold by the body's origin only
            return -1e-3, 1e-3, -1e-3, 1e-3, False
        return float(x0), float(x1), float(z0), float(z1), line

    def _set_held_contacts(self, bid: int, held: bool) -> None:
        start, n = self.m.body_geomadr[bid], self.m.body_geomnum[bid]
        self.m.geom_conaffinity[start : start + n] = HELD_CONAFFINITY if held else ENV_CONAFFINITY
        # a held object is the robot's load: its weight is compensated like Franka's configured
        # load (libfranka setLoad), unless the body was told not to
        self.m.body_gravcomp[bid] = 1.0 if (held and self.compensate_load) else 0.0

    def _release(self) -> None:
        for eq in self._welds.values():
            self.d.eq_active[eq] = 0
        for bid in self._objects:
            self._set_held_contacts(bid, held=False)
        self.grasped = None
        self._held = None
        self.grasp_force_N = 0.0

    def _hold(self) -> None:
        """One cycle of the friction grasp (before the physics step, on the last step's forces)."""
        if self._held is None:
            return
        active, xpos, xmat, eq_data = self._views
        if self._k_slip(self.d.efc_force, active, xpos, xmat, eq_data, self._blk) == gk.LOST:
            self._lose()

    def _lose(self) -> None:
        """The object slid out of the fingers: it falls, the force-controlled fingers close."""
        self._release()
        self.lost_object = True
        self._req = None
        self._goal = self._target = 0.0

    @property
    def slip(self) -> dict[str, float]:
        """The held object's slip in the hand since the grasp: x, z (m, grasp frame), rotation
        (rad), the last normalised load s (≥ 1: slipping) and the load in the grasp frame."""
        st = self._st
        return {
            "slip_x_m": float(st[gk.S_DX]),
            "slip_z_m": float(st[gk.S_DZ]),
            "slip_angle_rad": float(math.sqrt(st[gk.S_RX] ** 2 + st[gk.S_RY] ** 2 + st[gk.S_RZ] ** 2)),
            "grasp_load": float(st[gk.S_LOAD]),
        }

    def start(self, req: GripperRequest) -> None:
        if req.action not in ("move", "grasp", "home", "release"):
            raise ValidationError(
                "action", f"unknown gripper action {req.action!r}", valid=["move", "grasp", "home", "release"]
            )
        width = WIDTH_MAX_M if req.action == "home" else req.width_m
        if req.action == "release":
            width = min(WIDTH_MAX_M, self.width() + 0.02) if req.width_m <= 0 else req.width_m
        if not 0.0 <= width <= WIDTH_MAX_M:
            raise ValidationError(
                "width", f"{width} m is outside the gripper's range", valid=[0.0, WIDTH_MAX_M]
            )
        if not 0.0 < req.speed_mps <= SPEED_MAX_MPS:
            raise ValidationError(
                "speed", f"{req.speed_mps} m/s is out of range", valid=[0.001, SPEED_MAX_MPS]
            )
        if not 0.0 <= req.force_N <= GRIPPER_FORCE_MAX_N:
            raise ValidationError(
                "force", f"{req.force_N} N is out of range", valid=[0.0, GRIPPER_FORCE_MAX_N]
            )
        self._req = req
        self._stall = 0
        if req.action == "grasp":
            self.lost_object = False
            self._goal = max(0.0, width / 2 - 0.006)  # squeeze past the object: force-limited
            self.m.actuator_forcerange[self._act] = [-req.force_N / 2, req.force_N / 2]
        else:
            self._release()
            self._goal = width / 2
            self.m.actuator_forcerange[self._act] = [-GRIPPER_FORCE_MAX_N / 2, GRIPPER_FORCE_MAX_N / 2]
        self._target = self.d.qpos[self._q[0]]

    @property
    def busy(self) -> bool:
        """A move, grasp, home or release is in progress."""
        return self._req is not None

    def step(self) -> None:
        self._hold()
        req = self._req
        if req is not None:
            dmax = req.speed_mps / 2 * self._dt_s
            self._target += min(max(self._goal - self._target, -dmax), dmax)
            qv, (i, j) = self._qvel, self._vij
            v = abs(qv[i]) + abs(qv[j])
            arrived = abs(self._target - self._goal) < 1e-9
            self._stall = self._stall + 1 if v < STALL_SPEED_MPS and (arrived or req.action == "grasp") else 0
            if self._stall >= STALL_CYCLES and (arrived or self._target_blocked()):
                self._finish(req)
        self._ctrl[self._act_i] = self._target

    def _target_blocked(self) -> bool:
        return abs(self._target - self.d.qpos[self._q[0]]) > 0.001

    def _finish(self, req: GripperRequest) -> None:
        w = self.width()
        self._req = None
        self.last_action = req.action
        if req.action == "grasp":
            ok = req.width_m - req.epsilon_inner_m <= w <= req.width_m + req.epsilon_outer_m
            obj = self._between_fingers() if ok else None
            if obj is not None:
                self._weld(obj, req.force_N)
                # the held object no longer touches the fingers: keep them where they closed on
                # it (each at half the width), so the reported width stays the object's width
                self._goal = self._target = w / 2
            self.last_success = ok
            if not ok:  # nothing held: stop squeezing
                self._goal = self._target = self.d.qpos[self._q[0]]
        else:
            self.last_success = abs(w - 2 * self._goal) < 0.002

    def _between_fingers(self) -> str | None:
        touching: dict[int, set[int]] = {}
        d, m = self.d, self.m
        for i in range(d.ncon):
            c = d.contact[i]
            b1, b2 = m.geom_bodyid[c.geom[0]], m.geom_bodyid[c.geom[1]]
            for a, b in ((b1, b2), (b2, b1)):
                if a in self._finger_bodies and b in self._objects:
                    touching.setdefault(b, set()).add(a)
        for bid, fingers in touching.items():
            if len(fingers) == 2:
                return self._objects[bid]
        return None

    def status(self) -> GripperStatus:
        return GripperStatus(
            busy=self._req is not None,
            width_m=self.width(),
            grasped=self.grasped is not None,
            last_action=self.last_action,
            last_success=self.last_success,
        )
