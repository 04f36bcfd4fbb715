"""The friction grasp and the force-sensing model (mios.body.grasp, mios.body.sensing).

Maths against maths (the cheap weld-load reading against MuJoCo's full constraint Jacobian, the
limit surface, the filter's noise gain) and behaviour over real physics (a weak grasp slips, a
firm one holds, the sensed wrench at rest has the modelled spread, resets are deterministic).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mios.body import grasp as gk
from mios.body import sensing
from mios.body.mujoco_body import MujocoBody
from mios.control.command import GripperRequest
from tests.physics import make_loop, run


def _block(mu: float, fg: float, w: float, half_z: float = gk.PAD_HALF_Z_M, line: bool = True) -> np.ndarray:
    blk = np.zeros(gk.block_size(2))
    blk[gk.P_MU], blk[gk.P_FG], blk[gk.P_W], blk[gk.P_DT], blk[gk.P_TS] = mu, fg, w, 0.001, 1.0
    blk[gk.P_GT], blk[gk.P_GR] = gk.SLIP_GAIN_T, gk.SLIP_GAIN_R
    blk[gk.P_X0], blk[gk.P_X1], blk[gk.P_Z0], blk[gk.P_Z1] = -w / 2, w / 2, -half_z, 0.05
    blk[gk.P_LINE] = gk.LINE_CONTACT_WIDTH_M if line else 0.0
    blk[gk.P_OBJ], blk[gk.P_HAND], blk[gk.P_EQ] = 1, 0, 1
    blk[gk.OFF_ROWS], blk[gk.OFF_ROWS + 1] = 1, 6
    return blk


def _step(blk: np.ndarray, F_G: np.ndarray) -> tuple[int, np.ndarray]:
    """slip_step with the hand at the origin (axes = world), the object's origin at the TCP, and
    the weld's rows holding the wrench F_G (6,) that the hand applies to the object."""
    efc = np.zeros(7)
    efc[1:4] = -F_G[:3]  # rows: force on the object is −f
    efc[4:7] = -2.0 * F_G[3:]  # torque on the object (its frame = world here) is −f_rot/2
    eq_data = np.zeros((2, 11))
    eq_data[1, 6] = 1.0
    xmat = np.tile(np.eye(3).ravel(), (2, 1))
    code = gk.slip_step(efc, np.ones(2, dtype=np.bool_), np.zeros((2, 3)), xmat, eq_data, blk)
    return code, eq_data[1, 3:10].copy()


@settings(max_examples=60, deadline=None)
@given(
    fg=st.floats(1.0, 70.0),
    frac=st.floats(0.0, 0.95),
    direction=st.sampled_from(["x", "z"]),
)
def test_a_load_inside_the_friction_limit_holds(fg: float, frac: float, direction: str) -> None:
    blk = _block(0.8, fg, 0.01)
    F = np.zeros(6)
    F[0 if direction == "x" else 2] = frac * 2 * 0.8 * fg  # a fraction of 2 μ F_g
    code, rel = _step(blk, F)
    assert code == gk.HOLD
    assert np.allclose(rel[:3], 0.0) and blk[gk.OFF_ST + gk.S_LOAD] == pytest.approx(frac, rel=1e-6, abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(fg=st.floats(1.0, 70.0), over=st.floats(1.05, 5.0), sign=st.sampled_from([-1.0, 1.0]))
def test_an_axial_overload_slips_the_object_along_the_load(fg: float, over: float, sign: float) -> None:
    blk = _block(0.8, fg, 0.01)
    F = np.zeros(6)
    F[2] = sign * over * 2 * 0.8 * fg  # the hand pushes the object along +/−z beyond 2 μ F_g
    code, rel = _step(blk, F)
    assert code == gk.SLIPPING
    # the object moves against the hand's force (it gives way to the load it carries), no faster
    # than the slip gain allows
    assert np.sign(rel[2]) == -sign and 0 < abs(rel[2]) <= gk.SLIP_GAIN_T * 0.001 + 1e-15
    assert rel[0] == 0.0 and rel[1] == 0.0


def test_pivot_limit_is_torsional_friction_of_the_line_contact() -> None:
    """A round peg pinched over the pad height: M_y cap = 2 μ F_g √(L_x² + L_z²)/4."""
    mu, fg = 0.8, 40.0
    blk = _block(mu, fg, 0.01)
    lz = 2 * gk.PAD_HALF_Z_M
    cap = 2 * mu * fg * math.hypot(gk.LINE_CONTACT_WIDTH_M, lz) / 4
    F = np.zeros(6)
    F[4] = 0.98 * cap
    assert _step(blk, F)[0] == gk.HOLD
    F[4] = 1.05 * cap
    code, rel = _step(_block(mu, fg, 0.01), F)
    assert code == gk.SLIPPING and rel[3] < 1.0  # the relative orientation turned


@settings(max_examples=80, deadline=None)
@given(a=st.floats(0.0, 0.02), L=st.floats(1e-4, 0.04))
def test_the_line_pivot_lever_is_the_mean_distance_along_the_line(a: float, L: float) -> None:
    """ρ(a, L) = (1/L) ∫ √(a² + z²) dz over the line against a 2001-point Simpson quadrature."""
    z = np.linspace(-L / 2, L / 2, 2001)
    f = np.hypot(a, z)
    h = z[1] - z[0]
    quad = h / 3 * (f[0] + f[-1] + 4 * f[1:-1:2].sum() + 2 * f[2:-1:2].sum()) / L
    assert gk.line_pivot_lever(a, L) == pytest.approx(quad, rel=1e-6, abs=1e-12)
    assert gk.line_pivot_lever(0.0, L) == pytest.approx(L / 4)


def test_groove_contact_lines_and_a_part_too_big_for_the_groove() -> None:
    assert gk.groove_contact(0.01, math.pi) == (0.0, 1.0, 0.0)  # flat pads: the flat-pad model
    a, c, t = gk.groove_contact(0.005, math.radians(90.0))  # a 10 mm peg sits in the 90° V
    assert a == pytest.approx(0.005 * math.sin(math.pi / 4)) and c == pytest.approx(math.cos(math.pi / 4))
    assert t == pytest.approx(1.0)
    a, c, t = gk.groove_contact(0.03, math.radians(90.0))  # a 60 mm peg rests on the pad's edges
    assert a == gk.PAD_HALF_X_M and math.sqrt(1 - c * c) == pytest.approx(gk.PAD_HALF_X_M / 0.03)


def _groove_block(mu: float, fg: float, r: float, groove_deg: float) -> np.ndarray:
    blk = _block(mu, fg, 2 * r)
    blk[gk.P_GA], blk[gk.P_GCOS], blk[gk.P_GTAN] = gk.groove_contact(r, math.radians(groove_deg))
    return blk


def test_a_v_groove_carries_the_pivot_that_turns_a_peg_in_flat_pads() -> None:
    """A 20 mm peg at 70 N, pivot about the pad normal: flat pads hold 0.52 Nm; a 90° groove's two
    lines per pad at ±7.1 mm hold 2 μ F_g/cos β ρ(a, L) + F_g tan β L/2 (≈ 2.0 Nm), computed here by
    quadrature; just below it holds, just above it slips."""
    mu, fg, r = 0.8, 70.0, 0.01
    lz = 2 * gk.PAD_HALF_Z_M
    a, beta = r * math.sin(math.pi / 4), math.pi / 4
    z = np.linspace(-lz / 2, lz / 2, 4001)
    rho = float(np.trapezoid(np.hypot(a, z), z)) / lz
    cap = 2 * mu * fg / math.cos(beta) * rho + fg * math.tan(beta) * lz / 2
    assert 1.9 < cap < 2.1
    F = np.zeros(6)
    F[4] = 0.8  # Nm: beyond the flat pads' 0.52 Nm
    assert _step(_block(mu, fg, 2 * r), F)[0] == gk.SLIPPING
    blk = _groove_block(mu, fg, r, 90.0)
    assert _step(blk, F)[0] == gk.HOLD
    assert blk[gk.OFF_ST + gk.S_LOAD] == pytest.approx(0.8 / cap, rel=1e-4)
    F[4] = 0.97 * cap
    assert _step(_groove_block(mu, fg, r, 90.0), F)[0] == gk.HOLD
    F[4] = 1.03 * cap
    assert _step(_groove_block(mu, fg, r, 90.0), F)[0] == gk.SLIPPING


def test_a_v_groove_resists_a_sideways_push_by_its_walls_and_an_axial_one_by_friction() -> None:
    mu, fg, r = 0.8, 40.0, 0.01
    c, t = math.cos(math.pi / 4), 1.0
    F = np.zeros(6)
    F[0] = 1.2 * 2 * mu * fg  # sideways, beyond what flat pads' friction holds
    assert _step(_block(mu, fg, 2 * r), F)[0] == gk.SLIPPING
    assert _step(_groove_block(mu, fg, r, 90.0), F)[0] == gk.HOLD  # climbing a wall: + 2 F_g tan β
    F[0] = 1.02 * (2 * mu * fg / c + 2 * fg * t)
    assert _step(_groove_block(mu, fg, r, 90.0), F)[0] == gk.SLIPPING
    F[:] = 0.0
    F[2] = 0.98 * 2 * mu * fg / c  # along the axis: the walls' normal force F_g / cos β, friction
    assert _step(_groove_block(mu, fg, r, 90.0), F)[0] == gk.HOLD
    F[2] = 1.02 * 2 * mu * fg / c
    code, rel = _step(_groove_block(mu, fg, r, 90.0), F)
    assert code == gk.SLIPPING and rel[2] < 0.0


def test_flat_pads_of_180_degrees_are_the_flat_pad_model_bit_for_bit() -> None:
    rng = np.random.default_rng(7)
    for _ in range(50):
        F = rng.normal(0.0, [40.0, 40.0, 40.0, 0.5, 0.5, 0.5])
        flat, groove = _block(0.8, 40.0, 0.02), _groove_block(0.8, 40.0, 0.01, 180.0)
        (c1, rel1), (c2, rel2) = _step(flat, F), _step(groove, F)
        assert c1 == c2 and np.array_equal(rel1, rel2)  # the same slip, to the last bit
        assert np.array_equal(flat[gk.OFF_ST :], groove[gk.OFF_ST :])  # the same state and load


def test_the_cheap_weld_reading_equals_the_constraint_jacobian() -> None:
    body = MujocoBody("insertion", overrides={"sensor_noise": 0.0})
    m, d, g = body.model, body.data, body.gripper_sim
    bid = g._held
    assert bid is not None
    d.xfrc_applied[bid] = [3.0, -2.0, 5.0, 0.05, -0.1, 0.02]
    for _ in range(30):
        body.control(np.zeros(7))
    exact, cheap = np.zeros(6), np.zeros(6)
    eq = int(g._blk[gk.P_EQ])
    gk.weld_wrench(
        d.efc_type, d.efc_id, d.efc_J, d.efc_force, m.nv, eq, int(m.jnt_dofadr[m.body_jntadr[bid]]), exact
    )
    assert gk.load_from_rows(d.efc_force, d.eq_active, g._blk, cheap)
    assert np.allclose(cheap[:3], exact[:3], atol=1e-9)
    assert np.allclose(cheap[3:], exact[3:], rtol=1e-3, atol=1e-5)
    assert np.linalg.norm(exact[:3]) > 2.0  # the weld really carried the push


def test_sensing_filter_gain_gives_the_specified_rms() -> None:
    s = sensing.ForceSensing(0.001)
    s.reset(1.0, 7, np.eye(6, 7), np.zeros(7))  # J₀ = [I 0]
    out = np.zeros(7)
    samples = []
    for _ in range(sensing.NOISE_BUFFER):
        s.step(np.zeros(7), out)
        samples.append(out[:6].copy())
    arr = np.array(samples)
    # τ = −J₀ᵀ(b + n) with J₀ = [I 0]: the first six joints see the negated wrench error
    assert np.allclose(-arr.mean(axis=0), s.bias, atol=0.01)
    assert np.allclose(arr.std(axis=0), s.sigma, rtol=0.1)
    assert np.all(np.abs(s.bias[:3]) <= sensing.BIAS_F_N) and np.any(np.abs(s.bias) > 0.0)


def test_at_rest_the_sensed_wrench_has_the_modelled_spread_and_a_new_bias_each_reset() -> None:
    loop = make_loop("insertion")
    run(loop, 0.3)
    series = []
    for _ in range(2000):
        loop.step()
        series.append(loop.percept.O_F_ext.copy())
    F = np.array(series)
    sig = loop.body.sensing.sigma
    assert np.allclose(F[:, :3].std(axis=0), sig[:3], rtol=0.35), F[:, :3].std(axis=0)
    assert np.all(
        np.abs(F[:, :3].mean(axis=0)) < sensing.BIAS_F_N + 0.3
    )  # bias within the datasheet's accuracy
    bias0 = loop.body.sensing.bias.copy()
    loop.body.reset(seed=1)
    assert not np.allclose(loop.body.sensing.bias, bias0)
    loop.body.reset(seed=0)
    assert np.allclose(loop.body.sensing.bias, bias0)  # deterministic for a seed
    ideal = make_loop("insertion", sensor_noise=0.0)
    run(ideal, 0.3)
    quiet = []
    for _ in range(300):
        ideal.step()
        quiet.append(ideal.percept.O_F_ext.copy())
    assert np.array(quiet)[:, :3].std(axis=0).max() < 1e-4  # ideal sensing: no noise


def test_a_weak_grasp_lets_the_peg_slide_out_under_a_pull_and_a_firm_one_holds() -> None:
    """Pull the held peg down (as a jammed peg is pulled during an extraction): at 3 N the
    friction limit (2 μ F_g = 4.8 N) is exceeded, the peg slides out and is lost (the fingers
    close on nothing); at 40 N it holds."""
    for force, lost in ((3.0, True), (40.0, False)):
        loop = make_loop("insertion", grasp_force=force)
        body = loop.body
        peg = body.model.body("peg").id
        run(loop, 0.1)
        body.data.xfrc_applied[peg] = [0.0, 0.0, -10.0, 0.0, 0.0, 0.0]
        run(loop, 0.5)
        status = body.gripper_status()
        assert (not status.grasped) is lost, body.gripper_sim.slip
        assert loop.percept.gripper_grasped is not lost
        assert body.scene_metrics()["object_lost"] == (1.0 if lost else 0.0)
        if lost:
            assert status.width_m < 0.005  # the force-controlled fingers closed
        else:
            assert abs(body.gripper_sim.slip["slip_z_m"]) < 1e-4


def test_the_key_does_not_turn_in_a_firm_grasp_but_a_peg_spins() -> None:
    """Rotation about the tool axis: a flat bow is held by the pads' normal forces, a round peg
    only by friction (μ F_g w)."""
    mu, fg = 0.8, 30.0
    flat = _block(mu, fg, 0.003, line=False)
    flat[gk.P_X0], flat[gk.P_X1] = -0.012, 0.012
    F = np.zeros(6)
    F[5] = 0.4  # Nm about z
    assert _step(flat, F)[0] == gk.HOLD
    assert _step(_block(mu, fg, 0.01), F)[0] == gk.SLIPPING  # cap μ F_g w + F_g·2 mm = 0.3 Nm


def test_resets_are_deterministic_for_a_seed() -> None:
    loop = make_loop("cylinder")
    out = []
    for _ in range(2):
        loop.body.reset(seed=5)
        loop.restart()
        loop.body.gripper(GripperRequest("move", width_m=0.021, speed_mps=0.05))
        run(loop, 0.3)
        out.append((loop.percept.O_F_ext.copy(), loop.body.data.qpos.copy()))
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])


def test_arm_reading_and_command_are_mujocos_own_arrays() -> None:
    """The compiled read/command path (mios.body.arm_kernels) against MuJoCo's arrays: q, dq,
    the commanded torque in ``ctrl``, the true external torque = constraint + applied forces, zero
    under the brakes; the limiter's rate limit; a non-finite command faults and commands zero."""
    from mios.body.mujoco_body import TAU_RATE_MAX_NMPS, MujocoBody
    from mios.body.panda_mjcf import DT_S
    from mios.types import Percept

    b = MujocoBody("insertion", {"sensor_noise": 0.0})
    d, p = b.data, Percept()
    tau = np.array([5.0, -3.0, 2.0, 1.0, 0.5, -0.5, 0.2])
    for _ in range(30):
        b.read(p)
        b.control(tau)
    b.read(p)
    np.testing.assert_array_equal(p.q, d.qpos[b._qadr])
    np.testing.assert_array_equal(p.dq, d.qvel[:7])
    np.testing.assert_array_equal(p.tau_J, d.ctrl[:7])
    np.testing.assert_allclose(p.tau_ext, d.qfrc_constraint[:7] + d.qfrc_applied[:7], atol=0)
    # a push on the hand: its joint torques are part of the reading
    b.apply_wrench("panda_hand", np.array([0.0, 0.0, -20.0, 0.0, 0.0, 0.0]))
    b.control(tau)
    b.read(p)
    np.testing.assert_allclose(
        p.tau_ext, d.qfrc_constraint[:7] + d.qfrc_applied[:7] + b._xfrc_tau, atol=1e-12
    )
    assert np.abs(b._xfrc_tau).max() > 1.0
    b.apply_wrench("panda_hand", None)
    # rate limit: a jump of 50 Nm moves the command by at most TAU_RATE_MAX * dt per step
    before = d.ctrl[:7].copy()
    b.control(tau + 50.0)
    np.testing.assert_allclose(d.ctrl[:7] - before, TAU_RATE_MAX_NMPS * DT_S, atol=1e-12)
    b.lock_brakes()
    b.control(tau)
    b.read(p)
    assert np.all(d.ctrl[:7] == 0.0) and np.all(p.tau_ext == 0.0)
    b.unlock_brakes()
    b.control(np.full(7, np.nan))
    assert b.error is not None and "non-finite" in b.error and np.all(d.ctrl[:7] == 0.0)


def test_the_groove_shapes_the_hold_of_round_parts_only_and_a_bad_angle_is_refused() -> None:
    from mios.errors import ValidationError

    peg = MujocoBody("cylinder", overrides={"pad_groove_deg": 90.0})
    blk = peg.gripper_sim._blk
    assert blk[gk.P_GA] == pytest.approx(0.01 * math.sin(math.pi / 4), rel=1e-3)  # the 20 mm peg
    key = MujocoBody("key", overrides={"pad_groove_deg": 90.0})
    assert key.gripper_sim._blk[gk.P_GA] == 0.0  # a flat bow bridges the groove: flat-pad model
    assert MujocoBody("cylinder").gripper_sim._blk[gk.P_GA] == 0.0  # default: flat pads
    with pytest.raises(ValidationError, match="pad_groove_deg") as err:
        MujocoBody("cylinder", overrides={"pad_groove_deg": 30.0})
    assert err.value.data["valid"] == [60.0, 180.0] and err.value.field == "overrides.pad_groove_deg"


def test_a_recorded_grasp_state_of_another_layout_is_refused_not_misread() -> None:
    """Re-simulation restores the gripper's grasp block from the task's start record; a block of
    another length (recorded before the grooved-pad parameters existed) would shift every field:
    a clear error instead. A block of this version restores, with its fingertips."""
    from mios.errors import ValidationError
    from mios.viz.resim import _restore_gripper
    from mios.viz.seed import capture_start

    loop = make_loop("cylinder", pad_groove_deg=90.0)
    src = loop.body
    start = capture_start(loop, src)
    g = dict(start["gripper"])
    dst = MujocoBody("cylinder")
    _restore_gripper(dst, g)
    assert np.array_equal(dst.gripper_sim._blk, src.gripper_sim._blk)
    assert dst.gripper_sim.pad_groove_rad == pytest.approx(math.radians(90.0))
    old = dict(g, blk=np.asarray(g["blk"])[:-3])  # the layout before P_GA, P_GCOS, P_GTAN
    with pytest.raises(ValidationError, match="another version of mios") as err:
        _restore_gripper(MujocoBody("cylinder"), old)
    assert err.value.field == "recording"
