"""The skill: semantic layer of GGTWreP as a two-level state machine (thesis §3.1, Alg. 2).

Top level: s0 (initial) → s_π (policy state, runs the manipulation graph) → s1 (success) or
s_e (error). Transitions:

- s0 → s_e when an error condition or a precondition fails (C_pre = ∧ c_pre, incl. the default
  EE ∈ ROI), s0 → s_π otherwise (the first cycle);
- s_π → s_e when an error condition fires (C_err = ∨ c_err, incl. the defaults |f_ext| > f_max,
  EE ∉ ROI, t > t_max), when the active primitive's commands contradict, or when the graph ended
  in a terminal primitive without success;
- s_π → s1 when the success condition (C_suc = ∧ c_suc) holds and, unless
  ``terminate_on_success``, the graph reached its terminal primitive.

A concrete skill sets ``spec`` (type name, object roles, parameter specs) and implements the
abstract ``graph(Ω)`` and ``success_conditions(Ω)`` (and optionally more pre-/error conditions,
``_validate`` and the ``heuristic``). The call order:

1. ``__init__``: objects and parameters are checked against ``spec``, then ``_validate()``;
2. the first cycle (s0): ``preconditions(Ω)``, ``error_conditions(Ω)``, ``success_conditions(Ω)``,
   then ``graph(Ω)`` (so a condition that needs what ``graph`` builds reads it lazily); a
   ``SkillError`` from any of them ends the skill in s_e (``initialize_failed``);
3. every cycle in s_π: the active primitive's ``watches``, C_err (the skill's and the active
   primitive's ``errors``), C_suc, the transitions, the policies;
4. at termination: ``heuristic(Ω)`` (only if the graph was built) and the result.

X
its preallocated Command. On termination the command is the default PA (hold the pose where the
arm is) with ``stop = True``, and ``result`` holds the frozen :class:`SkillResult`.
"""

from __future__ import annotations

import logging
import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any, ClassVar

from mios.control.command import Command
from mios.errors import SkillError, ValidationError
from mios.skills import kernels as sk
from mios.skills.conditions import Condition, default_error_conditions, default_preconditions
from mios.skills.geometry import position_distance, rotation_angle_between
from mios.skills.parameters import ParameterSet
from mios.skills.primitive import ManipulationGraph, Primitive
from mios.skills.program import ConditionProgram
from mios.skills.result import S0, S1, S_PI, SE, CostAccumulator, ErrorReason, SkillResult, check_weights
from mios.skills.spec import SkillObject, SkillSpec, as_object
from mios.types import Percept, Vec

log = logging.getLogger("mios.skills")


class Skill(ABC):
    """Base class of all skills (see module docstring). Subclasses set ``spec``."""

    spec: ClassVar[SkillSpec]
    terminate_on_success: ClassVar[bool] = True
    # after the terminal primitive is done, wait this long (s) for the success condition
    settle_s: ClassVar[float] = 0.5

    def __init__(
        self,
        objects: Mapping[str, Any] | None = None,
        parameters: Mapping[str, Any] | ParameterSet | None = None,
        name: str | None = None,
        cost_weights: Mapping[str, float] | None = None,
    ) -> None:
        spec = self.spec
        given = dict(objects or {})
        unknown = sorted(set(given) - set(spec.roles))
        if unknown:
            raise ValidationError(
                f"objects.{unknown[0]}", f"unknown role for skill {spec.name}", valid=list(spec.roles)
            )
        missing = [r for r in spec.roles if r not in given]
        if missing:
            raise ValidationError(
                f"objects.{missing[0]}", f"skill {spec.name} needs this role", valid=list(spec.roles)
            )
        self.objects: Mapping[str, SkillObject] = MappingProxyType(
            {role: as_object(role, given[role]) for role in spec.roles}
        )
        if isinstance(parameters, ParameterSet):
            parameters = parameters.to_dict()
        self.params = ParameterSet(spec.parameters, parameters)
        self.cost_weights = check_weights(cost_weights)
        self.name = name or spec.name
        self.command = Command()
        self.state = S0
        self.result: SkillResult | None = None
        self.success = False
        self.active: Primitive | None = None
        self._graph: ManipulationGraph | None = None
        self._pre: list[Condition] = []
        self._err: list[Condition] = []
        self._suc: list[Condition] = []
        self._checks = ConditionProgram([], [])
        self._fast: Primitive | None = None  # the active primitive, if the cycle is one kernel call
        self._visited: list[str] = []
        self._costs = CostAccumulator()
        self._t_start = 0.0
        self._tick0: int | None = None  # Ω.tick at the first cycle: the skill clock's origin
        self._t_abs0 = 0.0  # Ω.time_s then (robot time, for the result)
        self._t_terminal_done: float | None = None
        self.given_parameters = frozenset(parameters or ())
        self._validate()

    # ---- hooks for concrete skills -------------------------------------------------------
    def _validate(self) -> None:  # noqa: B027 (an optional hook)
        """Cross-check parameters and objects at construction (raise ValidationError)."""

    @abstractmethod
    def graph(self, p: Percept) -> ManipulationGraph:
        """The manipulation graph from the first Ω (raise SkillError if it cannot start here)."""

    @abstractmethod
    def success_conditions(self, p: Percept) -> list[Condition]:
        """C_suc (all must hold), built at the first cycle, before ``graph``."""

    def preconditions(self, p: Percept) -> list[Condition]:
        return []

    def error_conditions(self, p: Percept) -> list[Condition]:
        return []

    def heuristic(self, p: Percept) -> float:
        """Distance to the goal (learning heuristic); by default 0."""
        return 0.0

    # ---- helpers ---------------------------------------------------------------------------
    def pose(self, role: str) -> Vec:
        return self.objects[role].O_T_OB

    @staticmethod
    def pose_distance(p: Percept, O_T_goal: Vec, rot_weight_m_per_rad: float = 0.1) -> float:
        """‖p_EE − p_goal‖ + w · ∠(R_EE, R_goal): a scalar goal distance (m)."""
        d = position_distance(p.O_T_EE, O_T_goal)
        return d + rot_weight_m_per_rad * rotation_angle_between(p.O_T_EE[:3, :3], O_T_goal[:3, :3])

    # ---- the real-time part (Alg. 2) ------------------------------------------------------
    @property
    def finished(self) -> bool:
        return self.state in (S1, SE)

    def clock(self, p: Percept) -> float:
        """The skill's time t, s, that its conditions and policies see: 0 at its first cycle, then
        the body's control periods since (Ω.tick). Counting periods instead of subtracting robot
        times keeps t bit-for-bit the same in every run of the skill: a difference of two large
        float times carries the rounding of their magnitude, and contact dynamics amplify such
        1e-13 s differences into visibly different trials (measured: 6e-5 rad at a task's end)."""
        if self._tick0 is None:
            self._tick0, self._t_abs0 = p.tick, p.time_s
        return (p.tick - self._tick0) * p.period_s

    def initialize(self, p: Percept) -> None:
        """Alg. 2 Initialize: build the graph and the conditions from Ω (at the first cycle)."""
        t = self.clock(p)
        self._t_start = t
        self.state = S0
        if not p.skill_input_intact():
            raise SkillError(
                "the percept's O_T_EE / O_F_ext / tau_ext / q arrays were rebound instead of updated "
                "in place; the compiled skill engine reads them from Percept.skill_input"
            )
        self.success = False
        self.result = None
        self._visited = []
        self._t_terminal_done = None
        prm = self.params
        roi_lo, roi_hi = tuple(prm.vector("roi_min_m")), tuple(prm.vector("roi_max_m"))
        self._pre = default_preconditions(roi_lo, roi_hi) + self.preconditions(p)
        self._err = default_error_conditions(
            prm.scalar("f_max_N"), prm.scalar("m_max_Nm"), roi_lo, roi_hi, prm.scalar("t_max_s")
        ) + self.error_conditions(p)
        self._suc = self.success_conditions(p)
        self._checks = ConditionProgram(self._err, self._suc)  # error + success checks, one call
        self._costs.bind(self._checks.costs)
        self._graph = self.graph(p)
        for cond in (*self._pre, *self._err, *self._suc):
            cond.initialize(p, t)
        self.command.hold(p)
        self.command.K_x[...] = prm.vector("K_x")
        self.command.mode = "cartesian"
        self._costs.reset(t)

    def cycle(self, p: Percept) -> Command:
        """One skill cycle: returns the command for this Ω (the skill's own, reused buffer)."""
        c = self.command
        state = self.state
        if state != S_PI:
            if state in (S1, SE):
                return c
            first = self._start(p)
            if first is not None:
                return first
        t = self.clock(p)
        if c.gripper is not None:
            c.gripper = None
        prim = self._fast
        if prim is not None:  # a compiled primitive: checks and step in one kernel call
            for latch in prim.watches:
                latch.watch(p, t)
            chk = self._checks
            for cond in chk.errors_python:
                if cond.check(p, t):  # the generic path reports it (or a compiled one first)
                    return self._cycle(p, t, c)
            for cond in prim.errors:
                if cond.check(p, t):
                    return self._cycle(p, t, c)
            # py_ok: may the kernel stop for success? Not once it is latched (the skill then waits
            # for its terminal primitive), else only if the Python success conditions hold too
            py_ok = 0 if self.success else 1
            if py_ok:
                for cond in chk.successes_python:
                    if not cond.check(p, t):
                        py_ok = 0
                        break
            g = float(p.gripper_grasped)
            r = sk.SKILL_STEP(chk.Q, prim.program, p.skill_input, g, float(t), c.buffer, py_ok)
            if r == -1:
                for pol in prim.side:  # gripper-only policies
                    pol.step(p, t, c)
                return c
            if r <= -10:
                return self._terminate(p, t, SE, "command_contradiction", prim.contradiction(-10 - r, c))
            # an error, success or the end of the primitive: the generic path below decides
            # (its checks at the same t repeat the kernel's idempotently)
        return self._cycle(p, t, c)

    def _cycle(self, p: Percept, t: float, c: Command) -> Command:
        """The generic s_π cycle (Alg. 2) for any mix of compiled and Python conditions/policies."""
        # the active primitive's latches first (success conditions may read them); costs, C_err
        # (any) and C_suc (all) of the compiled conditions in one call, then the rest
        active_now = self.active
        if active_now is not None:
            for latch in active_now.watches:
                latch.watch(p, t)
        chk = self._checks
        r = chk.check(p, t)
        if r >= 0:
            cond = chk.errors_compiled[r]
            cond.check(p, t)  # lets a fused condition say which of its parts fired
            return self._terminate(p, t, SE, cond.code, cond.reason(p, t))
        for cond in chk.errors_python:
            if cond.check(p, t):
                return self._terminate(p, t, SE, cond.code, cond.reason(p, t))
        if active_now is not None:
            for cond in active_now.errors:
                if cond.check(p, t):
                    return self._terminate(p, t, SE, cond.code, cond.reason(p, t))
        if not self.success:
            ok = r == -2
            if ok:
                for cond in chk.successes_python:
                    if not cond.check(p, t):
                        ok = False
                        break
            self.success = ok
        graph, active = self._graph, self.active
        if graph is None or active is None:
            raise SkillError(f"skill {self.name}: cycle in s_pi without an active primitive")
        if self.success and self.terminate_on_success:
            return self._terminate(p, t, S1)
        if graph.edges[active.name]:
            nxt = graph.next(active, p, t)
            if nxt is not None:
                self._enter(nxt, p, t)
                active = nxt
        elif active.done(p, t):  # the terminal primitive is done
            if self.success:
                return self._terminate(p, t, S1)
            if self._t_terminal_done is None:
                self._t_terminal_done = t
            if t - self._t_terminal_done >= self.settle_s:
                return self._terminate(
                    p,
                    t,
                    SE,
                    "no_success",
                    f"primitive {active.name!r} finished without meeting the success condition",
                )
        reason = active.get_command(p, t, c)
        if reason is not None:
            return self._terminate(p, t, SE, "command_contradiction", reason)
        return c

    def _start(self, p: Percept) -> Command | None:
        """s0: initialize, check C_pre and C_err, enter the initial primitive (s0 → s_π).
        Returns the terminating command if the skill cannot start, else None."""
        if self._graph is None:
            self._tick0 = None  # the clock starts now
        t = self.clock(p)
        if self._graph is None:
            try:
                self.initialize(p)
            except SkillError as exc:
                self._t_start = t
                self._costs.reset(t)
                return self._terminate(p, t, SE, "initialize_failed", exc.message)
        for cond in self._pre:
            if not cond.check(p, t):
                return self._terminate(p, t, SE, "precondition_failed", cond.reason(p, t))
        for cond in self._err:
            if cond.check(p, t):
                return self._terminate(p, t, SE, cond.code, cond.reason(p, t))
        self.state = S_PI
        self._enter(self._graph.nodes[self._graph.initial], p, t)  # type: ignore[union-attr]
        return None

    def abort(self, p: Percept, reason: str = "stopped by request", code: str = "stopped") -> Command:
        """Stop now (task stop): s_e with the given reason, holding the pose where the arm is."""
        if not self.finished:
            self._terminate(p, self.clock(p), SE, code, reason)
        return self.command

    def _enter(self, prim: Primitive, p: Percept, t: float) -> None:
        if self._graph is None:
            raise SkillError(f"skill {self.name}: no manipulation graph (initialize first)")
        self.command.K_x[...] = self.params.vector("K_x")
        self._graph.enter(prim, p, t, self.command)
        self.active = prim
        fast = prim.compiled and all(tr.condition is None for tr in self._graph.edges[prim.name])
        self._fast = prim if fast else None
        self._visited.append(prim.name)

    def _terminate(self, p: Percept, t: float, state: str, code: str = "", message: str = "") -> Command:
        c = self.command
        c.hold(p)
        c.stop = True
        self.state = state
        self.success = state == S1
        costs = self._costs.terms(t)
        h = self._safe_heuristic(p)
        self.result = SkillResult(
            skill=self.spec.name,
            name=self.name,
            success=self.success,
            state=state,
            error=None if state == S1 else ErrorReason(code, message),
            duration_s=max(0.0, t - self._t_start),
            cost=costs,
            heuristic=h,
            performance=sum(costs[k] * w for k, w in self.cost_weights.items()),
            t_start_s=self._t_abs0 + self._t_start,  # robot time
            t_end_s=self._t_abs0 + t,
            primitives=tuple(self._visited),
            parameters=self.params.to_dict(),
        )
        return c

    def _safe_heuristic(self, p: Percept) -> float:
        """``heuristic(Ω)`` for the result: inf for a skill whose graph was never built (it
        terminated in s0: the heuristic may read what ``graph`` sets), and inf (logged) if the
        heuristic raises — a result record is always written."""
        if self._graph is None:
            return math.inf
        try:
            h = float(self.heuristic(p))
        except Exception:
            log.exception("skill %s: heuristic failed; reported as inf", self.name)
            return math.inf
        return h if math.isfinite(h) else math.inf

    @classmethod
    def describe(cls) -> dict[str, Any]:
        return cls.spec.describe()
