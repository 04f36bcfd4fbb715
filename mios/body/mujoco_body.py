"""The simulated Panda: a MuJoCo plant behind the Body protocol, behaving like Franka's FCI.

- torque interface with gravity compensated inside the body; joint torque limits
  [87,87,87,87,12,12,12] Nm and a torque-rate limit (1000 Nm/s, as libfranka's rate limiter);
- estimated external torque τ_ext (the constraint and applied generalised forces on the arm:
  contacts, held payloads, pushes) as the real robot's model-based estimate senses it: biased,
  noisy and low-pass filtered (:mod:`mios.body.sensing`, scene parameter ``sensor_noise``);
- a two-finger gripper (move / grasp with force / home / release) with grasp detection; a detected
  grasp holds the object by friction at the grasp force (:mod:`mios.body.grasp`): it can slip,
  turn in the hand and be lost; opening the gripper releases it;
- joint position and velocity limits end in an error with the brakes engaged, never in a
  simulation that runs through them; non-finite torques are refused the same way;
- parametric scenes (see :mod:`mios.body.scenes`), reset with a seed and overrides;
- rest detection and coasting for cheap idle in fast mode (:mod:`mios.body.rest`): ``at_rest``
  and ``coast(n)``.
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np

from mios.body import arm_kernels, rest
from mios.body import grasp as grasp_kernels
from mios.body import sensing as sensing_kernels
from mios.body.gripper import SimGripper
from mios.body.panda_mjcf import BRAKE_PREFIX, DT_S, TCP_SITE, panda_spec
from mios.body.protocol import GripperStatus
from mios.body.scenes import make_scene
from mios.body.scenes.base import all_params, describe_params, resolve_params
from mios.body.sensing import ForceSensing
from mios.control.command import GripperRequest
from mios.errors import BodyError
from mios.jit import entry
from mios.model.assets import ARM_JOINTS
from mios.model.panda import DQ_MAX_RADPS, TAU_MAX_NM
from mios.types import N_JOINTS, Percept, Vec

TAU_RATE_MAX_NMPS = 1000.0
Q_LIMIT_MARGIN_RAD = 0.005


class MujocoBody:
    """A simulated Panda in a scene. Not thread-safe: the core loop's thread owns it."""

    dt_s = DT_S

    def __init__(
        self,
        scene: str = "insertion",
        overrides: dict[str, Any] | None = None,
        seed: int = 0,
        compensate_load: bool = True,
    ) -> None:
        self.compensate_load = compensate_load
        self.scene = make_scene(scene)
        # a scene may watch its mechanisms after every physics step (e.g. how long a pedal is held)
        self._observe = getattr(self.scene, "observe", None)
        self._params = resolve_params(self.scene, overrides)
        self._geometry_key: tuple[float, ...] | None = None
        self._tau_prev = np.zeros(N_JOINTS)
        self._tau_cmd = np.zeros(N_JOINTS)
        self._tau_true = np.zeros(N_JOINTS)
        self._xfrc_tau = np.zeros(N_JOINTS)  # joint torques of an applied wrench (apply_wrench)
        self._scratch = Percept()  # readings taken for the body's own use (reset)
        self.sensing = ForceSensing(DT_S)
        self._error: str | None = None
        self._brakes = False
        self.placement: dict[str, Any] = {}
        self._time_offset = 0.0
        self._rest_steps = 0  # physics steps in a row at rest (mios.body.rest)
        self._tick = 0  # robot time in control periods: physics steps plus coasted periods
        self.seed = seed
        self.reset(seed, overrides)
        self._warm_up_kernels()

    def _warm_up_kernels(self) -> None:
        """Load the limit kernels (numba cache) now, on scratch arrays of the real types, so the
        first control() does not pay for it; the simulation is not touched."""
        grasp_kernels.warm_up()
        sensing_kernels.warm_up()
        rest.warm_up()
        arm_kernels.warm_up()

    # --- scene -----------------------------------------------------------------------------------
    def _compile(self) -> None:
        spec = panda_spec()
        self.scene.build(spec, self._params)
        for name in self.scene.graspable:
            eq = spec.add_equality()
            eq.name = f"grasp_{name}"
            eq.type = mujoco.mjtEq.mjEQ_WELD
            eq.objtype = mujoco.mjtObj.mjOBJ_BODY
            eq.name1 = "panda_hand"
            eq.name2 = name
            eq.active = False
        try:
            self.model = spec.compile()
        except Exception as exc:
            raise BodyError(f"scene {self.scene.name!r} does not compile: {exc}") from exc
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._qadr = np.array([m.jnt_qposadr[m.joint(j).id] for j in ARM_JOINTS])
        self._dadr = np.array([m.jnt_dofadr[m.joint(j).id] for j in ARM_JOINTS])
        if not (np.all(self._qadr == self._qadr[0] + np.arange(7)) and np.all(self._dadr == np.arange(7))):
            raise BodyError("the arm joints are expected first and contiguous in the MuJoCo model")
        self._q_min = m.jnt_range[[m.joint(j).id for j in ARM_JOINTS], 0].copy()
        self._q_max = m.jnt_range[[m.joint(j).id for j in ARM_JOINTS], 1].copy()
        self._q_lo = self._q_min + Q_LIMIT_MARGIN_RAD
        self._q_hi = self._q_max - Q_LIMIT_MARGIN_RAD
        self._brake_eq = np.array([m.equality(BRAKE_PREFIX + j).id for j in ARM_JOINTS])
        self._site = m.site(TCP_SITE).id
        # views of this data's arm rows for the kernels (MuJoCo's arrays live as long as the data)
        a, d = int(self._qadr[0]), self.data
        self._qpos_arm, self._qvel_arm = d.qpos[a : a + N_JOINTS], d.qvel[:N_JOINTS]
        self._qfrc_c_arm, self._qfrc_a_arm = d.qfrc_constraint[:N_JOINTS], d.qfrc_applied[:N_JOINTS]
        self._ctrl_arm = d.ctrl[:N_JOINTS]
        self._qacc, self._qvel = d.qacc, d.qvel  # whole rows, for the after-step checks
        # the three arm kernels' entry points for exactly these buffers (mios.jit: no per-call
        # type dispatch); the percept arrays are bound by type, from the body's scratch percept
        p = self._scratch
        self._k_read_arm = entry(
            arm_kernels.read_arm, self._qpos_arm, self._qvel_arm, self._qfrc_c_arm, self._qfrc_a_arm,
            self._xfrc_tau, False, False, self._tau_cmd, p.q, p.dq, p.tau_J, self._tau_true,
        )  # fmt: skip
        self._k_command_arm = entry(
            arm_kernels.command_arm, self._tau_cmd, self._tau_prev, TAU_RATE_MAX_NMPS * DT_S, TAU_MAX_NM,
            False, self._tau_cmd, self._ctrl_arm,
        )  # fmt: skip
        self._k_after_step = entry(
            arm_kernels.after_step, True, self._qpos_arm, self._qvel_arm, self._q_lo, self._q_hi,
            DQ_MAX_RADPS, self._qacc, self._qvel, rest.REST_SPEED,
        )  # fmt: skip
        self.gripper_sim = SimGripper(m, self.data, self.scene.graspable)
        self.gripper_sim.compensate_load = self.compensate_load
        self._xfrc_body = -1

    def reset(self, seed: int | None = None, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
        """Put the scene back to its initial state (new random placement from ``seed``)."""
        if overrides is not None:
            self._params = resolve_params(self.scene, {**overrides})
        if seed is not None:
            self.seed = int(seed)
        # robot time stays monotonic across resets (INTERFACES.md: `time` is monotonic)
        self._time_offset += float(self.data.time) if hasattr(self, "data") else 0.0
        key = tuple(self._params[k] for k, s in all_params(self.scene).items() if s.geometry)
        if key != self._geometry_key:
            self._compile()
            self._geometry_key = key
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        rng = np.random.default_rng(self.seed)
        self.placement = self.scene.place(m, d, self._params, rng)
        init = self.scene.initial(self._params)
        d.qpos[self._qadr] = init.q
        self.gripper_sim.reset(
            init.gripper_width_m,
            init.grasped,
            init.grasp_force_N,
            pad_groove_rad=math.radians(self._params["pad_groove_deg"]),
        )
        self._error = None
        self._brakes = False
        d.eq_active[self._brake_eq] = 0
        self._tau_prev[:] = 0.0
        self._tau_cmd[:] = 0.0
        d.ctrl[:N_JOINTS] = 0.0
        self._rest_steps = 0
        mujoco.mj_forward(m, d)
        jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jacp, jacr, self._site)
        self._read_arm(self._scratch)  # the true external torque at the start, for the sensor bias
        self.sensing.reset(
            self._params["sensor_noise"], self.seed, np.vstack([jacp, jacr])[:, :N_JOINTS], self._tau_true
        )
        return self.scene_info()

    def scene_info(self) -> dict[str, Any]:
        return {
            "scene": self.scene.name,
            "seed": self.seed,
            "parameters": describe_params(self.scene, self._params),
            "placement": self.placement,
            "objects": {
                o.name: {"O_T_OB": list(o.O_T_OB), **o.properties} for o in self.scene.objects(self._params)
            },
        }

    def scene_metrics(self) -> dict[str, float]:
        """The scene's physical measurements, and the grasp's: whether an object is held, whether
        one slid out of the fingers, its slip in the hand."""
        out = dict(self.scene.metrics(self.model, self.data))
        g = self.gripper_sim
        out["object_grasped"] = 1.0 if g.grasped is not None else 0.0
        out["object_lost"] = 1.0 if g.lost_object else 0.0
        if g.grasped is not None:
            out.update(g.slip)
        return out

    def scene_physics(self) -> dict[str, Any] | None:
        """The scene's own verdict (``context.physics`` of a TaskResult): its measurements and
        ``success``, or None where the scene cannot judge."""
        judge = getattr(self.scene, "physics", None)
        if judge is None:
            return None
        metrics = self.scene_metrics()
        verdict = judge(self._params, metrics)
        if verdict is None:
            return None
        return {**metrics, "success": bool(verdict)}

    @property
    def params(self) -> dict[str, float]:
        return dict(self._params)

    # --- Body protocol ---------------------------------------------------------------------------
    @property
    def error(self) -> str | None:
        return self._error

    def _read_arm(self, p: Percept) -> None:
        """q, dq, τ_J into ``p`` and the true external torque: contacts and payload (constraint
        forces, minus the brakes' own holding torque) plus forces applied from outside."""
        self._k_read_arm(
            self._qpos_arm, self._qvel_arm, self._qfrc_c_arm, self._qfrc_a_arm, self._xfrc_tau,
            self._xfrc_body >= 0, self._brakes, self._tau_cmd, p.q, p.dq, p.tau_J, self._tau_true,
        )  # fmt: skip

    def read(self, p: Percept) -> None:
        self._read(p, at_rest=False)

    def read_at_rest(self, p: Percept) -> None:
        """``read`` while coasting: the same fields, the sensor noise sampled at rest."""
        self._read(p, at_rest=True)

    def _read(self, p: Percept, at_rest: bool) -> None:
        p.time_s = self._time_offset + self.data.time
        p.tick = self._tick
        p.period_s = DT_S
        self._read_arm(p)
        if at_rest:
            self.sensing.sample_at_rest(self._tau_true, p.tau_ext)
        else:
            self.sensing.step(self._tau_true, p.tau_ext)
        p.gripper_width_m = self.gripper_sim.width()
        p.gripper_grasped = self.gripper_sim.grasped is not None
        p.body_error = self._error
        p.brakes_locked = self._brakes

    def control(self, tau_d: Vec) -> None:
        d = self.data
        stopped = self._error is not None or self._brakes
        rate = TAU_RATE_MAX_NMPS * DT_S
        if not self._k_command_arm(
            tau_d, self._tau_prev, rate, TAU_MAX_NM, stopped, self._tau_cmd, self._ctrl_arm
        ):
            self._fault("non-finite joint torque command refused")
        self.gripper_sim.step()
        mujoco.mj_step(self.model, d)
        self._tick += 1
        if self._observe is not None:
            self._observe(self.model, d)
        check = self._error is None
        after = self._k_after_step(
            check, self._qpos_arm, self._qvel_arm, self._q_lo, self._q_hi, DQ_MAX_RADPS, self._qacc,
            self._qvel, rest.REST_SPEED,
        )  # fmt: skip
        below = after & 1
        if after > 1 or after < 0:  # a limit code (only computed while there is no error yet)
            self._limit_fault((after - below) // 2)
        if below and self._xfrc_body < 0 and not self.gripper_sim.busy:
            self._rest_steps += 1
        else:
            self._rest_steps = 0

    # --- coasting (fast mode, idle, scene at rest: mios.body.rest) --------------------------------
    @property
    def at_rest(self) -> bool:
        """Every velocity has stayed below ``REST_SPEED`` for ``REST_STEPS`` physics steps, with no
        gripper request and no applied wrench: the state is a fixed point of the physics."""
        return self._rest_steps >= rest.REST_STEPS and self._xfrc_body < 0 and not self.gripper_sim.busy

    def coast(self, periods: int) -> None:
        """Advance robot time by ``periods`` control periods without a physics step (only while
        ``at_rest``; the caller checks). MuJoCo's state is untouched except its clock, so scene
        observers that time a held state (a pedal) see the time pass; ``read_at_rest`` reads it."""
        if periods <= 0:
            return
        if not self.at_rest:
            raise BodyError("coast() called while the scene is not at rest")
        d = self.data
        d.time += periods * DT_S
        self._tick += periods
        if self._observe is not None:
            self._observe(self.model, d)

    def _limit_fault(self, code: int) -> None:
        """The fault for a nonzero ``joint_limit_code``."""
        d, a = self.data, int(self._qadr[0])
        if code == -1:
            self._fault("simulation diverged")
        elif code < 100:
            self._fault(f"joint_position_limits_violation: joint {code} at {d.qpos[a + code - 1]:.4f} rad")
        else:
            j = code - 101
            self._fault(f"joint_velocity_limits_violation: joint {j + 1} at {d.qvel[j]:.3f} rad/s")

    def _fault(self, reason: str) -> None:
        self._error = reason
        self._brakes = True
        self._engage_brakes()

    def _engage_brakes(self) -> None:
        m, d = self.model, self.data
        for i, eq in enumerate(self._brake_eq):
            m.eq_data[eq, :] = 0.0
            m.eq_data[eq, 0] = d.qpos[self._qadr[i]]
        d.qvel[self._dadr] = 0.0
        d.eq_active[self._brake_eq] = 1

    def lock_brakes(self) -> None:
        if not self._brakes:
            self._brakes = True
            self._engage_brakes()

    def unlock_brakes(self) -> None:
        if self._error is not None:
            raise BodyError(f"cannot unlock the brakes while in error ({self._error}); clear the error first")
        self._brakes = False
        self._rest_steps = 0
        self.data.eq_active[self._brake_eq] = 0

    def clear_error(self) -> None:
        """Leave the error state; the arm stays braked until the brakes are unlocked."""
        if self._error is not None:
            self._error = None
            self._brakes = True

    def gripper(self, request: GripperRequest) -> None:
        self.gripper_sim.start(request)

    def gripper_status(self) -> GripperStatus:
        return self.gripper_sim.status()

    # --- simulation-only helpers -----------------------------------------------------------------
    def apply_wrench(self, body: str, O_F_N: Vec | None) -> None:
        """Apply an external wrench [F (N), M (Nm)] at ``body``'s origin, base frame (None clears).

        The projected joint torque is part of τ_ext, as a real push would be.
        """
        m, d = self.model, self.data
        d.xfrc_applied[:] = 0.0
        self._xfrc_body = -1
        self._rest_steps = 0
        if O_F_N is None:
            return
        bid = m.body(body).id
        d.xfrc_applied[bid] = O_F_N
        self._xfrc_body = bid
        jacp = np.zeros((3, m.nv))
        jacr = np.zeros((3, m.nv))
        mujoco.mj_forward(m, d)
        mujoco.mj_jacBody(m, d, jacp, jacr, bid)
        # xfrc torque acts about the body's CoM in MuJoCo; use the CoM Jacobian
        mujoco.mj_jac(m, d, jacp, jacr, d.xipos[bid], bid)
        self._xfrc_tau[:] = (jacp.T @ O_F_N[:3] + jacr.T @ O_F_N[3:])[:N_JOINTS]  # in place: a bound buffer

    def tcp_pose(self) -> Vec:
        """The TCP pose as the simulator sees it (4,4): for checking the model against the plant."""
        T = np.eye(4)
        T[:3, :3] = self.data.site_xmat[self._site].reshape(3, 3)
        T[:3, 3] = self.data.site_xpos[self._site]
        return T
