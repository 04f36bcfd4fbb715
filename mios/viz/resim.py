"""Determinism: re-simulate a task from its scene seed, parameters and start state.

The source is a recording (``mios.task`` / ``mios.start`` metadata) or the start record the
daemon keeps in memory for every task (:mod:`mios.viz.seed`). The scene is rebuilt (same scene,
parameters and seed) and checked against the task's scene build (a fingerprint of the model),
MuJoCo's integration state at the task's first cycle (``mj_getState(mjSTATE_INTEGRATION)`` —
positions, velocities, warm-start accelerations, controls, equality activations such as the grasp
weld), the torque-rate limiters' memories, the sensing model's state and the gripper's grasp state
are restored, a fresh core loop starts from it, and the request runs with the task's objects and
skill defaults, cycle by cycle (``CoreLoop.step``, no threads). :func:`compare` lines the joint
trajectory up with the recorded ``/joint_states`` cycle by cycle; :func:`compare_result` checks
a re-run against the daemon's stored TaskResult.

What is not restored, and why a difference can remain: the controller pipeline starts fresh (in
the daemon it carried the idle hold's state into the task), and a gripper move under way at the
task's start is not re-run. The README states the tolerance reached.
"""

from __future__ import annotations

import contextlib
import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from mios.errors import ValidationError

MAX_CYCLES = 600_000  # 10 min of robot time


@dataclass(frozen=True)
class Comparison:
    cycles: int
    max_abs_q_rad: float
    rms_q_rad: float
    recorded_success: bool | None
    resimulated_success: bool
    time_offset_s: float  # first resimulated cycle time − first recorded cycle time

    def to_dict(self) -> dict[str, Any]:
        return self.__dict__.copy()


@dataclass
class Resimulation:
    """A re-run task: arm joint trajectory per cycle, sampled scene qpos, and its outcome."""

    t_s: np.ndarray  # (n,) robot time of every cycle
    q: np.ndarray  # (n, 7)
    qpos_t_s: np.ndarray  # (m,) robot time of the qpos samples (every ``qpos_every`` cycles)
    qpos: np.ndarray  # (m, nq)
    success: bool
    records: list[dict[str, Any]]
    duration_s: float  # as a TaskResult's `duration`
    metrics: dict[str, float]  # the scene's measurements at the end (a TaskResult's context.metrics)
    notes: tuple[str, ...] = ()  # what could not be restored


def as_seed(source: Any) -> Any:
    """A :class:`~mios.viz.seed.StartSeed` from a seed or a :class:`~mios.viz.reading.Recording`."""
    from mios.viz.seed import StartSeed

    return source if isinstance(source, StartSeed) else StartSeed.from_recording(source)


def rebuild(seed: Any) -> Any:
    """The recorded scene rebuilt, checked against the seed's build, in its start state."""
    import mujoco

    from mios.viz.scene_build import body_for
    from mios.viz.seed import model_fingerprint

    task = seed.task
    body = body_for(task)
    scene = (task.get("scene") or {}).get("scene")
    m = body.model
    if seed.fingerprint is not None and model_fingerprint(m) != seed.fingerprint:
        raise ValidationError(
            "task_uuid",
            f"task {task.get('task_uuid')} ran on a different build of scene {scene!r} (model "
            f"fingerprint {seed.fingerprint}, this release builds {model_fingerprint(m)}): it cannot be "
            "re-simulated faithfully; render it with the mios release that ran it",
        )
    spec, state, _ = seed.start_state()
    if state.size != mujoco.mj_stateSize(m, spec):
        raise ValidationError(
            "task_uuid",
            f"task {task.get('task_uuid')}'s start state ({state.size} values) does not fit scene "
            f"{scene!r} as this release builds it ({mujoco.mj_stateSize(m, spec)}): a different build",
        )
    return body


def resimulate(source: Any, qpos_every: int = 0, stop_after_s: float | None = None) -> Resimulation:
    """Re-run the task of ``source`` (a recording or a start seed) from its start state, cycle by
    cycle; ``qpos_every`` > 0 also samples the scene's qpos every that many cycles (rendering);
    ``stop_after_s`` stops it after that much robot time, as the daemon stopped it (a task that
    was stopped by request: its TaskResult's ``duration``)."""
    import mujoco

    from mios.core.loop import CoreLoop
    from mios.memory import Memory
    from mios.skills.kernels import warm_up as warm_up_skill_kernels
    from mios.skills.registry import default_registry
    from mios.tasks.activity import TaskActivity
    from mios.tasks.validation import prepare_task

    seed = as_seed(source)
    task = seed.task
    body = rebuild(seed)
    spec, state, t0 = seed.start_state()
    m, d = body.model, body.data
    notes = _restore_gripper(body, seed.start.get("gripper"))
    mujoco.mj_setState(m, d, state, spec)
    mujoco.mj_forward(m, d)
    # robot time as recorded: the body's own offset when the file has it (bit-identical times),
    # else from the start time (the start hook ran with the percept of the cycle before this state)
    offset = seed.time_offset()
    body._time_offset = offset if offset is not None else t0 + body.dt_s - float(d.time)
    lp = CoreLoop(body, warm_ups=(warm_up_skill_kernels,))
    torques = seed.start.get("torques") or {}
    sensing = getattr(body, "sensing", None)
    for arr, key in ((body._tau_prev, "body_tau_prev"), (body._tau_cmd, "body_tau_cmd"),
                     (lp.safety2._prev, "stage2_prev"),
                     (getattr(sensing, "blk", None), "sensing_blk")):  # fmt: skip
        if arr is not None and torques.get(key) is not None:
            arr[:] = torques[key]
    memory = Memory(str(task.get("robot") or "mios"))
    for name, rec in (task.get("objects") or {}).items():
        if rec:
            memory.set_object({k: v for k, v in rec.items() if v is not None} | {"name": name})
    for skill, params in (task.get("skill_defaults") or {}).items():
        memory.set_skill_defaults(skill, params)
    _, skills = prepare_task(task["request"], default_registry(), memory)
    act = TaskActivity(str(task.get("task_uuid")), skills)
    lp.start_activity(act)
    ts, qs, pts, pqs = [], [], [], []
    stop_at = MAX_CYCLES if stop_after_s is None else round(stop_after_s / body.dt_s)
    for k in range(MAX_CYCLES):
        if k >= stop_at:  # between cycles, as the daemon's stop_task does
            act.stop_requested = True
            lp.stop_activity("stopped by request")
            break
        lp.step()
        ts.append(lp.percept.time_s)
        qs.append(lp.percept.q.copy())
        if qpos_every > 0 and k % qpos_every == 0:
            pts.append(lp.percept.time_s)
            pqs.append(d.qpos.copy())
        if lp.activity is not act:
            break
    if qpos_every > 0 and pts and pts[-1] != ts[-1]:  # the last cycle too: the video ends where the task did
        pts.append(ts[-1])
        pqs.append(d.qpos.copy())
    records = [dict(r) for r in act.records]
    success = bool(records) and len(records) == len(skills) and all(r.get("success") for r in records)
    metrics: dict[str, float] = {}
    with contextlib.suppress(Exception):
        metrics = {str(k): float(v) for k, v in body.scene_metrics().items()}
    return Resimulation(
        t_s=np.array(ts),
        q=np.array(qs).reshape(len(qs), 7),
        qpos_t_s=np.array(pts),
        qpos=np.array(pqs).reshape(len(pqs), m.nq),
        success=success,
        records=records,
        # from the start record's time: the daemon started the task with the percept of the cycle
        # before the start state (a fresh loop reads its first percept from that state)
        duration_s=max(0.0, (act.t_end_s if records else lp.percept.time_s) - t0),
        metrics=metrics,
        notes=notes,
    )


def _restore_gripper(body: Any, g: dict[str, Any] | None) -> tuple[str, ...]:
    """The gripper's grasp state at the task's start (its Python state and the model fields it
    changes while it runs), so a task that starts after earlier grasps and releases re-runs the
    same. Before :func:`mujoco.mj_setState` (which restores the equality activations)."""
    sim = getattr(body, "gripper_sim", None)
    if g is None or sim is None:
        return () if g is None else ("the rebuilt body has no simulated gripper",)
    m = body.model
    for name in ("eq_data", "geom_conaffinity", "body_gravcomp", "actuator_forcerange"):
        arr = getattr(m, name)
        arr[...] = np.asarray(g[name], dtype=arr.dtype).reshape(arr.shape)
    blk = np.asarray(g["blk"], dtype=float)
    if blk.shape != sim._blk.shape:
        raise ValidationError(
            "recording",
            f"its grasp state has {blk.size} values, this version's grasp model {sim._blk.size}: "
            "it was recorded by another version of mios and cannot be re-simulated here",
        )
    sim._blk[:] = blk
    sim.pad_groove_rad = float(g.get("pad_groove_rad", math.pi))
    sim.grasped, sim._held = g["grasped"], g["held"]
    sim.grasp_force_N, sim.friction = g["grasp_force_N"], g["friction"]
    sim._target, sim._goal, sim._stall = g["target"], g["goal"], g["stall"]
    sim.lost_object = g["lost_object"]
    sim._req = None
    return ("a gripper move was under way at the start: it was not re-run",) if g.get("busy") else ()


def compare(path: str | os.PathLike[str]) -> Comparison:
    """Re-simulate the recording at ``path`` and compare its joint trajectory with the recorded one."""
    from mios.viz.reading import load

    rec = load(path, topics=("/joint_states",))
    t_rec, q_rec = rec.joint_trajectory()
    sim = resimulate(rec)
    t_sim, q_sim = sim.t_s, sim.q
    n = min(len(t_rec), len(t_sim))
    if n == 0:
        raise ValidationError("recording", "nothing to compare: no joint states")
    diff = q_sim[:n] - q_rec[:n]
    result = rec.result
    return Comparison(
        cycles=n,
        max_abs_q_rad=float(np.max(np.abs(diff))),
        rms_q_rad=float(np.sqrt(np.mean(diff**2))),
        recorded_success=None if result is None else bool(result.get("success")),
        resimulated_success=sim.success,
        time_offset_s=float(t_sim[0] - t_rec[0]),
    )


def compare_result(sim: Resimulation, result: dict[str, Any]) -> dict[str, Any]:
    """How a re-run agrees with the daemon's TaskResult: success, duration, per-skill durations,
    cost terms and the scene's end metrics (``context.metrics``), as absolute differences."""
    skills = [s for s in result.get("skills", []) if s.get("state") != "skipped"]
    cost_sim = _cost(sim.records)
    metrics = (result.get("context") or {}).get("metrics") or {}
    return {
        "success": (bool(result.get("success")), sim.success),
        "duration_s": abs(float(result.get("duration") or 0.0) - sim.duration_s),
        "skill_durations_s": [
            abs(float(a.get("duration") or 0.0) - float(b.get("duration") or 0.0))
            for a, b in zip(skills, sim.records, strict=False)
        ],
        "cost": {
            k: abs(float(v) - cost_sim.get(k, float("nan"))) for k, v in (result.get("cost") or {}).items()
        },
        "metrics": {k: abs(float(v) - sim.metrics.get(k, float("nan"))) for k, v in metrics.items()},
    }


def _cost(records: list[dict[str, Any]]) -> dict[str, float]:
    from mios.tasks.task import aggregate_cost

    return aggregate_cost(records)
