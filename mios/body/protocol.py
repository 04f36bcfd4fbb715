"""The Body protocol: what the core loop needs from a robot, simulated or real (Alg. 6).

A body fills the raw part of Ω (time, q, dq, τ_J, τ_ext, gripper, error, brakes) and applies one
period of joint torques. Gravity is compensated inside the body, as Franka's torque interface
does, so τ_d is the torque *on top of* gravity compensation. Gripper actions are asynchronous:
``gripper`` starts one and returns at once; ``gripper_status`` reports progress.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from mios.control.command import GripperRequest
from mios.types import Percept, Vec


@dataclass(frozen=True)
class GripperStatus:
    busy: bool
    width_m: float
    grasped: bool
    last_action: str | None = None
    last_success: bool | None = None


@runtime_checkable
class Body(Protocol):
    dt_s: float

    def read(self, p: Percept) -> None:
        """Fill Ω's measured fields (time_s, tick, period_s, q, dq, tau_J, tau_ext, gripper,
        body_error, brakes). ``tick`` is robot time in control periods (an integer that grows by
        one per period, by more after missed ones): skills time themselves with it."""

    def control(self, tau_d: Vec) -> None:
        """Apply τ_d (7,) Nm for one period (value/rate limited inside, as the robot does)."""

    def gripper(self, request: GripperRequest) -> None:
        """Start a gripper action (move, grasp, home, release); returns at once."""

    def gripper_status(self) -> GripperStatus: ...

    def lock_brakes(self) -> None: ...

    def unlock_brakes(self) -> None: ...

    def clear_error(self) -> None:
        """Leave the error state (the brakes stay as they are)."""

    @property
    def error(self) -> str | None: ...


@runtime_checkable
class CoastingBody(Protocol):
    """Optional: a simulated body that can skip its physics while nothing moves (fast mode, idle;
    :mod:`mios.body.rest`). The core loop calls ``coast`` only while ``at_rest`` holds and no
    activity runs; a real arm has neither and the loop always steps it."""

    @property
    def at_rest(self) -> bool:
        """The scene is a fixed point of its physics (every velocity ~0, nothing in progress)."""

    def coast(self, periods: int) -> None:
        """Advance robot time (and ``tick``) by ``periods`` control periods without a physics step."""

    def read_at_rest(self, p: Percept) -> None:
        """``Body.read`` while coasting (e.g. fresh sensor noise without stepping its filter)."""
