"""Safety limits: one frozen, validated configuration shared by both safety stages."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from mios.errors import ValidationError


@dataclass(frozen=True)
class SafetyLimits:
    # virtual walls: workspace box for the EE set-point and the EE itself, base frame, m
    workspace_min: tuple[float, float, float] = (-0.2, -0.7, -0.02)
    workspace_max: tuple[float, float, float] = (0.9, 0.7, 1.0)
    wall_zone_m: float = 0.02  # velocity walls act within this distance of a wall
    # set-point and twist
    v_max_mps: float = 0.5
    omega_max_radps: float = 1.5
    pose_error_max_m: float = 0.03  # set-point may lead the EE by at most this
    rot_error_max_rad: float = 0.3
    # wrench command
    F_max_N: float = 40.0
    M_max_Nm: float = 5.0
    F_rate_max_Nps: float = 400.0
    M_rate_max_Nmps: float = 50.0
    # stiffness command
    K_trans_max: float = 5000.0
    K_rot_max: float = 400.0
    K_trans_rate_max: float = 40000.0  # N/m per s
    K_rot_rate_max: float = 4000.0
    # joint set-points
    q_margin_rad: float = 0.05
    dq_max_scale: float = 0.8  # fraction of the joint velocity limits allowed for set-points
    # torque stage
    tau_rate_max_Nmps: float = 1000.0
    joint_limit_zone_rad: float = 0.12
    joint_limit_K: float = 60.0  # Nm/rad repulsion inside the zone
    joint_limit_D: float = 8.0
    # reflexes: external wrench or torque above these stops the robot (error state)
    F_reflex_N: float = 60.0
    M_reflex_Nm: float = 15.0
    tau_reflex_Nm: tuple[float, ...] = (40.0, 40.0, 36.0, 36.0, 20.0, 16.0, 12.0)

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            vals = v if isinstance(v, tuple) else (v,)
            for x in vals:
                if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
                    raise ValidationError(f"safety.{f.name}", f"must be finite numbers, got {v!r}")
            if f.name not in ("workspace_min", "workspace_max") and any(x <= 0 for x in vals):
                raise ValidationError(f"safety.{f.name}", f"must be > 0, got {v!r}")
        if len(self.workspace_min) != 3 or len(self.workspace_max) != 3:
            raise ValidationError("safety.workspace_min", "workspace corners need 3 coordinates each")
        if any(a >= b for a, b in zip(self.workspace_min, self.workspace_max, strict=True)):
            raise ValidationError("safety.workspace_max", "must exceed workspace_min on every axis")
        if len(self.tau_reflex_Nm) != 7:
            raise ValidationError("safety.tau_reflex_Nm", "needs 7 values")
