"""The core loop (thesis Alg. 1), one cycle at a time and free of threads and I/O.

    Ω ← UpdatePercept(Body.GetState())
    C ← ActiveSkill.SkillCycle(Ω)          (the running activity, or the idle hold)
    C ← SafetyStage1(C, Ω)
    τ ← ControllerPipeline.Step(Ω, C)
    τ ← SafetyStage2(τ, Ω); reflexes
    Body.Control(τ)

Any fault (non-finite command or torque, reflex, body error such as a joint limit, an exception
raised by the activity) stops the motion: the body's brakes engage, the activity is aborted with
the reason, and the loop is in the ``error`` mode until ``clear_error``. The loop itself never
raises out of ``step``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from mios.body.protocol import Body, CoastingBody
from mios.control.command import CARTESIAN, JOINT, Command
from mios.control.pipeline import ControllerPipeline
from mios.core.activity import Activity, HoldPose
from mios.core.input import InputProcessor
from mios.model.panda import PandaModel
from mios.safety.limits import SafetyLimits
from mios.safety.stage1 import CommandSafety
from mios.safety.stage2 import TorqueSafety
from mios.types import N_JOINTS, Percept

log = logging.getLogger("mios.core")

IDLE, EXECUTING, ERROR, LOCKED = "idle", "executing", "error", "locked"
SLOW_WARM_UP_S = 3.0  # a warm-up from the numba cache takes ~0.1 s; a compile ~20 s


@dataclass(frozen=True)
class Fault:
    code: str
    message: str

    def to_dict(self) -> dict[str, str]:
        return {"code": self.code, "message": self.message}


WarmUp = Callable[[], object]


class CoreLoop:
    """The cycle of Alg. 1 over one body. ``warm_ups`` are called once, before the first cycle, to
    load the compiled kernels of what the loop will run (e.g. :func:`mios.skills.warm_up_kernels`
    for the skill engine): the loop itself knows only its own stages."""

    def __init__(
        self,
        body: Body,
        model: PandaModel | None = None,
        limits: SafetyLimits | None = None,
        warm_ups: Sequence[WarmUp] = (),
    ) -> None:
        # the kernels load (or compile) here: the entry points of the input processor, the
        # controllers and both safety stages as they are built (mios.jit), then the warm-ups
        t0 = time.perf_counter()
        self.body = body
        self.model = model or PandaModel()
        self.limits = limits or SafetyLimits()
        dt = body.dt_s
        self.percept = Percept()
        self.input = InputProcessor(body, self.model)
        self.pipeline = ControllerPipeline(dt_s=dt)
        m = self.model
        self.safety1 = CommandSafety(self.limits, m.q_min, m.q_max, m.dq_max, dt_s=dt)
        self.safety2 = TorqueSafety(self.limits, m.q_min, m.q_max, m.tau_max, dt_s=dt)
        self.idle = HoldPose()
        self.activity: Activity = self.idle
        self.fault: Fault | None = None
        self.cycles = 0
        self.coasted = 0  # periods advanced by ``coast`` (no cycle ran)
        self._coasting_body: CoastingBody | None = body if isinstance(body, CoastingBody) else None
        self._zero_tau = np.zeros(N_JOINTS)  # what a stopped arm is sent (the brakes hold it)
        self._warm_up(warm_ups)
        took = time.perf_counter() - t0
        if took > SLOW_WARM_UP_S:
            log.warning(
                "compiled the control kernels in %.1f s: their numba cache was missing or stale "
                "(run `make warm` or `python -m mios.warm` after installing; see mios/warm.py)",
                took,
            )
        self.restart()

    # --- state -----------------------------------------------------------------------------------
    @property
    def mode(self) -> str:
        if self.fault is not None:
            return ERROR
        if self.percept.brakes_locked:
            return LOCKED
        return IDLE if self.activity is self.idle else EXECUTING

    def restart(self) -> None:
        """(Re)initialise every stage from the body's current state and hold still."""
        p = self.percept
        self.input.update(p)
        self.idle.start(p)
        self.activity = self.idle
        self.safety1.initialize(p, self.idle.command)
        self.pipeline.initialize(p)
        self.safety2.initialize()

    def _warm_up(self, warm_ups: Sequence[WarmUp]) -> None:
        """Load every compiled kernel of the cycle before the first one: a numba cache load takes
        ~5 ms a kernel, a cold compile seconds. The pure stages (input, stage 1, controllers,
        stage 2) run once, dry, in Cartesian and joint mode — the body is only read; ``restart``
        then resets them. The callers' ``warm_ups`` (the skill engine's kernels) run first, so
        neither the first cycle nor the first skill stalls the 1 kHz loop."""
        for warm_up in warm_ups:
            warm_up()
        p, cmd = self.percept, Command()
        self.input.update(p)
        cmd.hold(p)
        for mode in (JOINT, CARTESIAN):
            cmd.mode = mode
            self.safety1.initialize(p, cmd)
            self.safety1.filter(p, cmd)
            tau = self.pipeline.step(p, self.safety1.out)
            self.safety2.filter(p, tau)
            self.safety2.reflex(p)
            self.safety2.check(p, tau)
        self.safety1.clamped = 0
        self.safety1.last_violation = None

    def start_activity(self, activity: Activity) -> None:
        """Start ``activity`` now (the loop's thread only). The previous one is aborted."""
        if self.activity is not self.idle:
            self.activity.abort("superseded by a new activity")
        p = self.percept
        try:
            activity.start(p)
        except Exception as exc:  # a bad activity must not take the loop down
            activity.abort(f"failed to start: {exc}")
            log.exception("activity %s failed to start", getattr(activity, "name", "?"))
            return
        self.activity = activity

    def stop_activity(self, reason: str = "stopped") -> None:
        """End the running activity and hold the pose where the arm is now."""
        if self.activity is not self.idle:
            self.activity.abort(reason)
        self.idle.start(self.percept)
        self.activity = self.idle

    def set_fault(self, code: str, message: str) -> None:
        """Safe stop: error mode with the reason, brakes on, the activity aborted, idle hold.
        Never raises: a body or an activity that refuses its part is logged, and the rest of the
        stop still happens (the cycle then sends zero torque while in error)."""
        if self.fault is None:
            self.fault = Fault(code, message)
            log.error("safety stop: %s: %s", code, message)
        try:
            self.body.lock_brakes()
        except Exception:
            log.exception("the body refused to lock its brakes during a safety stop")
        act, self.activity = self.activity, self.idle
        if act is not self.idle:
            try:
                act.abort(f"{code}: {message}")
            except Exception:
                log.exception("activity %s failed to abort", getattr(act, "name", "?"))
        try:
            self.idle.start(self.percept)
        except Exception:
            log.exception("the idle hold failed to start")

    def clear_error(self) -> None:
        """Leave the error state; the arm holds where it is with brakes released."""
        self.fault = None
        self.body.clear_error()
        self.body.unlock_brakes()
        self.restart()

    # --- one cycle -------------------------------------------------------------------------------
    def step(self) -> None:
        self.cycles += 1
        p = self.percept
        try:
            self.input.update(p)
            if p.body_error is not None and self.fault is None:
                self.set_fault("body_error", p.body_error)
            if self.fault is not None or p.brakes_locked:
                self.body.control(self._zero_tau)
                return
            cmd = self._activity_command(p)
            reason = self.safety1.filter(p, cmd)
            if reason is not None:
                self.set_fault("invalid_command", reason)
                self.body.control(self._zero_tau)
                return
            tau = self.pipeline.step(p, self.safety1.out)
            reason = self.safety2.check(p, tau)  # filter, then reflexes
            if reason is not None:
                self.set_fault("reflex" if "reflex" in reason else "invalid_torque", reason)
            self.body.control(self.safety2.out)
        except Exception as exc:  # never let the 1 kHz loop die
            log.exception("core loop cycle failed")
            self.set_fault("internal_error", f"{type(exc).__name__}: {exc}")  # never raises
            try:
                self.body.control(self._zero_tau)
            except Exception:
                log.exception("body refused the stop command")

    def coast(self, periods: int) -> bool:
        """Advance ``periods`` control periods without running the cycle, where that changes
        nothing: the loop holds still (idle, locked or in error) and the body is at rest (a
        simulated body's ``at_rest``/``coast``, :mod:`mios.body.rest`). The percept is read again
        (robot time, a fresh sensor reading). Returns False, doing nothing, where the loop must
        step instead (a running activity, a body in motion, a body that cannot coast: a real arm)."""
        body = self._coasting_body
        if body is None or periods <= 0 or self.activity is not self.idle or not body.at_rest:
            return False
        try:
            # as ``periods`` cycles would leave it: the percept read at the start of the last
            # period (a cycle reads, then steps), the body at its end
            body.coast(periods - 1)
            self.input.update(self.percept, body.read_at_rest)
            body.coast(1)
            self.coasted += periods
        except Exception as exc:  # as in step: never raise out of the loop's own calls
            log.exception("core loop coast failed")
            self.set_fault("internal_error", f"{type(exc).__name__}: {exc}")
        return True

    def _activity_command(self, p: Percept) -> Command:
        act = self.activity
        if act is self.idle:
            return self.idle.command
        try:
            cmd = act.cycle(p)
        except Exception as exc:
            log.exception("activity %s raised", act.name)
            try:
                act.abort(f"{type(exc).__name__}: {exc}")
            except Exception:
                log.exception("activity %s failed to abort", act.name)
            cmd = None
        if cmd is None or act.finished:
            self.idle.start(p)
            self.activity = self.idle
            return self.idle.command
        if cmd.gripper is not None:
            try:
                self.body.gripper(cmd.gripper)
            except Exception as exc:
                act.abort(f"gripper refused: {exc}")
            cmd.gripper = None
        if cmd.stop:
            self.stop_activity("stopped by its own command check")
            return self.idle.command
        return cmd
