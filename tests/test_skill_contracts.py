"""The extension contracts of the skill engine: abstract hooks, the ``mios.skills`` facade, and
conditions declared on the primitive they belong to (``Primitive(errors=…, watches=…)``)."""

from __future__ import annotations

import numpy as np
import pytest

import mios.skills as ms
from mios.control.command import Command
from mios.skills.result import S1, SE
from mios.types import Percept


def test_the_hooks_are_abstract() -> None:
    class NoGraph(ms.Skill):
        spec = ms.SkillSpec(name="no_graph", roles=(), parameters=ms.COMMON_PARAMETERS)

        def success_conditions(self, p: Percept) -> list[ms.Condition]:
            return []

    class NoStep(ms.Policy):
        pass

    class NoCheck(ms.Condition):
        pass

    for cls in (NoGraph, NoStep, NoCheck):
        with pytest.raises(TypeError, match="abstract"):
            cls()


def test_the_facade_exports_what_a_skill_author_needs() -> None:
    for name in ("Skill", "SkillSpec", "ParamSpec", "Primitive", "ManipulationGraph", "Transition",
                 "Policy", "CompiledPolicy", "CartesianMotion", "Condition", "Predicate", "Latched",
                 "PoseReached", "default_registry", "SkillActivity", "warm_up_kernels",
                 "MIOS_SKILL_ALIASES"):  # fmt: skip
        assert name in ms.__all__ and getattr(ms, name) is not None
    assert ms.MIOS_SKILL_ALIASES["MoveToPoseCart"] == "move"
    assert ms.default_registry().resolve("TaxInsertion") == "insertion"  # the one alias table
    with pytest.raises(AttributeError):
        _ = ms.NoSuchThing  # type: ignore[attr-defined]


class _Wait(ms.Policy):
    def __init__(self, duration_s: float) -> None:
        super().__init__("wait")
        self.duration_s = duration_s

    def step(self, p: Percept, t: float, c: Command) -> None:
        pass

    def done(self, p: Percept, t: float) -> bool:
        return t - self.t_start_s >= self.duration_s


class _TwoPhases(ms.Skill):
    """Phase a watches for a grasp; phase b refuses an opened gripper (its own error)."""

    spec = ms.SkillSpec(name="two_phases", roles=(), parameters=ms.COMMON_PARAMETERS)
    terminate_on_success = False

    def graph(self, p: Percept) -> ms.ManipulationGraph:
        self.seen = ms.Latched(ms.Predicate(lambda p, t: p.gripper_grasped, "grasp", "grasp seen"))
        wide = ms.Predicate(lambda p, t: p.gripper_width_m > 0.05, "too_wide", "opened in phase b")
        return ms.ManipulationGraph(
            [
                ms.Primitive("a", [_Wait(0.02)], watches=[self.seen]),
                ms.Primitive("b", [_Wait(0.02)], errors=[wide]),
            ]
        )

    def success_conditions(self, p: Percept) -> list[ms.Condition]:
        return [ms.Predicate(lambda p, t: self.seen.latched, "seen", "the grasp was seen in a")]


def _run(skill: ms.Skill, grasped_in: str, wide_in: str) -> ms.Skill:
    p = Percept()
    p.O_T_EE[:3, 3] = (0.4, 0.0, 0.3)
    p.O_T_EE[:3, :3] = np.diag([1.0, -1.0, -1.0])
    for k in range(2000):  # settle_s (0.5 s) after the terminal primitive, at most
        p.time_s, p.tick = k * 0.001, k
        phase = skill.active.name if skill.active is not None else ""
        p.gripper_grasped = phase == grasped_in
        p.gripper_width_m = 0.08 if phase == wide_in else 0.02
        skill.cycle(p)
        if skill.finished:
            break
    return skill


def test_primitive_conditions_apply_only_while_their_primitive_is_active() -> None:
    ok = _run(_TwoPhases(), grasped_in="a", wide_in="a")  # wide in a: not b's business
    assert ok.result is not None and ok.result.state == S1, ok.result
    missed = _run(_TwoPhases(), grasped_in="b", wide_in="")  # a grasp in b is not watched
    assert missed.result is not None and missed.result.state == SE
    assert missed.result.error is not None and missed.result.error.code == "no_success"
    failed = _run(_TwoPhases(), grasped_in="a", wide_in="b")
    assert failed.result is not None and failed.result.error is not None
    assert failed.result.error.code == "too_wide" and failed.result.primitives == ("a", "b")
