"""The policy set (thesis Alg. 4, appendix A.1): the building blocks of policy approximators.

Re-exports the base class, the ruckig motion generators (:mod:`mios.skills.motion`) and the
wiggles (:mod:`mios.skills.wiggle`), and defines the remaining policies: twist generator, move
until contact, constant wrench, stiffness, gripper action and grasp-force hold.
"""

from __future__ import annotations

import math

import numpy as np

from mios.control.command import CARTESIAN, Command, GripperRequest
from mios.core.percept import Percept
from mios.skills import policy as ch
from mios.skills.geometry import matrix_from_rotvec
from mios.skills.motion import CartesianMotion, JointMotion
from mios.skills.policy import FloatSeq, Policy
from mios.skills.wiggle import LissajousTwist, LissajousWrench

__all__ = [
    "CartesianMotion",
    "ConstantWrench",
    "GraspHold",
    "GripperAction",
    "JointMotion",
    "LissajousTwist",
    "LissajousWrench",
    "MoveUntilContact",
    "Policy",
    "Stiffness",
    "TwistMotion",
]


class TwistMotion(Policy):
    """Twist generator: moves the pose set-point with the twist ``twist`` (6,) [m/s, rad/s], base frame.

    The speed ramps up with ``a_max`` (m/s², applied to the twist's norm) from rest. It integrates
    from the measured pose at ``initialize``; ``max_travel_m`` > 0 ends it after that distance.
    """

    def __init__(
        self,
        twist: FloatSeq,
        a_max: float = 1.0,
        max_travel_m: float = 0.0,
        name: str | None = None,
    ) -> None:
        super().__init__(name)
        tw = tuple(float(x) for x in twist)
        if len(tw) != 6 or not all(math.isfinite(x) for x in tw):
            raise ValueError("twist must be 6 finite numbers")
        if not (a_max > 0.0 and max_travel_m >= 0.0):
            raise ValueError("a_max must be > 0 and max_travel_m >= 0")
        self.twist = tw
        self.a_max = float(a_max)
        self.max_travel_m = float(max_travel_m)
        self.claims = {ch.POSE: ch.ALL_AXES}
        self._speed = math.sqrt(sum(x * x for x in tw[:3])) or math.sqrt(sum(x * x for x in tw[3:]))
        self._T0 = np.eye(4)  # (4,4)
        self._R_off = np.eye(3)
        self._R = np.eye(3)
        self.travel_m = 0.0  # distance along the twist's translation so far
        self._progress = 0.0  # ∫ scale dt, s: the set-point is T0 advanced by twist * progress
        self._t_prev = 0.0
        self._frozen = False

    def initialize(self, p: Percept, t: float) -> None:
        super().initialize(p, t)
        self._T0[...] = p.O_T_EE
        self.travel_m = 0.0
        self._progress = 0.0
        self._t_prev = t
        self._frozen = False

    def _scale(self, t: float) -> float:
        """Fraction of the nominal twist at time t (acceleration ramp from rest)."""
        if self._speed <= 0.0:
            return 1.0
        return min(1.0, self.a_max * (t - self.t_start_s) / self._speed)

    def freeze(self) -> None:
        """Stop advancing the set-point (it stays where it is)."""
        self._frozen = True

    def step(self, p: Percept, t: float, c: Command) -> None:
        c.mode = CARTESIAN
        dt = t - self._t_prev
        self._t_prev = t
        scale = 0.0 if self._frozen else self._scale(t)
        if dt > 0.0:
            self._progress += scale * dt
        tw, s, T0, T = self.twist, self._progress, self._T0, c.O_T_EE_d
        self.travel_m = s * math.sqrt(tw[0] * tw[0] + tw[1] * tw[1] + tw[2] * tw[2])
        T[0, 3] = float(T0[0, 3]) + tw[0] * s
        T[1, 3] = float(T0[1, 3]) + tw[1] * s
        T[2, 3] = float(T0[2, 3]) + tw[2] * s
        if tw[3] != 0.0 or tw[4] != 0.0 or tw[5] != 0.0:
            matrix_from_rotvec(tw[3] * s, tw[4] * s, tw[5] * s, self._R_off)
            np.matmul(self._R_off, T0[:3, :3], out=self._R)
            T[:3, :3] = self._R
        else:
            T[:3, :3] = T0[:3, :3]
        c.O_dP_EE_d[...] = (
            tw[0] * scale,
            tw[1] * scale,
            tw[2] * scale,
            tw[3] * scale,
            tw[4] * scale,
            tw[5] * scale,
        )

    def done(self, p: Percept, t: float) -> bool:
        return self.max_travel_m > 0.0 and self.travel_m >= self.max_travel_m


class MoveUntilContact(TwistMotion):
    """Moves along ``direction`` (base frame) at ``speed_mps`` until f_ext along it exceeds f_contact_N.

    The robot's wrench on the environment O_F_ext points along the motion when it pushes, so contact
    is O_F_ext[:3] · direction > f_contact_N. On contact the set-point stops (``contact`` = True,
    ``done``); after ``max_travel_m`` without contact it stops too (``contact`` stays False).
    """

    def __init__(
        self,
        direction: FloatSeq,
        speed_mps: float,
        f_contact_N: float,
        a_max: float = 0.5,
        max_travel_m: float = 0.2,
        name: str | None = None,
    ) -> None:
        d = np.asarray(direction, dtype=np.float64)
        n = float(np.linalg.norm(d)) if d.shape == (3,) else 0.0
        if not n > 0.0:
            raise ValueError("direction must be a non-zero 3-vector")
        if not (speed_mps > 0.0 and f_contact_N > 0.0 and max_travel_m > 0.0):
            raise ValueError("speed_mps, f_contact_N and max_travel_m must be > 0")
        u = d / n
        super().__init__((*(u * speed_mps), 0.0, 0.0, 0.0), a_max=a_max, max_travel_m=max_travel_m, name=name)
        self.direction = (float(u[0]), float(u[1]), float(u[2]))
        self.f_contact_N = float(f_contact_N)
        self.contact = False

    def initialize(self, p: Percept, t: float) -> None:
        super().initialize(p, t)
        self.contact = False

    def contact_force(self, p: Percept) -> float:
        f, u = p.O_F_ext, self.direction
        return float(f[0]) * u[0] + float(f[1]) * u[1] + float(f[2]) * u[2]

    def step(self, p: Percept, t: float, c: Command) -> None:
        if not self.contact and self.contact_force(p) > self.f_contact_N:
            self.contact = True
            self.freeze()
        if self.travel_m >= self.max_travel_m:
            self.freeze()
        super().step(p, t, c)

    def done(self, p: Percept, t: float) -> bool:
        return self.contact or self.travel_m >= self.max_travel_m


class ConstantWrench(Policy):
    """Adds a constant wrench (6,) [N, Nm] on the environment, base frame.

    Feed-forward (F_ff, superposed on the impedance, eq. 2.5 f_ff) by default; with
    ``force_controlled`` the non-zero axes go under force control and the wrench is F_d.
    """

    def __init__(self, wrench: FloatSeq, force_controlled: bool = False, name: str | None = None) -> None:
        super().__init__(name)
        w = tuple(float(x) for x in wrench)
        if len(w) != 6 or not all(math.isfinite(x) for x in w):
            raise ValueError("wrench must be 6 finite numbers")
        self.wrench = w
        self.force_controlled = force_controlled
        self.axes = tuple(i for i in range(6) if w[i] != 0.0)
        self.claims = (
            {ch.WRENCH_D: self.axes, ch.FORCE_AXES: self.axes}
            if force_controlled
            else {ch.WRENCH_FF: self.axes}
        )

    def configure(self, c: Command) -> None:
        if self.force_controlled:
            for i in self.axes:
                c.force_axes[i] = 1.0

    def step(self, p: Percept, t: float, c: Command) -> None:
        F = c.F_d if self.force_controlled else c.F_ff
        for i in self.axes:
            F[i] += self.wrench[i]


class Stiffness(Policy):
    """Sets the Cartesian stiffness K_x (6,) [N/m, Nm/rad] while the primitive is active."""

    def __init__(self, K_x: FloatSeq, name: str | None = None) -> None:
        super().__init__(name)
        k = tuple(float(x) for x in K_x)
        if len(k) != 6 or not all(math.isfinite(x) and x >= 0.0 for x in k):
            raise ValueError("K_x must be 6 finite numbers >= 0")
        self.K_x = k
        self.claims = {ch.STIFFNESS: ch.ALL_AXES}

    def configure(self, c: Command) -> None:
        c.K_x[...] = self.K_x

    def step(self, p: Percept, t: float, c: Command) -> None:
        return None


class GripperAction(Policy):
    """Issues one gripper request (in C for exactly one cycle) and waits until it took effect.

    Done when: ``grasp`` → the gripper reports grasped; ``move``/``home``/``release`` → the width is
    within ``tolerance_m`` of the target (home/release target = ``width_m``); or after ``timeout_s``.
    """

    def __init__(self, request: GripperRequest, tolerance_m: float = 0.002, timeout_s: float = 3.0) -> None:
        super().__init__(f"gripper_{request.action}")
        if request.action not in ("move", "grasp", "home", "release"):
            raise ValueError(f"unknown gripper action {request.action!r}")
        self.request = request
        self.tolerance_m = float(tolerance_m)
        self.timeout_s = float(timeout_s)
        self.claims = {ch.GRIPPER: ch.ALL_AXES}
        self._issued = False

    def initialize(self, p: Percept, t: float) -> None:
        super().initialize(p, t)
        self._issued = False

    def step(self, p: Percept, t: float, c: Command) -> None:
        if not self._issued:
            c.gripper = self.request
            self._issued = True

    def reached(self, p: Percept) -> bool:
        if self.request.action == "grasp":
            return bool(p.gripper_grasped)
        return abs(p.gripper_width_m - self.request.width_m) <= self.tolerance_m

    def done(self, p: Percept, t: float) -> bool:
        return self._issued and (self.reached(p) or t - self.t_start_s > self.timeout_s)


class GraspHold(Policy):
    """The f_grasp part of the default PA (eq. 3.3): keeps a grasped object grasped.

    If the gripper holds nothing on entry it issues a grasp at ``width_m`` with ``force_N``; a skill
    pairs it with :class:`mios.skills.conditions.ObjectLost` as an error condition.
    """

    def __init__(self, width_m: float, force_N: float, speed_mps: float = 0.05) -> None:
        super().__init__("grasp_hold")
        self.request = GripperRequest("grasp", width_m=width_m, speed_mps=speed_mps, force_N=force_N)
        self.claims = {ch.GRIPPER: ch.ALL_AXES}
        self._pending = False

    def initialize(self, p: Percept, t: float) -> None:
        super().initialize(p, t)
        self._pending = not p.gripper_grasped

    def step(self, p: Percept, t: float, c: Command) -> None:
        if self._pending:
            c.gripper = self.request
            self._pending = False
