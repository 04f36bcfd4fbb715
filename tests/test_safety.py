"""Safety stages as pure functions, and the safe stops they cause over the real plant."""

import math

import numpy as np
import pytest

from mios.control.command import Command
from mios.errors import ValidationError
from mios.model.panda import Q_READY, PandaModel
from mios.safety.limits import SafetyLimits
from mios.safety.stage1 import CommandSafety
from mios.safety.stage2 import TorqueSafety
from mios.types import Percept
from tests.physics import make_loop, run

MODEL = PandaModel()


def percept_at(q: np.ndarray = Q_READY) -> Percept:
    p = Percept()
    p.q[:] = q
    MODEL.update_percept(p)
    return p


def stage1(limits: SafetyLimits | None = None) -> tuple[CommandSafety, Percept, Command]:
    lim = limits or SafetyLimits()
    s = CommandSafety(lim, MODEL.q_min, MODEL.q_max, MODEL.dq_max)
    p = percept_at()
    s.initialize(p)
    c = Command()
    c.hold(p)
    return s, p, c


def test_pose_setpoint_moves_at_most_v_max_per_cycle_and_leads_by_at_most_e_max() -> None:
    s, p, c = stage1()
    x0 = p.O_T_EE[:3, 3].copy()
    c.O_T_EE_d[0, 3] += 0.2
    s.filter(p, c)
    assert s.out.O_T_EE_d[0, 3] - x0[0] == pytest.approx(s.lim.v_max_mps * 0.001)
    for _ in range(200):
        s.filter(p, c)
    assert np.linalg.norm(s.out.O_T_EE_d[:3, 3] - x0) == pytest.approx(s.lim.pose_error_max_m)


def test_virtual_wall_keeps_setpoint_in_the_workspace_box() -> None:
    s, p, c = stage1(SafetyLimits(pose_error_max_m=10.0, v_max_mps=1e4))
    c.O_T_EE_d[:3, 3] = [5.0, -5.0, -1.0]
    s.filter(p, c)
    np.testing.assert_allclose(s.out.O_T_EE_d[:3, 3], [0.9, -0.7, -0.02])


def test_velocity_scaling_and_velocity_wall() -> None:
    s, p, c = stage1()
    c.O_dP_EE_d[:3] = [3.0, 0.0, 4.0]
    s.filter(p, c)
    assert np.linalg.norm(s.out.O_dP_EE_d[:3]) == pytest.approx(s.lim.v_max_mps)
    # near the upper z wall, motion toward it is scaled down to zero at the wall
    lim = SafetyLimits(workspace_max=(0.9, 0.7, float(p.O_T_EE[2, 3]) + 0.005))
    s, p, c = stage1(lim)
    c.O_dP_EE_d[:3] = [0.0, 0.0, 0.1]
    s.filter(p, c)
    assert s.out.O_dP_EE_d[2] == pytest.approx(0.1 * 0.005 / lim.wall_zone_m)


def test_wrench_and_stiffness_value_and_rate_limits() -> None:
    s, p, c = stage1()
    c.F_ff[:3] = [0.0, 0.0, -500.0]
    c.K_x[:3] = 1e5
    s.filter(p, c)
    assert s.out.F_ff[2] == pytest.approx(-s.lim.F_rate_max_Nps * 0.001)
    assert s.out.K_x[0] == pytest.approx(2000.0 + s.lim.K_trans_rate_max * 0.001)
    for _ in range(2000):
        s.filter(p, c)
    assert s.out.F_ff[2] == pytest.approx(-s.lim.F_max_N)
    assert s.out.K_x[0] == pytest.approx(s.lim.K_trans_max)


def test_non_finite_command_is_refused_with_the_field_named() -> None:
    s, p, c = stage1()
    c.F_d[1] = math.nan
    reason = s.filter(p, c)
    assert reason is not None and "F_d" in reason
    assert s.out.finite()
    np.testing.assert_allclose(s.out.O_T_EE_d, p.O_T_EE)


def test_torque_stage_limits_value_rate_and_refuses_nan() -> None:
    t = TorqueSafety(SafetyLimits(), MODEL.q_min, MODEL.q_max, MODEL.tau_max)
    p = percept_at()
    assert t.filter(p, np.full(7, 500.0)) is None
    np.testing.assert_allclose(t.out, 1.0)  # 1000 Nm/s at 1 kHz
    for _ in range(100):
        t.filter(p, np.full(7, 500.0))
    np.testing.assert_allclose(t.out, MODEL.tau_max)
    reason = t.filter(p, np.array([0, 0, math.inf, 0, 0, 0, 0.0]))
    assert reason is not None and "non-finite" in reason
    np.testing.assert_allclose(t.out, 0.0)


def test_one_call_stage_2_equals_filter_then_reflex() -> None:
    """``TorqueSafety.check`` (the cycle's one compiled call) against ``filter`` then ``reflex`` on
    two instances fed the same seeded random torques, loads and joint positions near the limits."""
    rng = np.random.default_rng(11)
    a = TorqueSafety(SafetyLimits(), MODEL.q_min, MODEL.q_max, MODEL.tau_max)
    b = TorqueSafety(SafetyLimits(), MODEL.q_min, MODEL.q_max, MODEL.tau_max)
    reasons = set()
    for i in range(400):
        p = percept_at(rng.uniform(MODEL.q_min - 0.02, MODEL.q_max + 0.02))
        p.dq[:] = rng.normal(0, 0.5, 7)
        p.O_F_ext[:] = rng.normal(0, 40.0, 6)
        p.tau_ext[:] = rng.normal(0, 8.0, 7)
        tau = rng.normal(0, 40.0, 7)
        if i % 50 == 7:
            tau[3] = math.nan
        expected = b.filter(p, tau) or b.reflex(p)
        assert a.check(p, tau) == expected
        np.testing.assert_array_equal(a.out, b.out)
        reasons.add((expected or "none").split(":")[0])
    assert {
        "none",
        "cartesian_reflex",
        "joint_reflex",
        "non-finite joint torque from the controller pipeline",
    } <= reasons


def test_limits_are_validated() -> None:
    with pytest.raises(ValidationError, match="v_max_mps"):
        SafetyLimits(v_max_mps=-1.0)
    with pytest.raises(ValidationError, match="workspace_max"):
        SafetyLimits(workspace_min=(0, 0, 0), workspace_max=(1, -1, 1))


# --- over the real plant ----------------------------------------------------------------------------


class NaNActivity:
    name = "nan"
    task_uuid = None

    def __init__(self) -> None:
        self.command = Command()
        self.reason: str | None = None
        self.n = 0

    def start(self, p: Percept) -> None:
        self.command.hold(p)

    def cycle(self, p: Percept) -> Command:
        self.n += 1
        if self.n == 50:
            self.command.O_T_EE_d[0, 3] = math.nan
        return self.command

    @property
    def finished(self) -> bool:
        return False

    def abort(self, reason: str) -> None:
        self.reason = reason


def test_injected_nan_command_ends_in_a_safe_stop_with_a_readable_error() -> None:
    loop = make_loop("table")
    act = NaNActivity()
    loop.start_activity(act)
    run(loop, 0.2)
    assert loop.mode == "error"
    assert loop.fault is not None and loop.fault.code == "invalid_command"
    assert "O_T_EE_d" in loop.fault.message
    assert act.reason is not None and "invalid_command" in act.reason
    q = loop.percept.q.copy()
    run(loop, 0.5)
    assert np.abs(loop.percept.q - q).max() < 1e-4  # braked, still
    loop.clear_error()
    run(loop, 0.2)
    assert loop.mode == "idle" and loop.fault is None


def test_excessive_contact_force_triggers_the_reflex() -> None:
    loop = make_loop("table")
    c = loop.idle.command
    c.O_T_EE_d[2, 3] = 0.012
    run(loop, 5.0)
    c.K_x[2] = 5000.0
    c.O_T_EE_d[2, 3] = -0.02  # 2 cm into the table, as stiff as allowed
    run(loop, 2.0)
    assert loop.fault is not None and loop.fault.code == "reflex"
    assert "external force" in loop.fault.message
    q = loop.percept.q.copy()
    run(loop, 0.3)
    assert np.abs(loop.percept.q - q).max() < 1e-4


def test_joint_limit_approach_is_stopped_not_simulated_through() -> None:
    loop = make_loop("table")
    c = loop.idle.command
    # reach far forward and down: the elbow (joint 4) runs toward its upper limit -0.0698 rad
    c.O_T_EE_d[:3, 3] = [0.9, 0.0, 0.1]
    q4 = []
    for _ in range(4000):
        loop.step()
        q4.append(loop.percept.q[3])
    assert max(q4) < MODEL.q_max[3]
    assert loop.fault is None or "limit" in loop.fault.message


def test_body_refuses_nan_torque_and_stops_at_joint_limits() -> None:
    from mios.body.mujoco_body import MujocoBody

    b = MujocoBody("table")
    b.control(np.array([0, 0, 0, 0, 0, 0, math.nan]))
    assert b.error is not None and "non-finite" in b.error
    b = MujocoBody("table")
    tau = np.zeros(7)
    tau[6] = 0.3  # spin the wrist toward its limit, with no controller at all
    p = Percept()
    for _ in range(5000):
        b.control(tau)
        if b.error:
            break
    b.read(p)
    assert b.error is not None and "limits_violation" in b.error
    assert p.q[6] < MODEL.q_max[6]
    assert p.brakes_locked
