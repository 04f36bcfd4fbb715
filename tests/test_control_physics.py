"""Controller pipeline and core loop over the real MuJoCo plant (no mocks)."""

import numpy as np
import pytest

from mios.control.adaptive import AdaptiveImpedance
from mios.control.command import JOINT
from mios.errors import ValidationError
from tests.physics import make_loop, run, table_contact_force_N


def test_holds_pose_under_gravity_for_10_s() -> None:
    loop = make_loop("insertion")  # with the peg's weight in the hand
    x0 = loop.percept.O_T_EE[:3, 3].copy()
    run(loop, 10.0)
    drift = np.linalg.norm(loop.percept.O_T_EE[:3, 3] - x0)
    assert loop.fault is None
    assert drift < 1e-4, f"drift {drift * 1e3:.3f} mm"


def test_10cm_cartesian_step_tracked_within_1mm() -> None:
    loop = make_loop("table")
    goal = loop.percept.O_T_EE.copy()
    goal[:3, 3] += [0.10, 0.0, -0.05]
    goal[1, 3] += 0.0
    loop.idle.command.O_T_EE_d[...] = goal
    run(loop, 2.0)
    err = np.linalg.norm(loop.percept.O_T_EE[:3, 3] - goal[:3, 3])
    assert loop.fault is None
    assert err < 1e-3, f"steady error {err * 1e3:.3f} mm"
    assert np.linalg.norm(loop.percept.O_dP_EE[:3]) < 1e-3


def test_10N_push_onto_table_settles_within_half_newton() -> None:
    loop = make_loop("table")
    c = loop.idle.command
    # go down until the fingertips (9.5 mm below the TCP) are 2.5 mm above the table, then push
    c.O_T_EE_d[2, 3] = 0.012
    run(loop, 5.0)
    assert abs(loop.percept.O_T_EE[2, 3] - 0.012) < 1e-3
    c.force_axes[2] = 1.0
    c.F_d[2] = -10.0  # the robot pushes down: the wrench on the environment is -z
    run(loop, 3.0)
    fz = []
    for _ in range(500):
        loop.step()
        fz.append(loop.percept.O_F_ext[2])
    assert loop.fault is None
    assert abs(np.mean(fz) + 10.0) < 0.5, np.mean(fz)
    assert max(abs(f + 10.0) for f in fz) < 0.5
    # the estimate agrees with the simulator's own contact force on the table
    assert abs(table_contact_force_N(loop.body) - 10.0) < 0.5


def test_external_force_estimate_within_10_percent() -> None:
    loop = make_loop("table")
    run(loop, 0.2)
    F = np.array([8.0, -5.0, 12.0, 0.0, 0.0, 0.0])
    loop.body.apply_wrench("panda_hand_tcp", F)
    run(loop, 1.5)
    est = -loop.percept.O_F_ext[:3]  # O_F_ext is what the robot exerts: minus the push on it
    assert np.linalg.norm(est - F[:3]) < 0.1 * np.linalg.norm(F[:3]), est


def test_payload_weight_is_seen_in_the_external_wrench() -> None:
    loop = make_loop("insertion", compensate_load=False, peg_mass=0.5)
    run(loop, 1.0)
    # the robot holds the payload up: it exerts +m g on it
    assert abs(loop.percept.O_F_ext[2] - 0.5 * 9.81) < 0.1 * 0.5 * 9.81
    assert np.linalg.norm(loop.percept.O_F_ext[:2]) < 0.3


def test_joint_impedance_reaches_joint_goal_and_switching_is_smooth() -> None:
    loop = make_loop("table")
    c = loop.idle.command
    q_goal = loop.percept.q.copy()
    q_goal[0] += 0.3
    q_goal[3] += 0.2
    c.mode = JOINT
    c.q_d[:] = q_goal
    taus = []
    for _ in range(2500):
        loop.step()
        taus.append(loop.safety2.out.copy())
    assert loop.fault is None
    np.testing.assert_allclose(loop.percept.q, q_goal, atol=2e-3)
    jumps = np.abs(np.diff(np.array(taus), axis=0)).max()
    assert jumps <= loop.limits.tau_rate_max_Nmps * 0.001 + 1e-9


def test_adaptive_meta_parameters_are_bounded_by_eq_2_13() -> None:
    ok = AdaptiveImpedance(beta=0.01)
    assert ok.beta_max[0] == pytest.approx(5000.0 * 0.001 / 0.01**2)
    with pytest.raises(ValidationError, match="beta"):
        AdaptiveImpedance(beta=1e6)


def test_adaptive_stiffness_grows_with_error_and_tracks() -> None:
    loop = make_loop("table")
    ctrl = AdaptiveImpedance(alpha=0.002, beta=200.0, gamma_alpha=0.0, gamma_beta=1e-6, K_dot_max=(5e4,) * 6)
    loop.pipeline.set_adaptive(ctrl, loop.percept)
    c = loop.idle.command
    c.mode = "adaptive"
    goal = loop.percept.O_T_EE.copy()
    goal[2, 3] -= 0.03
    c.O_T_EE_d[...] = goal
    run(loop, 3.0)
    assert loop.fault is None
    assert ctrl.K[2] > 10.0
    assert abs(loop.percept.O_T_EE[2, 3] - goal[2, 3]) < 3e-3
