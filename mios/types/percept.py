"""The percept vector Ω (thesis eq. 2.3/2.4): the core loop's working buffer.

``Percept`` is allocated once and updated in place every cycle by the input processor (body
state + robot-model terms). It never crosses a thread; :class:`mios.types.state.StateSnapshot`
is the immutable copy that leaves the loop.

Sign conventions (documented in the README):
- ``tau_ext``: external joint torques acting on the robot (J^T F_contact), Nm.
- ``O_F_ext``: the wrench the end effector exerts on the environment, base frame, [F (N), M (Nm)].
  Pushing down onto a table with 10 N reads F_z = -10 N. This is the convention of eq. 2.5, where
  the force error is f_d - f_ext with f_d the wrench the robot is to apply.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mios.errors import ValidationError

N_JOINTS = 7

Vec = NDArray[np.float64]


def _z(*shape: int) -> Vec:
    return np.zeros(shape, dtype=np.float64)


@dataclass(eq=False)
class Percept:
    """Ω, updated in place once per 1 kHz cycle; all arrays are preallocated."""

    time_s: float = 0.0  # robot time, s (monotonic)
    # robot time in control periods of ``period_s`` (the body's count, monotonic): a skill's clock
    # counts these from its start, so it does not depend on how large ``time_s`` has become
    tick: int = 0
    period_s: float = 0.001
    q: Vec = field(default_factory=lambda: _z(N_JOINTS))  # (7,) rad
    dq: Vec = field(default_factory=lambda: _z(N_JOINTS))  # (7,) rad/s
    tau_J: Vec = field(default_factory=lambda: _z(N_JOINTS))  # (7,) Nm, last commanded (gravity excl.)
    tau_ext: Vec = field(default_factory=lambda: _z(N_JOINTS))  # (7,) Nm, external, acting on robot
    O_T_EE: Vec = field(default_factory=lambda: np.eye(4))  # (4,4) end effector (TCP) in base
    O_dP_EE: Vec = field(default_factory=lambda: _z(6))  # (6,) [v m/s, ω rad/s] base frame
    O_F_ext: Vec = field(default_factory=lambda: _z(6))  # (6,) [N, Nm] robot on environment
    gripper_width_m: float = 0.0
    gripper_grasped: bool = False
    # robot-model terms, computed once per cycle by the input processor
    M: Vec = field(default_factory=lambda: np.eye(N_JOINTS))  # (7,7) kg m²
    c: Vec = field(default_factory=lambda: _z(N_JOINTS))  # (7,) Nm, C(q, dq) dq
    g: Vec = field(default_factory=lambda: _z(N_JOINTS))  # (7,) Nm, gravity torques
    J: Vec = field(default_factory=lambda: _z(6, N_JOINTS))  # (6,7) zero Jacobian at the EE
    JJt_L: Vec = field(default_factory=lambda: np.eye(6))  # (6,6) Cholesky factor of J Jᵀ + λI
    # body status
    body_error: str | None = None
    brakes_locked: bool = False
    # (36,) flat buffer the compiled skill kernels read (set up in __post_init__)
    skill_input: Vec = field(init=False, repr=False)

    def __post_init__(self) -> None:
        # every array field is the percept's own C-contiguous float64 array of its shape: the
        # cycle's kernels are called through entry points bound to exactly that type (mios.jit),
        # so a given array is copied, not kept (a transposed or strided one would be misread)
        for name, shape in _SHAPES.items():
            try:
                a = np.array(getattr(self, name), dtype=np.float64, order="C")
            except (TypeError, ValueError) as exc:
                raise ValidationError(
                    name, f"is not an array of numbers: {exc}", valid=f"shape {shape}"
                ) from None
            if a.shape != shape:
                raise ValidationError(name, f"has shape {a.shape}", valid=f"shape {shape}")
            setattr(self, name, a)
        # the arrays the compiled skill engine reads, as one flat buffer (a kernel takes it in one
        # argument): [O_T_EE (16, row-major), O_F_ext (6), tau_ext (7), q (7)]; the fields are
        # views into it. Every array field must be updated in place (``p.q[:] = …``), never rebound
        buf = np.zeros(SKILL_INPUT_SIZE)
        for name, start in _IN_VIEWS.items():
            a = getattr(self, name)
            view = buf[start : start + a.size].reshape(a.shape)
            view[...] = a
            setattr(self, name, view)
        self.skill_input = buf

    def skill_input_intact(self) -> bool:
        """True if the array fields still are the views of ``skill_input`` (none was rebound)."""
        return all(getattr(self, name).base is self.skill_input for name in _IN_VIEWS)

    def copy_into(self, other: Percept, model_terms: bool = True) -> None:
        """Copy the fields into ``other`` without allocating; ``model_terms=False`` skips M, c, g,
        J and the J Jᵀ factor (a published state needs only the measured part)."""
        other.time_s = self.time_s
        other.tick = self.tick
        other.period_s = self.period_s
        for name in _ALL if model_terms else _MEASURED:
            getattr(other, name)[...] = getattr(self, name)
        other.gripper_width_m = self.gripper_width_m
        other.gripper_grasped = self.gripper_grasped
        other.body_error = self.body_error
        other.brakes_locked = self.brakes_locked


# layout of Percept.skill_input (see mios.skills.layout)
IN_T, IN_F, IN_TAU, IN_Q = 0, 16, 22, 29
SKILL_INPUT_SIZE = 36
_IN_VIEWS = {"O_T_EE": IN_T, "O_F_ext": IN_F, "tau_ext": IN_TAU, "q": IN_Q}

_MEASURED = ("q", "dq", "tau_J", "tau_ext", "O_T_EE", "O_dP_EE", "O_F_ext")
_MODEL = ("M", "c", "g", "J", "JJt_L")
_ALL = _MEASURED + _MODEL
_SHAPES: dict[str, tuple[int, ...]] = {
    **{n: (N_JOINTS,) for n in ("q", "dq", "tau_J", "tau_ext", "c", "g")},
    "O_T_EE": (4, 4),
    "O_dP_EE": (6,),
    "O_F_ext": (6,),
    "M": (N_JOINTS, N_JOINTS),
    "J": (6, N_JOINTS),
    "JJt_L": (6, 6),
}
