"""Skill engine: state machine, error conditions, primitives, registry — against a kinematic plant."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mios.control.command import Command
from mios.errors import ValidationError
from mios.skills.policies import CartesianMotion, ConstantWrench, LissajousWrench, TwistMotion
from mios.skills.primitive import Primitive
from mios.skills.registry import default_registry
from mios.skills.result import S1, SE
from mios.types import Percept

DT = 0.001


def pose(x: float, y: float, z: float, yaw: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    T[:3, :3] = ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0))
    T[:3, 3] = (x, y, z)
    return T


class Plant:
    """A kinematic stand-in for robot + controller: the EE pose follows the command with a
    first-order lag (tau_s = 0 → perfectly), offset along z by F_ff / K_z. Below ``z_surface`` a
    spring ``k_env`` pushes back (static balance with the impedance), so the robot's wrench on the
    environment is F_z = -k_env (z_surface - z)."""

    def __init__(self, T0: np.ndarray, tau_s: float = 0.0, z_surface: float = -math.inf, k_env: float = 5e3):
        self.p = Percept()
        self.p.O_T_EE[...] = T0
        self.p.gripper_grasped = True
        self.tau_s = tau_s
        self.z_surface = z_surface
        self.k_env = k_env

    def step(self, c: Command) -> None:
        p = self.p
        if c.mode == "joint":
            p.q[...] = c.q_d
        else:
            # quasi-static impedance: the spring K (z_d - z) plus the push F_ff balances the surface
            K = float(c.K_x[2]) or 1e-9
            z_free = c.O_T_EE_d[2, 3] + c.F_ff[2] / K
            if z_free < self.z_surface:
                z_free = (K * c.O_T_EE_d[2, 3] + c.F_ff[2] + self.k_env * self.z_surface) / (K + self.k_env)
            target = np.array((c.O_T_EE_d[0, 3], c.O_T_EE_d[1, 3], z_free))
            alpha = 1.0 if self.tau_s <= 0 else DT / (self.tau_s + DT)
            p.O_T_EE[:3, 3] += alpha * (target - p.O_T_EE[:3, 3])
            p.O_T_EE[:3, :3] = c.O_T_EE_d[:3, :3]
            pen = self.z_surface - p.O_T_EE[2, 3]
            p.O_F_ext[...] = 0.0
            if pen > 0:
                p.O_F_ext[2] = -self.k_env * pen
            p.tau_ext[...] = 0.1 * p.O_F_ext[2]
        p.time_s += DT
        p.tick += 1


def run(skill, plant: Plant, t_limit_s: float = 30.0):
    commands = []
    while not skill.finished:
        c = skill.cycle(plant.p)
        commands.append(c.O_T_EE_d.copy())
        if plant.p.time_s > t_limit_s:
            raise AssertionError("skill did not terminate")
        plant.step(c)
    return skill.result, commands


REG = default_registry()


def test_move_walks_s0_spi_s1_and_arrives_exactly() -> None:
    goal = pose(0.5, 0.1, 0.3, yaw=0.4)
    skill = REG.create("move", {"Goal": goal}, {"dX_d": [0.3, 0.8]})
    plant = Plant(pose(0.3, 0.0, 0.5))
    assert skill.state == "s0"
    skill.cycle(plant.p)
    assert skill.state == "s_pi"
    res, commands = run(skill, plant)
    assert res.success and res.state == S1 and res.error is None
    assert np.allclose(commands[-2], goal, atol=1e-12)  # last command before the hold
    assert res.duration_s == pytest.approx(skill.motion.duration_s, abs=0.01)
    assert res.heuristic < 1e-9
    assert res.cost["time"] == pytest.approx(res.duration_s, abs=2e-3)
    assert res.performance == pytest.approx(res.cost["time"])  # default weights {time: 1}
    assert skill.command.stop
    d = res.to_dict()
    assert d["state"] == "s1" and d["error"] is None and d["primitives"] == ["move"]


def test_precondition_fails_cleanly_when_outside_roi() -> None:
    skill = REG.create("move", {"Goal": pose(0.5, 0, 0.3)}, {"roi_max_m": [1.0, 1.0, 0.4]})
    plant = Plant(pose(0.3, 0.0, 0.6))
    c = skill.cycle(plant.p)
    assert skill.state == SE and c.stop
    assert skill.result is not None and skill.result.error is not None
    assert skill.result.error.code == "precondition_failed"
    assert "outside the ROI" in skill.result.error.message
    assert np.allclose(c.O_T_EE_d, plant.p.O_T_EE)  # holds where it is: nothing moved


def test_t_max_leads_to_se_with_reason() -> None:
    skill = REG.create("move", {"Goal": pose(0.8, 0.0, 0.3)}, {"t_max_s": 0.5, "dX_d": [0.05, 0.5]})
    res, _ = run(skill, Plant(pose(0.3, 0.0, 0.3)))
    assert not res.success and res.state == SE
    assert res.error.code == "t_max_exceeded"
    assert res.duration_s == pytest.approx(0.5, abs=0.003)
    assert res.heuristic > 0.3


def test_f_max_exceeded_leads_to_se() -> None:
    # moving into a stiff surface: the force grows until f_max
    skill = REG.create("move", {"Goal": pose(0.3, 0.0, 0.0)}, {"f_max_N": 20.0})
    res, _ = run(skill, Plant(pose(0.3, 0.0, 0.2), z_surface=0.1, k_env=2e4))
    assert res.error is not None and res.error.code == "f_max_exceeded"
    assert "|f_ext|" in res.error.message and "> 20 N" in res.error.message
    assert res.cost["contact_force_max"] > 20.0


def test_leaving_roi_is_an_error() -> None:
    skill = REG.create("move", {"Goal": pose(0.3, 0.0, 0.9)}, {"roi_max_m": [1.0, 1.0, 0.6]})
    res, _ = run(skill, Plant(pose(0.3, 0.0, 0.3)))
    assert res.error.code == "roi_left"


def test_move_with_lag_settles_or_fails_with_no_success() -> None:
    res, _ = run(REG.create("move", {"Goal": pose(0.4, 0, 0.3)}), Plant(pose(0.3, 0, 0.3), tau_s=0.02))
    assert res.success
    # a plant that cannot follow (huge lag) ends in se: no_success after settle_s
    res, _ = run(REG.create("move", {"Goal": pose(0.4, 0, 0.3)}), Plant(pose(0.3, 0, 0.3), tau_s=50.0))
    assert res.error.code == "no_success"


def test_move_to_contact_stops_on_contact() -> None:
    skill = REG.create("move_to_contact", {"Goal": pose(0.3, 0.0, 0.0)}, {"f_contact_N": 5.0})
    plant = Plant(pose(0.3, 0.0, 0.2), z_surface=0.1)
    res, commands = run(skill, plant)
    assert res.success, res.error
    assert res.cost["contact_force_max"] >= 5.0
    assert 0.098 < plant.p.O_T_EE[2, 3] < 0.1
    assert np.allclose(commands[-2], commands[-3])  # the set-point stopped


def test_move_to_contact_without_contact_fails() -> None:
    skill = REG.create("move_to_contact", {"Goal": pose(0.3, 0.0, 0.15)}, {"v_contact_mps": 0.1})
    res, _ = run(skill, Plant(pose(0.3, 0.0, 0.2)))
    assert res.error.code == "no_success"


def test_joint_move_reaches_q_goal_from_object_property() -> None:
    q_goal = [0.1, -0.5, 0.0, -2.0, 0.0, 1.6, 0.7]
    skill = REG.create("MoveToPoseJoint", {"Goal": {"O_T_OB": np.eye(4), "q": q_goal}}, {"speed_factor": 0.5})
    plant = Plant(pose(0.3, 0, 0.3))
    plant.p.q[...] = (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)
    res, _ = run(skill, plant)
    assert res.success and np.allclose(plant.p.q, q_goal, atol=1e-12)
    assert skill.command.mode == "joint"


def test_insertion_walks_approach_contact_insert() -> None:
    container, approach = pose(0.5, 0.0, 0.05), pose(0.5, 0.0, 0.15)
    skill = REG.create("insertion", {"Container": container, "Approach": approach})
    # a rim at z = 0.1 that gives way after 0.3 s of wiggling (the jam releases)
    plant = Plant(pose(0.4, 0.0, 0.3), tau_s=0.005, z_surface=0.1)
    t_insert = None
    while not skill.finished:
        c = skill.cycle(plant.p)
        if skill.active is not None and skill.active.name == "insert":
            t_insert = plant.p.time_s if t_insert is None else t_insert
            if plant.p.time_s - t_insert > 0.3:
                plant.z_surface = -math.inf
        plant.step(c)
        assert plant.p.time_s < 20.0
    res = skill.result
    assert res.success, res.error
    assert res.primitives == ("approach", "contact", "insert")
    assert abs(plant.p.O_T_EE[2, 3] - 0.05) <= 0.002
    assert res.cost["contact_force_max"] >= 3.0


def test_insertion_requires_the_grasped_peg() -> None:
    skill = REG.create("insertion", {"Container": pose(0.5, 0, 0.05), "Approach": pose(0.5, 0, 0.15)})
    plant = Plant(pose(0.4, 0.0, 0.3))
    plant.p.gripper_grasped = False
    skill.cycle(plant.p)
    assert skill.result.error.code == "precondition_failed"


def test_insertion_insert_phase_pushes_and_wiggles() -> None:
    skill = REG.create(
        "insertion",
        {"Container": pose(0.5, 0, 0.05), "Approach": pose(0.5, 0, 0.105)},
        {
            "f_push_N": 4.0,
            "wiggle_a": [0, 0, 0, 1.0, 0.5, 0],
            "wiggle_f_Hz": [0, 0, 0, 2.0, 3.0, 0],
            "t_max_s": 3.0,
        },
    )
    plant = Plant(pose(0.5, 0.0, 0.105), z_surface=0.1, k_env=3e4)  # rim blocks: it keeps wiggling
    torques = []
    while not skill.finished and plant.p.time_s < 8.0:
        c = skill.cycle(plant.p)
        if not skill.finished and skill.active is not None and skill.active.name == "insert":
            torques.append(c.F_ff[3:5].copy())
            assert c.F_ff[2] == pytest.approx(-4.0)  # push along the hole (downward)
            assert c.K_x[2] == 500.0  # insertion stiffness
        plant.step(c)
    arr = np.array(torques)
    assert len(arr) > 1000
    # the rim never gives way: the skill keeps wiggling until t_max
    assert skill.result is not None and skill.result.error.code == "t_max_exceeded"
    assert skill.result.heuristic == pytest.approx(0.05, abs=0.003)
    assert arr[:, 0].max() == pytest.approx(1.0, abs=1e-3) and arr[:, 1].max() == pytest.approx(0.5, abs=1e-3)


def test_primitive_detects_two_pose_writers() -> None:
    a = CartesianMotion(pose(0.4, 0, 0.3), (0.1, 0.1), (0.5, 0.5), name="a")
    b = TwistMotion((0.01, 0, 0, 0, 0, 0), name="b")
    prim = Primitive("bad", [a, b])
    assert prim.conflict is not None and "'a' and 'b'" in prim.conflict and "pose" in prim.conflict


def test_skill_stops_on_contradicting_commands() -> None:
    class Bad(REG.get("move")):  # type: ignore[misc, valid-type]
        def graph(self, p):
            from mios.skills.primitive import ManipulationGraph

            # F_d (force PID) on z, but z is not under force control -> contradiction
            wrench = ConstantWrench((0, 0, -5.0, 0, 0, 0), force_controlled=True)
            wrench.configure = lambda c: None  # a buggy policy that forgets to flag its axis
            return ManipulationGraph([Primitive("bad", [wrench])])

    skill = Bad({"Goal": pose(0.6, 0, 0.3)})
    plant = Plant(pose(0.4, 0, 0.3))
    c = skill.cycle(plant.p)
    assert c.stop and skill.result.error.code == "command_contradiction"
    assert "axis z" in skill.result.error.message


def test_wrench_and_wiggle_are_additive() -> None:
    c = Command()
    p = Percept()
    prim = Primitive(
        "ok", [ConstantWrench((0, 0, -3, 0, 0, 0)), LissajousWrench((0, 0, 1, 0, 0, 0), 1.0, math.pi / 2)]
    )
    assert prim.conflict is None
    prim.initialize(p, 0.0, c)
    assert prim.get_command(p, 0.0, c) is None
    assert c.F_ff[2] == pytest.approx(-2.0)  # -3 + 1·sin(π/2)
    assert prim.get_command(p, 0.0, c) is None
    assert c.F_ff[2] == pytest.approx(-2.0)  # re-zeroed each cycle, not accumulated


def test_registry_validates_roles_and_parameters_before_moving() -> None:
    with pytest.raises(ValidationError) as e:
        REG.create("insertion", {"Container": pose(0.5, 0, 0.05)})
    assert e.value.field == "objects.Approach" and e.value.data["valid"] == ["Container", "Approach"]
    with pytest.raises(ValidationError) as e:
        REG.create("move", {"Goal": np.eye(4), "Target": np.eye(4)})
    assert e.value.field == "objects.Target" and e.value.data["valid"] == ["Goal"]
    with pytest.raises(ValidationError) as e:
        REG.create("move", {"Goal": np.eye(4)}, {"dX_d": [0.9, 0.5]})
    assert e.value.field == "dX_d" and "[0.001, 0.5]" in e.value.message
    with pytest.raises(ValidationError) as e:
        REG.create("fly", {})
    assert "move" in e.value.data["valid"]
    with pytest.raises(ValidationError):
        REG.create("move", {"Goal": np.full((4, 4), np.nan)})
    with pytest.raises(ValidationError) as e:
        REG.create("joint_move", {"Goal": np.eye(4)})
    assert "q_goal" in e.value.field
    with pytest.raises(ValidationError) as e:
        REG.create("move", {"Goal": np.eye(4)}, cost_weights={"beauty": 1.0})
    assert e.value.field == "cost.beauty"


def test_list_skills_shape_and_aliases() -> None:
    described = {d["skill"]: d for d in REG.describe_all()}
    assert set(described) >= {"move", "joint_move", "move_to_contact", "insertion"}
    assert described["insertion"]["objects"] == ["Container", "Approach"]
    p = described["insertion"]["parameters"]["wiggle_a"]
    assert set(p) >= {"default", "min", "max", "unit", "learnable"} and p["learnable"] is True
    assert len(p["default"]) == 6
    assert REG.resolve("MoveToPoseCart") == "move" and REG.resolve("MoveToContact") == "move_to_contact"
    assert REG.resolve("Insertion") == "insertion"


def test_performance_q_weights_are_normalised() -> None:
    skill = REG.create("move", {"Goal": pose(0.4, 0, 0.3)}, cost_weights={"time": 3.0, "contact_force": 1.0})
    res, _ = run(skill, Plant(pose(0.3, 0, 0.3)))
    assert res.performance == pytest.approx(0.75 * res.cost["time"] + 0.25 * res.cost["contact_force"])


def test_abort_holds_still_in_se() -> None:
    skill = REG.create("move", {"Goal": pose(0.6, 0, 0.3)})
    plant = Plant(pose(0.3, 0, 0.3))
    for _ in range(200):
        plant.step(skill.cycle(plant.p))
    c = skill.abort(plant.p)
    assert c.stop and skill.result.error.code == "stopped"
    assert np.allclose(c.O_T_EE_d, plant.p.O_T_EE) and not np.any(c.O_dP_EE_d)
