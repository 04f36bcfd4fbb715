"""Conditions over Ω and time (thesis §2.1.2): pre-, error and success conditions, transitions.

A condition maps (Ω, t) to [0, 1] (0 = false, 1 = true; ``value``) and to a bool (``check``, which
is what triggers a state switch). Conditions that refer to a start (timeouts, relative depth) are
reset with ``initialize(Ω, t)`` when their state or primitive is entered. Each condition carries a
stable ``code`` and can say why it fired (``reason``), which becomes a skill's error reason.

``check`` is on the 1 kHz path: it reads a few scalars from Ω and allocates no arrays. The common
conditions are compiled (:mod:`mios.skills.kernels`, ``condition_value``): their ``check`` is
the kernel on the condition's block, and a skill checks all of them in one call per cycle.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from mios.core.percept import Percept, Vec
from mios.skills import kernels as sk
from mios.skills import layout as lay
from mios.skills.geometry import rotation_angle_between
from mios.skills.program import Compiled


def _kernel_check(c: Compiled, p: Percept, t: float) -> int:
    return int(sk.condition_check(c.block, p.skill_input, 1.0 if p.gripper_grasped else 0.0, t))


class Condition:
    """Base class. Subclasses implement ``check``; ``value`` defaults to the indicator of ``check``."""

    code = "condition"

    def initialize(self, p: Percept, t: float) -> None:
        """Reset references (start time, start pose) when the owning state is entered."""

    def check(self, p: Percept, t: float) -> bool:
        raise NotImplementedError

    def value(self, p: Percept, t: float) -> float:
        return 1.0 if self.check(p, t) else 0.0

    def reason(self, p: Percept, t: float) -> str:
        return f"{type(self).__name__} is true"


class All(Condition):
    """Conjunction c_1 ∧ … ∧ c_n (an empty conjunction is true)."""

    code = "all"

    def __init__(self, *conditions: Condition) -> None:
        self.conditions: tuple[Condition, ...] = conditions

    def initialize(self, p: Percept, t: float) -> None:
        for c in self.conditions:
            c.initialize(p, t)

    def check(self, p: Percept, t: float) -> bool:
        return all(c.check(p, t) for c in self.conditions)

    def value(self, p: Percept, t: float) -> float:
        return min((c.value(p, t) for c in self.conditions), default=1.0)


class Any(Condition):
    """Disjunction c_1 ∨ … ∨ c_n (an empty disjunction is false)."""

    code = "any"

    def __init__(self, *conditions: Condition) -> None:
        self.conditions: tuple[Condition, ...] = conditions

    def initialize(self, p: Percept, t: float) -> None:
        for c in self.conditions:
            c.initialize(p, t)

    def check(self, p: Percept, t: float) -> bool:
        return any(c.check(p, t) for c in self.conditions)

    def value(self, p: Percept, t: float) -> float:
        return max((c.value(p, t) for c in self.conditions), default=0.0)

    def reason(self, p: Percept, t: float) -> str:
        return "; ".join(c.reason(p, t) for c in self.conditions if c.check(p, t))


class Not(Condition):
    def __init__(self, condition: Condition, code: str = "not") -> None:
        self.condition = condition
        self.code = code

    def initialize(self, p: Percept, t: float) -> None:
        self.condition.initialize(p, t)

    def check(self, p: Percept, t: float) -> bool:
        return not self.condition.check(p, t)

    def value(self, p: Percept, t: float) -> float:
        return 1.0 - self.condition.value(p, t)


class Timeout(Compiled, Condition):
    """t − t_start > duration_s (t_start = time of ``initialize``)."""

    code = "t_max_exceeded"
    OP = lay.CD_TIMEOUT
    SIZE = lay.TO_SIZE

    def __init__(self, duration_s: float) -> None:
        if not duration_s > 0.0:
            raise ValueError("duration_s must be > 0")
        self.duration_s = float(duration_s)
        self._init_block()
        self._pl[lay.TO_DUR] = self.duration_s

    @property
    def t_start_s(self) -> float:
        return float(self._pl[lay.TO_T0S])

    def initialize(self, p: Percept, t: float) -> None:
        self._pl[lay.TO_T0S] = t

    def check(self, p: Percept, t: float) -> bool:
        return _kernel_check(self, p, t) > 0

    def value(self, p: Percept, t: float) -> float:
        return min(1.0, max(0.0, (t - self.t_start_s) / self.duration_s))

    def reason(self, p: Percept, t: float) -> str:
        return f"execution time {t - self.t_start_s:.3f} s exceeded t_max = {self.duration_s:g} s"


class ForceAbove(Compiled, Condition):
    """‖f_ext‖ > threshold_N, or the component along ``direction`` (base frame, unit) if given.

    ``moment=True`` uses the moment part [Nm] instead of the force part [N]; ``absolute=True`` the
    magnitude of the component along ``direction``; ``label`` names the measured quantity in the
    reason.
    """

    code = "force_above"
    OP = lay.CD_FORCE
    SIZE = lay.FA_SIZE
    _below = False

    def __init__(
        self,
        threshold: float,
        direction: Sequence[float] | None = None,
        moment: bool = False,
        code: str | None = None,
        absolute: bool = False,
        label: str | None = None,
    ) -> None:
        self.threshold = float(threshold)
        self.absolute = bool(absolute)
        self.label = label
        self.offset = 3 if moment else 0
        self.unit = "Nm" if moment else "N"
        self.direction: tuple[float, float, float] | None = None
        if direction is not None:
            d = np.asarray(direction, dtype=np.float64)
            n = float(np.linalg.norm(d))
            if d.shape != (3,) or not n > 0.0:
                raise ValueError("direction must be a non-zero 3-vector")
            self.direction = (float(d[0]) / n, float(d[1]) / n, float(d[2]) / n)
        if code is not None:
            self.code = code
        self._init_block()
        pl = self._pl
        pl[lay.FA_THR], pl[lay.FA_OFF], pl[lay.FA_BELOW] = self.threshold, self.offset, float(self._below)
        if self.direction is not None:
            pl[lay.FA_HASDIR] = 1.0
            pl[lay.FA_DIR : lay.FA_DIR + 3] = self.direction
        pl[lay.FA_ABS] = float(self.absolute)

    def measure(self, p: Percept) -> float:
        f = p.O_F_ext
        o = self.offset
        fx, fy, fz = float(f[o]), float(f[o + 1]), float(f[o + 2])
        if self.direction is None:
            return math.sqrt(fx * fx + fy * fy + fz * fz)
        dx, dy, dz = self.direction
        along = fx * dx + fy * dy + fz * dz
        return abs(along) if self.absolute else along

    def check(self, p: Percept, t: float) -> bool:
        return _kernel_check(self, p, t) > 0

    def reason(self, p: Percept, t: float) -> str:
        what = "|f_ext|" if self.direction is None else "f_ext along the contact direction"
        if self.offset:
            what = what.replace("f_ext", "m_ext")
        what = self.label or what
        return f"{what} = {self.measure(p):.2f} {self.unit} > {self.threshold:g} {self.unit}"


class ForceBelow(ForceAbove):
    code = "force_below"
    _below = True

    def reason(self, p: Percept, t: float) -> str:
        return f"force {self.measure(p):.2f} {self.unit} < {self.threshold:g} {self.unit}"


class InsideROI(Compiled, Condition):
    """T_EE ∈ ROI: the end-effector position inside an axis-aligned box in the base frame."""

    code = "inside_roi"
    OP = lay.CD_ROI
    SIZE = lay.RO_SIZE
    _outside = False

    def __init__(self, lo_m: Sequence[float], hi_m: Sequence[float]) -> None:
        lo = tuple(float(x) for x in lo_m)
        hi = tuple(float(x) for x in hi_m)
        if len(lo) != 3 or len(hi) != 3 or any(a > b for a, b in zip(lo, hi, strict=True)):
            raise ValueError("ROI bounds must be two 3-vectors with lo <= hi")
        self.lo_m, self.hi_m = lo, hi
        self._init_block()
        self._pl[lay.RO_LO : lay.RO_LO + 3], self._pl[lay.RO_HI : lay.RO_HI + 3] = lo, hi
        self._pl[lay.RO_OUT] = float(self._outside)

    def check(self, p: Percept, t: float) -> bool:
        return _kernel_check(self, p, t) > 0

    def reason(self, p: Percept, t: float) -> str:
        x, y, z = (float(v) for v in p.O_T_EE[:3, 3])
        inside = all(lo <= v <= hi for lo, v, hi in zip(self.lo_m, (x, y, z), self.hi_m, strict=True))
        state = "inside" if inside else "outside"
        return f"end effector at ({x:.3f}, {y:.3f}, {z:.3f}) m is {state} the ROI {self.lo_m}..{self.hi_m} m"


class OutsideROI(InsideROI):
    code = "roi_left"
    _outside = True


class PoseReached(Compiled, Condition):
    """T_EE ∈ U(T_target): per-axis position tolerances in the target frame and an angle tolerance.

    ``target`` is a (4,4) array. A read-only target (an object pose) is copied into the block
    once; a writeable one is re-read on every check (a skill may update it in place) and is then
    not fused into the skill's condition program.
    """

    code = "pose_reached"
    OP = lay.CD_POSE
    SIZE = lay.PR_SIZE

    def __init__(self, target: Vec, tol_m: Sequence[float] | float, tol_rad: float = math.inf) -> None:
        if target.shape != (4, 4):
            raise ValueError("target must be a (4,4) pose")
        self.target = target
        tol = (float(tol_m),) * 3 if isinstance(tol_m, int | float) else tuple(float(x) for x in tol_m)
        if len(tol) != 3 or any(not x >= 0.0 for x in tol):
            raise ValueError("tol_m must be >= 0 (scalar or 3-vector)")
        self.fusable = not target.flags.writeable
        self._init_block()
        self.tol_m = tol
        self.tol_rad = float(tol_rad)
        self._load_target()

    @property
    def tol_m(self) -> tuple[float, float, float]:
        """Position tolerances (3,) along the target frame's axes (m)."""
        x, y, z = self._pl[lay.PR_TOL : lay.PR_TOL + 3].tolist()
        return (x, y, z)

    @tol_m.setter
    def tol_m(self, tol: Sequence[float]) -> None:
        self._pl[lay.PR_TOL : lay.PR_TOL + 3] = tol

    @property
    def tol_rad(self) -> float:
        """Angle tolerance (rad; inf: orientation not checked)."""
        return float(self._pl[lay.PR_TOLRAD])

    @tol_rad.setter
    def tol_rad(self, tol: float) -> None:
        self._pl[lay.PR_TOLRAD] = tol

    def _load_target(self) -> None:
        self._pl[lay.PR_TARGET : lay.PR_TARGET + 12] = self.target[:3].ravel()

    def error_in_target(self, p: Percept) -> tuple[float, float, float]:
        """EE position relative to the target, in the target frame (m)."""
        x, y, z = p.O_T_EE[:3, 3].tolist()
        (g00, g01, g02, gx), (g10, g11, g12, gy), (g20, g21, g22, gz) = self.target[:3].tolist()
        dx, dy, dz = x - gx, y - gy, z - gz
        return (
            g00 * dx + g10 * dy + g20 * dz,
            g01 * dx + g11 * dy + g21 * dz,
            g02 * dx + g12 * dy + g22 * dz,
        )

    def check(self, p: Percept, t: float) -> bool:
        if self.fusable is False:
            self._load_target()
        return _kernel_check(self, p, t) > 0

    def angle_error(self, p: Percept) -> float:
        return rotation_angle_between(p.O_T_EE[:3, :3], self.target[:3, :3])

    def value(self, p: Percept, t: float) -> float:
        """Graded: 1 inside the tolerance box, falling off linearly to 0 at 10× the tolerance."""
        e = self.error_in_target(p)
        worst = max(abs(x) / max(tol, 1e-9) for x, tol in zip(e, self.tol_m, strict=True))
        return 1.0 if worst <= 1.0 else max(0.0, 1.0 - (worst - 1.0) / 9.0)

    def reason(self, p: Percept, t: float) -> str:
        e = self.error_in_target(p)
        return f"pose error in target frame ({e[0]:.4f}, {e[1]:.4f}, {e[2]:.4f}) m within {self.tol_m} m"


class DepthReached(Compiled, Condition):
    """(p_EE − p_ref) · axis ≥ depth_m: progress along a base-frame unit ``axis`` from ``origin``.

    With ``origin`` None the EE position at ``initialize`` is the origin (relative depth).
    """

    code = "depth_reached"
    OP = lay.CD_DEPTH
    SIZE = lay.DR_SIZE

    def __init__(self, axis: Sequence[float], depth_m: float, origin: Sequence[float] | None = None) -> None:
        a = np.asarray(axis, dtype=np.float64)
        n = float(np.linalg.norm(a))
        if a.shape != (3,) or not n > 0.0:
            raise ValueError("axis must be a non-zero 3-vector")
        self.axis = (float(a[0]) / n, float(a[1]) / n, float(a[2]) / n)
        self.depth_m = float(depth_m)
        self.fixed_origin = origin is not None
        o = (0.0, 0.0, 0.0) if origin is None else tuple(float(x) for x in origin)
        if len(o) != 3:
            raise ValueError("origin must be a 3-vector")
        self.origin_m: tuple[float, ...] = o
        self._init_block()
        self._pl[lay.DR_AXIS : lay.DR_AXIS + 3], self._pl[lay.DR_DEPTH] = self.axis, self.depth_m
        self._pl[lay.DR_ORIGIN : lay.DR_ORIGIN + 3] = o

    def initialize(self, p: Percept, t: float) -> None:
        if not self.fixed_origin:
            self.origin_m = (float(p.O_T_EE[0, 3]), float(p.O_T_EE[1, 3]), float(p.O_T_EE[2, 3]))
            self._pl[lay.DR_ORIGIN : lay.DR_ORIGIN + 3] = self.origin_m

    def depth(self, p: Percept) -> float:
        T, o, a = p.O_T_EE, self.origin_m, self.axis
        return (
            (float(T[0, 3]) - o[0]) * a[0] + (float(T[1, 3]) - o[1]) * a[1] + (float(T[2, 3]) - o[2]) * a[2]
        )

    def check(self, p: Percept, t: float) -> bool:
        return _kernel_check(self, p, t) > 0

    def reason(self, p: Percept, t: float) -> str:
        return f"depth {self.depth(p):.4f} m >= {self.depth_m:g} m"


class TurnReached(Compiled, Condition):
    """|∠_z(R_0ᵀ R_EE) − angle| ≤ tol_rad: the end effector turned by ``angle`` about its own z axis
    (the tool axis) since ``initialize``, measured as atan2 of the z-rotation part of R_0ᵀ R_EE."""

    code = "turned"
    OP = lay.CD_TURN
    SIZE = lay.TR_SIZE

    def __init__(self, angle_rad: float, tol_rad: float) -> None:
        if not (math.isfinite(angle_rad) and tol_rad >= 0.0):
            raise ValueError("angle_rad must be finite and tol_rad >= 0")
        self.angle_rad, self.tol_rad = float(angle_rad), float(tol_rad)
        self._init_block()
        self._pl[lay.TR_R0 : lay.TR_R0 + 9] = np.eye(3).ravel()
        self._pl[lay.TR_ANGLE], self._pl[lay.TR_TOL] = self.angle_rad, self.tol_rad

    def initialize(self, p: Percept, t: float) -> None:
        self._pl[lay.TR_R0 : lay.TR_R0 + 9] = p.O_T_EE[:3, :3].ravel()

    def achieved(self, p: Percept) -> float:
        """The measured turn (rad) about the tool z axis since ``initialize``."""
        Rr = self._pl[lay.TR_R0 : lay.TR_R0 + 9].reshape(3, 3).T @ p.O_T_EE[:3, :3]
        return math.atan2(float(Rr[1, 0] - Rr[0, 1]), float(Rr[0, 0] + Rr[1, 1]))

    def check(self, p: Percept, t: float) -> bool:
        return _kernel_check(self, p, t) > 0

    def reason(self, p: Percept, t: float) -> str:
        return f"measured turn {self.achieved(p):.3f} rad; goal {self.angle_rad:g} ± {self.tol_rad:g} rad"


class Grasped(Compiled, Condition):
    """The gripper reports a grasped object."""

    code = "grasped"
    OP = lay.CD_GRASPED
    SIZE = 0

    def __init__(self) -> None:
        self._init_block()

    def check(self, p: Percept, t: float) -> bool:
        return bool(p.gripper_grasped)

    def reason(self, p: Percept, t: float) -> str:
        return "gripper holds an object" if p.gripper_grasped else "gripper holds no object"


class ObjectLost(Compiled, Condition):
    code = "object_lost"
    OP = lay.CD_LOST
    SIZE = 0

    def __init__(self) -> None:
        self._init_block()

    def check(self, p: Percept, t: float) -> bool:
        return not p.gripper_grasped

    def reason(self, p: Percept, t: float) -> str:
        return f"the grasped object was lost (gripper width {p.gripper_width_m * 1e3:.1f} mm)"


def default_preconditions(roi_lo_m: Sequence[float], roi_hi_m: Sequence[float]) -> list[Condition]:
    """C_pre,0 = {T_EE ∈ ROI} (thesis §3.1)."""
    return [InsideROI(roi_lo_m, roi_hi_m)]


class DefaultErrors(Compiled, Condition):
    """C_err,0 = {‖f_ext‖ > f_max, ‖m_ext‖ > m_max, T_EE ∉ ROI, t > t_max} (thesis §3.1), fused.

    One condition evaluated in one pass (it runs every cycle of every skill); after a true
    ``check``, ``code`` and ``reason`` describe the condition that fired first in that order. The
    parts are also available separately (``ForceAbove``, ``OutsideROI``, ``Timeout``).
    """

    code = "f_max_exceeded"
    OP = lay.CD_DEFAULT
    SIZE = lay.DE_SIZE

    def __init__(
        self,
        f_max_N: float,
        m_max_Nm: float,
        roi_lo_m: Sequence[float],
        roi_hi_m: Sequence[float],
        t_max_s: float,
    ) -> None:
        self.force = ForceAbove(f_max_N, code="f_max_exceeded")
        self.moment = ForceAbove(m_max_Nm, moment=True, code="f_max_exceeded")
        self.roi = OutsideROI(roi_lo_m, roi_hi_m)
        self.timeout = Timeout(t_max_s)
        self._parts: tuple[Condition, ...] = (self.force, self.moment, self.roi, self.timeout)
        self._fired: Condition = self.force
        self._init_block()
        pl = self._pl
        pl[lay.DE_F2], pl[lay.DE_M2] = float(f_max_N) ** 2, float(m_max_Nm) ** 2
        pl[lay.DE_LO : lay.DE_LO + 3], pl[lay.DE_HI : lay.DE_HI + 3] = self.roi.lo_m, self.roi.hi_m
        pl[lay.DE_TMAX] = self.timeout.duration_s

    def initialize(self, p: Percept, t: float) -> None:
        self.timeout.initialize(p, t)
        self._pl[lay.DE_T0S] = t

    def check(self, p: Percept, t: float) -> bool:
        part = _kernel_check(self, p, t)  # 1 force, 2 moment, 3 ROI, 4 time-out (first that fired)
        if part == 0:
            return False
        self._fired = self._parts[part - 1]
        self.code = self._fired.code
        return True

    def reason(self, p: Percept, t: float) -> str:
        return self._fired.reason(p, t)


def default_error_conditions(
    f_max_N: float,
    m_max_Nm: float,
    roi_lo_m: Sequence[float],
    roi_hi_m: Sequence[float],
    t_max_s: float,
) -> list[Condition]:
    """C_err,0 = {|f_ext| > f_max, T_EE ∉ ROI, t > t_max} (thesis §3.1), as one fused condition."""
    return [DefaultErrors(f_max_N, m_max_Nm, roi_lo_m, roi_hi_m, t_max_s)]


class Predicate(Condition):
    """A condition from a function of (Ω, t) — e.g. a policy's latched flag (contact made)."""

    def __init__(self, fn: Callable[[Percept, float], bool], code: str, text: str) -> None:
        self.fn = fn
        self.code = code
        self.text = text

    def check(self, p: Percept, t: float) -> bool:
        return bool(self.fn(p, t))

    def reason(self, p: Percept, t: float) -> str:
        return self.text


class JointsReached(Compiled, Condition):
    """max_i |q_i − q_goal,i| ≤ tol_rad, ``q_goal`` (7,). Copied into the block when the condition
    is made; a writeable ``q_goal`` is re-read on every check (and not fused), like PoseReached's
    target."""

    code = "joints_reached"
    OP = lay.CD_JOINTS
    SIZE = lay.JR_SIZE

    def __init__(self, q_goal: Vec, tol_rad: float) -> None:
        if np.shape(q_goal) != (7,):
            raise ValueError("q_goal must be 7 joint angles")
        self.q_goal = q_goal
        self.tol_rad = float(tol_rad)
        self.fusable = not q_goal.flags.writeable
        self._init_block()
        self._pl[lay.JR_TOL] = self.tol_rad
        self._pl[lay.JR_GOAL : lay.JR_GOAL + 7] = q_goal

    def error(self, p: Percept) -> float:
        q, g = p.q, self.q_goal
        return max(abs(float(q[i]) - float(g[i])) for i in range(len(g)))

    def check(self, p: Percept, t: float) -> bool:
        if not self.fusable:
            self._pl[lay.JR_GOAL : lay.JR_GOAL + 7] = self.q_goal
        return _kernel_check(self, p, t) > 0

    def reason(self, p: Percept, t: float) -> str:
        return f"max joint error {self.error(p):.4f} rad (tolerance {self.tol_rad:g} rad)"
