"""Every task's re-simulation seed, captured at its first cycle and kept in the daemon's memory.

A recording (:mod:`mios.viz.recorder`) holds what :mod:`mios.viz.resim` needs to re-run its task;
a task that was not recorded keeps the same "seed" in memory, so ``mios render --task UUID`` can
re-simulate and render any finished task of a simulated daemon.

Threads: :meth:`StartSeeds.on_task_start` is the task engine's start hook (loop thread, just
before the task's first cycle): it copies MuJoCo's integration state (``mj_getState``), the
torque-rate limiters' memories, the force/torque sensing model's state, the gripper's grasp state
(Python and the model fields it changes at run time) and the robot-time offset — a few small
array copies, once per task (:attr:`StartSeeds.capture_ns` keeps the last costs; the README
gives the figure). The engine's ``started`` event (engine thread) then adds the task's metadata
(scene, seed, parameters, placement, request, the objects' poses, skill defaults, the scene
build's fingerprint) and writes the document with :meth:`Memory.put_task_start` (kind
``task_starts``, written to the long-term store between tasks like results).

The document (:data:`FORMAT` 1, JSON; ~10 kB on the insertion scene, refused above
:data:`mios.memory.documents.MAX_TASK_START_BYTES`): ``task_uuid``, ``format``, ``simulated``
(false on a body that is not MuJoCo: nothing to re-run), ``robot``, ``mode``, ``dt_s``,
``task_json`` (JSON text of ``scene``, ``request``, ``objects``, ``skill_defaults``), ``model``
(``nq``, ``nbody``, ``fingerprint``) and ``start`` (``state_spec``, ``state`` base64 float64, ``time_s``,
``time_offset_s``, ``torques``, ``gripper``).
"""

from __future__ import annotations

import base64
import collections
import hashlib
import json
import logging
import threading
import time
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

log = logging.getLogger("mios.viz")
FORMAT = 1
STATE_SPEC = int(mujoco.mjtState.mjSTATE_INTEGRATION)


def _floats(a: Any) -> list[float] | None:
    return None if a is None else [float(x) for x in np.asarray(a).ravel()]


def model_fingerprint(model: Any, mesh_digest: bytes | None = None) -> str:
    """A hash of what defines a scene build: sizes, tree, masses, joints, geoms, meshes, options.

    Leaves out the fields the simulation changes while it runs (the gripper's weld data, contact
    affinities, gravity compensation, force ranges), so a daemon's model and a freshly built one
    of the same scene, parameters and seed have the same fingerprint; a changed scene does not."""
    h = hashlib.sha256()
    sizes = (model.nq, model.nv, model.nu, model.nbody, model.njnt, model.ngeom, model.nsite, model.neq,
             model.nmesh, model.nmeshvert)  # fmt: skip
    h.update(np.asarray(sizes, dtype=np.int64).tobytes())
    for name in (
        "body_parentid", "body_pos", "body_quat", "body_mass", "body_inertia", "body_ipos",
        "jnt_type", "jnt_range", "jnt_axis", "dof_damping", "dof_armature",
        "geom_type", "geom_bodyid", "geom_size", "geom_pos", "geom_quat", "geom_friction",
        "site_pos", "eq_type", "actuator_gainprm",
    ):  # fmt: skip
        h.update(name.encode())
        h.update(np.ascontiguousarray(getattr(model, name)).tobytes())
    h.update(mesh_digest if mesh_digest is not None else _mesh_digest(model))
    h.update(np.asarray([model.opt.timestep, *model.opt.gravity]).tobytes())
    return h.hexdigest()[:32]


def _mesh_digest(model: Any) -> bytes:
    return hashlib.sha256(np.ascontiguousarray(model.mesh_vert).tobytes()).digest()


def capture_start(lp: Any, body: Any) -> dict[str, Any]:
    """The numeric start state (loop thread, at a task's first cycle). Arrays are copies."""
    m, d = body.model, body.data
    state = np.empty(mujoco.mj_stateSize(m, STATE_SPEC))
    mujoco.mj_getState(m, d, state, STATE_SPEC)
    g = getattr(body, "gripper_sim", None)
    gripper: dict[str, Any] | None = None
    if g is not None:
        gripper = {
            "grasped": g.grasped,
            "held": g._held,
            "grasp_force_N": float(g.grasp_force_N),
            "friction": float(g.friction),
            "pad_groove_rad": float(g.pad_groove_rad),
            "target": float(g._target),
            "goal": float(g._goal),
            "stall": int(g._stall),
            "lost_object": bool(g.lost_object),
            "busy": g._req is not None,  # a gripper move under way: not restored (reported)
            "blk": g._blk.copy(),
            "eq_data": m.eq_data.copy(),
            "geom_conaffinity": m.geom_conaffinity.copy(),
            "body_gravcomp": m.body_gravcomp.copy(),
            "actuator_forcerange": m.actuator_forcerange.copy(),
        }
    sensing = getattr(body, "sensing", None)
    return {
        "state_spec": STATE_SPEC,
        "state": state,
        "time_s": float(lp.percept.time_s),
        # the sim body's robot-time offset (resets keep robot time monotonic): with it, a
        # re-simulation computes bit-identical percept times
        "time_offset_s": float(getattr(body, "_time_offset", 0.0)),
        # torque-rate limiter memories (body and safety stage 2): the idle hold's last torque
        "torques": {
            "body_tau_prev": _copy(getattr(body, "_tau_prev", None)),
            "body_tau_cmd": _copy(getattr(body, "_tau_cmd", None)),
            "stage2_prev": _copy(getattr(getattr(lp, "safety2", None), "_prev", None)),
            # the force/torque sensing model's state (filter, bias, index into its noise buffer)
            "sensing_blk": _copy(getattr(sensing, "blk", None)),
        },
        "gripper": gripper,
        "nq": int(m.nq),
        "nbody": int(m.nbody),
        "model": m,  # for the fingerprint, computed off the loop thread
    }


def _copy(a: Any) -> np.ndarray | None:
    return None if a is None else np.array(a, dtype=float)


def start_json(start: dict[str, Any]) -> dict[str, Any]:
    """The JSON form of :func:`capture_start`'s record (base64 state, lists)."""
    g = start.get("gripper")
    return {
        "state_spec": int(start["state_spec"]),
        "state": base64.b64encode(np.asarray(start["state"], dtype="<f8").tobytes()).decode(),
        "time_s": float(start["time_s"]),
        "time_offset_s": float(start["time_offset_s"]),
        "torques": {k: _floats(v) for k, v in start["torques"].items()},
        "gripper": None
        if g is None
        else {k: (_floats(v) if isinstance(v, np.ndarray) else v) for k, v in g.items()},
    }


def task_metadata(task: Any, body: Any, memory: Any) -> dict[str, Any]:
    """Scene (name, seed, parameters, placement, objects), the request, the objects the request
    uses (as memory holds them now) and the robot's skill defaults. Off the loop thread."""
    request = [r.to_dict() for r in task.requests]
    objects: dict[str, Any] = {}
    for r in task.requests:
        for name in r.objects.values():
            try:
                objects[name] = memory.get_object(name).to_dict()
            except Exception:
                objects[name] = None
    scene: dict[str, Any] = {}
    scene_info = getattr(body, "scene_info", None)
    if scene_info is not None:
        scene = scene_info()
    try:
        defaults = dict(memory.skill_defaults())
    except Exception:
        defaults = {}
    return {"scene": scene, "request": request, "objects": objects, "skill_defaults": defaults}


@dataclass(frozen=True)
class StartSeed:
    """What :func:`mios.viz.resim.resimulate` needs: the task (as a recording's ``mios.task``
    metadata: ``task_uuid``, ``robot``, ``scene``, ``request``, ``objects``, ``skill_defaults``),
    the start state record (JSON form) and the scene build's fingerprint (None: not checked)."""

    task: dict[str, Any]
    start: dict[str, Any]
    fingerprint: str | None = None
    source: str = ""

    def start_state(self) -> tuple[int, np.ndarray, float]:
        state = np.frombuffer(base64.b64decode(self.start["state"]), dtype="<f8").copy()
        return int(self.start["state_spec"]), state, float(self.start["time_s"])

    def time_offset(self) -> float | None:
        v = self.start.get("time_offset_s")
        return None if v is None else float(v)

    @classmethod
    def from_recording(cls, rec: Any) -> StartSeed:
        """From a :class:`~mios.viz.reading.Recording` (its ``mios.task`` / ``mios.start``)."""
        from mios.errors import ValidationError

        md = rec.metadata.get("mios.start")
        if md is None:
            raise ValidationError(
                "recording", f"{rec.path} has no mios.start metadata (not a mios recording)"
            )
        start: dict[str, Any] = {
            "state_spec": int(md["state_spec"]),
            "state": md["state"],
            "time_s": float(md["time_s"]),
            "torques": json.loads(md.get("torques", "{}")),
        }
        if "time_offset_s" in md:
            start["time_offset_s"] = float(md["time_offset_s"])
        if "gripper" in md:
            start["gripper"] = json.loads(md["gripper"])
        return cls(rec.task, start, md.get("fingerprint"), source=str(rec.path))

    @classmethod
    def from_document(cls, doc: dict[str, Any]) -> StartSeed:
        """From the memory's ``task_starts`` document (:meth:`StartSeeds.document`)."""
        from mios.errors import ValidationError

        uuid = doc.get("task_uuid")
        if not doc.get("simulated", True):
            raise ValidationError(
                "task_uuid",
                f"task {uuid} ran on a {doc.get('body', 'real')} body, not in MuJoCo: there is no "
                "simulation to re-run (record it with a camera, or run it on a simulated daemon)",
            )
        if int(doc.get("format", 0)) != FORMAT:
            raise ValidationError(
                "task_uuid", f"task {uuid}'s start record has format {doc.get('format')!r}", valid=[FORMAT]
            )
        task = json.loads(doc["task_json"])
        task["task_uuid"] = uuid
        task["robot"] = doc.get("robot")
        return cls(task, dict(doc["start"]), (doc.get("model") or {}).get("fingerprint"), source="memory")


class StartSeeds:
    """Captures the re-simulation seed of every task of one daemon and stores it in memory."""

    def __init__(self, body: Any, engine: Any, memory: Any, robot: str = "mios", mode: str = "") -> None:
        self.body, self.engine, self.memory = body, engine, memory
        self.robot, self.mode = robot, mode
        self.simulated = hasattr(body, "model") and hasattr(body, "data")
        self._pending: dict[str, dict[str, Any]] = {}
        self._lock = threading.Lock()
        self._meshes: dict[int, tuple[Any, bytes]] = {}
        self.capture_ns: collections.deque[int] = collections.deque(maxlen=1000)
        self.last: tuple[str, dict[str, Any]] | None = None  # (task uuid, start) of the last capture
        self.stored = 0
        self._unsubscribe: Any = None

    def start(self) -> None:
        self.engine.on_task_start.insert(0, self.on_task_start)
        self._unsubscribe = self.engine.subscribe(self._on_event)

    def close(self) -> None:
        if self._unsubscribe is not None:
            self._unsubscribe()
            self._unsubscribe = None
        if self.on_task_start in self.engine.on_task_start:
            self.engine.on_task_start.remove(self.on_task_start)

    # --- loop thread -------------------------------------------------------------------------------
    def on_task_start(self, lp: Any, task: Any) -> None:
        t0 = time.perf_counter_ns()
        start = capture_start(lp, self.body) if self.simulated else None
        if start is not None:
            self.last = (task.uuid, start)
        with self._lock:
            self._pending[task.uuid] = {"start": start}
        self.capture_ns.append(time.perf_counter_ns() - t0)

    # --- engine thread -----------------------------------------------------------------------------
    def _on_event(self, event: Any) -> None:
        if event.kind not in ("started", "finished"):
            return
        with self._lock:
            pending = self._pending.pop(event.task_uuid, None)
        if pending is None or event.kind != "started":
            return  # refused before it started (no "started" event): nothing ran
        task = self.engine.task(event.task_uuid)
        if task is None:
            return
        try:
            self.memory.put_task_start(self.document(task, pending["start"]))
            self.stored += 1
        except Exception:
            log.exception("task %s: the re-simulation seed was not stored", event.task_uuid)

    def document(self, task: Any, start: dict[str, Any] | None) -> dict[str, Any]:
        doc: dict[str, Any] = {
            "task_uuid": task.uuid,
            "format": FORMAT,
            "robot": self.robot,
            "mode": self.mode,
        }
        if start is None:
            return doc | {"simulated": False, "body": type(self.body).__name__}
        model = start["model"]
        return doc | {
            "simulated": True,
            "dt_s": float(self.body.dt_s),
            # JSON text: object, skill and parameter names may hold characters MongoDB keys cannot
            "task_json": json.dumps(task_metadata(task, self.body, self.memory), default=str),
            "model": {"nq": start["nq"], "nbody": start["nbody"], "fingerprint": self.fingerprint(model)},
            "start": start_json(start),
        }

    def fingerprint(self, model: Any) -> str:
        """:func:`model_fingerprint` (the meshes' hash once per compiled model)."""
        got = self._meshes.get(id(model))
        if got is None or got[0] is not model:
            got = (model, _mesh_digest(model))
            self._meshes = {id(model): got}
        return model_fingerprint(model, got[1])
