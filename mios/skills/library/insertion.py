"""``insertion`` {Container, Approach}: approach → contact → insert (thesis §3.1.1.1, π_d,27/28).

1. approach: p2p motion (Ẋ_d, Ẍ_d) to the Approach pose;
2. contact: move from Approach toward Container at ``v_contact_mps`` until the force along the
   insertion direction exceeds ``f_contact_N`` (or the Container pose is reached);
3. insert: a p2p motion (``dX_insert``) drives the set-point — lateral position, orientation and
   depth — to the Container pose corrected by ``dX_offset`` (table 4.6 ΔX), with the insertion
   stiffness ``K_insert`` (soft along the hole so the set-point cannot pin the peg at the rim), a
   constant push ``f_push_N`` along the insertion direction and a Lissajous wrench wiggle
   a sin(2π f t + φ) (``wiggle_a``, ``wiggle_f_Hz``, ``wiggle_phase_rad``, base frame).

The grasped peg is the Insertable: with ``grasp_required`` = 1 the gripper must hold it at the
start (precondition) and must not lose it (error condition, object_lost). Success: the EE is
inside U(Container): laterally within ``tol_lateral_m`` and along the hole within ``tol_depth_m``.
"""

from __future__ import annotations

import math

import numpy as np

from mios.core.percept import Percept
from mios.errors import ValidationError
from mios.skills.conditions import Condition, Grasped, ObjectLost, PoseReached
from mios.skills.geometry import matrix_from_rotvec
from mios.skills.library.common import motion_specs
from mios.skills.parameters import ParamSpec, merge_specs
from mios.skills.policies import CartesianMotion, ConstantWrench, LissajousWrench, MoveUntilContact, Stiffness
from mios.skills.primitive import ManipulationGraph, Primitive
from mios.skills.skill import COMMON_PARAMETERS, Skill, SkillSpec

INSERTION_SPECS = (
    ParamSpec("v_contact_mps", 0.02, 0.001, 0.2, "m/s", learnable=True, description="contact approach speed"),
    ParamSpec("f_contact_N", 3.0, 0.5, 30.0, "N", description="contact threshold"),
    ParamSpec(
        "dX_insert",
        (0.02, 0.2),
        (0.001, 0.001),
        (0.5, 1.0),
        "m/s, rad/s",
        learnable=True,
        size=2,
        description="speed of the insertion set-point motion",
    ),
    ParamSpec("f_push_N", 3.0, 0.0, 20.0, "N", learnable=True, description="push force along the hole"),
    ParamSpec(
        "wiggle_a",
        (0.0, 0.0, 0.0, 0.8, 0.8, 0.0),
        0.0,
        (10.0, 10.0, 10.0, 3.0, 3.0, 1.0),
        "N, Nm",
        learnable=True,
        size=6,
        description="Lissajous wrench amplitudes a",
    ),
    ParamSpec(
        "wiggle_f_Hz",
        (0.0, 0.0, 0.0, 3.0, 4.0, 0.0),
        0.0,
        6.0,
        "Hz",
        learnable=True,
        size=6,
        description="Lissajous wrench frequencies f",
    ),
    ParamSpec(
        "wiggle_phase_rad",
        (0.0, 0.0, 0.0, 0.0, math.pi / 2, 0.0),
        -math.pi,
        math.pi,
        "rad",
        size=6,
        description="Lissajous wrench phases φ",
    ),
    ParamSpec(
        "dX_offset",
        0.0,
        (-0.01, -0.01, -0.01, -0.0175, -0.0175, -0.0175),
        (0.01, 0.01, 0.01, 0.0175, 0.0175, 0.0175),
        "m, rad",
        learnable=True,
        size=6,
        description="correction ΔX of the Container goal (Container frame)",
    ),
    ParamSpec(
        "K_insert",
        (2000.0, 2000.0, 500.0, 150.0, 150.0, 150.0),
        0.0,
        (3000.0, 3000.0, 3000.0, 300.0, 300.0, 300.0),
        "N/m, Nm/rad",
        learnable=True,
        size=6,
        description="stiffness while inserting (base frame axes)",
    ),
    ParamSpec("tol_lateral_m", 0.002, 1e-4, 0.02, "m", description="lateral success tolerance"),
    ParamSpec("tol_depth_m", 0.002, 1e-4, 0.02, "m", description="depth success tolerance"),
    ParamSpec("grasp_required", 1.0, 0.0, 1.0, "", description="1: the peg must stay grasped"),
)


class Insertion(Skill):
    spec = SkillSpec(
        name="insertion",
        roles=("Container", "Approach"),
        parameters=merge_specs(COMMON_PARAMETERS, motion_specs(), INSERTION_SPECS),
        description="approach, contact, insert with push force and Lissajous wiggle",
        aliases=("Insertion",),
    )
    settle_s = math.inf  # keep wiggling at the goal until success or t_max

    def _validate(self) -> None:
        if self.params.scalar("grasp_required") not in (0.0, 1.0):
            raise ValidationError("grasp_required", "must be 0 or 1", valid=[0, 1])
        d = self.pose("Container")[:3, 3] - self.pose("Approach")[:3, 3]
        if float(np.linalg.norm(d)) < 1e-4:
            raise ValidationError(
                "objects.Approach", "must differ from Container (defines the insertion direction)"
            )
        # the corrected goal: Container · [R(Δr), Δp] (Container frame)
        off = self.params.vector("dX_offset")
        corr = np.eye(4)
        matrix_from_rotvec(float(off[3]), float(off[4]), float(off[5]), corr[:3, :3])
        corr[:3, 3] = off[:3]
        self.O_T_goal = self.pose("Container") @ corr  # (4,4)
        self.u_insert = d / float(np.linalg.norm(d))  # (3,) insertion direction, base frame

    def graph(self, p: Percept) -> ManipulationGraph:
        prm = self.params
        approach = CartesianMotion(
            self.pose("Approach"),
            prm.vector("dX_d"),
            prm.vector("ddX_d"),
            prm.vector("dddX_d"),
            name="approach",
        )
        dist = float(np.linalg.norm(self.pose("Container")[:3, 3] - self.pose("Approach")[:3, 3]))
        self.contact = MoveUntilContact(
            self.u_insert,
            prm.scalar("v_contact_mps"),
            prm.scalar("f_contact_N"),
            max_travel_m=dist,
            name="contact",
        )
        dX = prm.vector("dX_insert")
        insert_motion = CartesianMotion(
            self.O_T_goal, dX, prm.vector("ddX_d"), prm.vector("dddX_d"), name="insert_motion"
        )
        push = ConstantWrench((*(self.u_insert * prm.scalar("f_push_N")), 0.0, 0.0, 0.0), name="push")
        wiggle = LissajousWrench(
            prm.vector("wiggle_a"), prm.vector("wiggle_f_Hz"), prm.vector("wiggle_phase_rad"), name="wiggle"
        )
        return ManipulationGraph(
            [
                Primitive("approach", [approach]),
                Primitive("contact", [self.contact]),
                Primitive("insert", [insert_motion, Stiffness(prm.vector("K_insert")), push, wiggle]),
            ]
        )

    def preconditions(self, p: Percept) -> list[Condition]:
        return [Grasped()] if self.params.scalar("grasp_required") == 1.0 else []

    def error_conditions(self, p: Percept) -> list[Condition]:
        return [ObjectLost()] if self.params.scalar("grasp_required") == 1.0 else []

    def success_conditions(self, p: Percept) -> list[Condition]:
        lat, dep = self.params.scalar("tol_lateral_m"), self.params.scalar("tol_depth_m")
        # U(Container): tolerance box in the Container frame, the hole axis being its z axis
        return [PoseReached(self.pose("Container"), (lat, lat, dep))]

    def heuristic(self, p: Percept) -> float:
        return self.pose_distance(p, self.pose("Container"))
