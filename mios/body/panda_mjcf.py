"""The MuJoCo plant of the Panda, compiled from the same URDF as the Pinocchio model.

``panda_spec()`` returns an ``MjSpec`` ready for a scene to add its objects: `package://` mesh
paths rewritten, static bodies kept (the hand and TCP survive), one torque motor per arm joint,
a position-servo gripper (the finger mimic is the URDF's equality), gravity compensation on the
robot's bodies (the body compensates gravity, as Franka's torque interface does), 1 ms step,
implicitfast integrator, elliptic friction cones, island discovery off, a TCP site, and one
(inactive) joint-lock equality per arm joint that serves as the brakes.
"""

from __future__ import annotations

import mujoco
import numpy as np

from mios.errors import ModelError
from mios.model.assets import ARM_JOINTS, FINGER_JOINTS, TCP_FRAME, panda_urdf_for_mujoco
from mios.model.panda import TAU_MAX_NM

DT_S = 0.001
TCP_SITE = "tcp"
GRIPPER_ACTUATOR = "gripper"
BRAKE_PREFIX = "brake_"
ROBOT_BODY_PREFIX = "panda_"
ROBOT_CONTYPE = 1
FINGER_CONTYPE = 2  # fingers: a bit of their own, so a held object can ignore them
GRIPPER_KP = 2000.0  # N/m, finger position servo
GRIPPER_FORCE_MAX_N = 70.0  # Franka hand: 70 N continuous
# joint friction/armature similar to the real arm's reflected rotor inertia
ARMATURE = (0.1, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05)
DAMPING = (0.5, 0.5, 0.5, 0.5, 0.2, 0.2, 0.2)


def panda_spec() -> mujoco.MjSpec:
    try:
        spec = mujoco.MjSpec.from_string(panda_urdf_for_mujoco())
    except Exception as exc:  # mujoco raises ValueError with the parser's message
        raise ModelError(f"MuJoCo cannot read the Panda URDF: {exc}") from exc
    spec.compiler.fusestatic = False
    spec.compiler.discardvisual = False
    spec.option.timestep = DT_S
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.noslip_iterations = 0
    # one constraint island per scene is what these scenes have (the arm and what it touches):
    # MuJoCo's island discovery costs ~1 µs a step for no split to exploit (the same solution:
    # one Newton solve over all constraints instead of one per island; bench_loop.py)
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_ISLAND
    for body in spec.bodies:
        if body.name.startswith(ROBOT_BODY_PREFIX):
            body.gravcomp = 1.0
            for geom in body.geoms:  # robot geoms touch the world, not each other
                geom.contype = ROBOT_CONTYPE
                geom.conaffinity = 0
    for name, arm, damp in zip(ARM_JOINTS, ARMATURE, DAMPING, strict=True):
        j = spec.joint(name)
        j.armature = arm
        j.damping[0] = damp
    for name in FINGER_JOINTS:
        spec.joint(name).armature = 0.01
    # torque motors, limited like the real robot's joints
    for name, tau in zip(ARM_JOINTS, TAU_MAX_NM, strict=True):
        act = spec.add_actuator()
        act.name = f"motor_{name}"
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.target = name
        act.set_to_motor()
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = np.array([-tau, tau])
    # gripper: one position servo on finger 1; the URDF mimic couples finger 2
    g = spec.add_actuator()
    g.name = GRIPPER_ACTUATOR
    g.trntype = mujoco.mjtTrn.mjTRN_JOINT
    g.target = FINGER_JOINTS[0]
    g.set_to_position(kp=GRIPPER_KP, kv=40.0)
    g.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    g.ctrlrange = np.array([-0.01, 0.04])
    g.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    g.forcerange = np.array([-GRIPPER_FORCE_MAX_N / 2, GRIPPER_FORCE_MAX_N / 2])
    tcp = spec.body(TCP_FRAME)
    site = tcp.add_site()
    site.name = TCP_SITE
    # brakes: joint = constant, switched on by the body
    for name in ARM_JOINTS:
        eq = spec.add_equality()
        eq.name = BRAKE_PREFIX + name
        eq.type = mujoco.mjtEq.mjEQ_JOINT
        eq.name1 = name
        eq.active = False
        eq.solref = np.array([0.005, 1.0])
    # fingers get grippy, soft-ish pads
    for body_name in ("panda_leftfinger", "panda_rightfinger"):
        for geom in spec.body(body_name).geoms:
            geom.friction = np.array([1.5, 0.01, 0.001])
            geom.condim = 4
            geom.contype = FINGER_CONTYPE
    return spec
