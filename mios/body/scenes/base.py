"""Parametric scenes: what a scene adds to the Panda plant, how it resets, what it measures.

A scene is a plain object with ``name``, ``defaults`` (its parameters), ``build(spec, params)``
(adds geometry to the ``MjSpec``), ``initial(model, params)`` (arm configuration, gripper width,
which object starts grasped), ``place(model, data, params, rng)`` (per-reset placement: random
offsets from the seed) returning the taught object poses, and ``metrics(model, data)`` (physical
success measures such as peg depth). Geometry parameters force a recompile; the rest is applied
to the compiled model in place.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import mujoco
import numpy as np

from mios.errors import ValidationError

TABLE_TOP_Z = 0.0  # the robot stands on the table; its base frame is on the table surface
ENV_CONTYPE = 1
ENV_CONAFFINITY = 3  # touched by robot links (bit 1) and fingers (bit 2)
HELD_CONAFFINITY = 1  # a held object ignores the fingers that hold it


@dataclass(frozen=True)
class ParamSpec:
    default: float
    min: float
    max: float
    unit: str
    geometry: bool = False  # changing it needs a recompile
    doc: str = ""


@dataclass(frozen=True)
class SceneObjectPose:
    """A taught object of a scene: its pose in the base frame and free-form properties."""

    name: str
    O_T_OB: tuple[float, ...]  # 16, column-major
    properties: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class InitialState:
    q: tuple[float, ...]  # (7,) arm configuration, rad
    gripper_width_m: float
    grasped: str | None = None  # body name held at start (held by friction in the gripper)
    grasp_force_N: float = 70.0  # the force it is held with


#: parameters every scene has (merged into each scene's own by `all_params`)
COMMON_PARAMS: dict[str, ParamSpec] = {
    "sensor_noise": ParamSpec(
        1.0,
        0.0,
        10.0,
        "1",
        doc="scale of the force/torque sensing model (mios.body.sensing): 1 = the Panda's datasheet "
        "figures, 0 = ideal sensing",
    ),
    "pad_groove_deg": ParamSpec(
        180.0,
        60.0,
        180.0,
        "deg",
        doc="included angle of a V-groove in the fingertip pads (mios.body.grasp): 180 = the Franka "
        "Hand's flat pads; a groove holds round parts along two lines per pad",
    ),
}


class Scene(Protocol):
    name: str
    params: dict[str, ParamSpec]
    graspable: tuple[str, ...]

    def build(self, spec: mujoco.MjSpec, p: dict[str, float]) -> None: ...

    def initial(self, p: dict[str, float]) -> InitialState: ...

    def place(
        self, model: mujoco.MjModel, data: mujoco.MjData, p: dict[str, float], rng: np.random.Generator
    ) -> dict[str, Any]: ...

    def objects(self, p: dict[str, float]) -> list[SceneObjectPose]: ...

    def metrics(self, model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, float]: ...


def all_params(scene: Scene) -> dict[str, ParamSpec]:
    """The scene's own parameters and the common ones (`COMMON_PARAMS`)."""
    return {**COMMON_PARAMS, **scene.params}


def resolve_params(scene: Scene, overrides: dict[str, Any] | None) -> dict[str, float]:
    """Defaults merged with overrides; unknown names or out-of-range values raise ValidationError."""
    specs = all_params(scene)
    out = {k: v.default for k, v in specs.items()}
    for key, value in (overrides or {}).items():
        spec = specs.get(key)
        if spec is None:
            raise ValidationError(
                f"overrides.{key}", f"unknown parameter of scene {scene.name!r}", valid=sorted(specs)
            )
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise ValidationError(f"overrides.{key}", "must be a finite number", valid=[spec.min, spec.max])
        if not spec.min <= value <= spec.max:
            raise ValidationError(
                f"overrides.{key}",
                f"{value} is out of range [{spec.min}, {spec.max}] {spec.unit}",
                valid=[spec.min, spec.max],
            )
        out[key] = float(value)
    return out


def describe_params(scene: Scene, values: dict[str, float]) -> dict[str, Any]:
    return {
        k: {"value": values[k], "default": s.default, "min": s.min, "max": s.max, "unit": s.unit}
        for k, s in all_params(scene).items()
    }


def add_table(spec: mujoco.MjSpec, friction: float = 0.5) -> None:
    table = spec.worldbody.add_geom()
    table.name = "table"
    table.type = mujoco.mjtGeom.mjGEOM_BOX
    table.size = np.array([1.0, 1.0, 0.02])
    table.pos = np.array([0.3, 0.0, TABLE_TOP_Z - 0.02])
    table.friction = np.array([friction, 0.005, 0.0001])
    table.contype = ENV_CONTYPE
    table.conaffinity = ENV_CONAFFINITY
    table.rgba = np.array([0.6, 0.5, 0.4, 1.0])


def add_box(
    body: mujoco.MjsBody,
    name: str,
    half: tuple[float, float, float],
    pos: tuple[float, float, float],
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0),
    friction: float = 0.3,
) -> mujoco.MjsGeom:
    g = body.add_geom()
    g.name = name
    g.type = mujoco.mjtGeom.mjGEOM_BOX
    g.size = np.array(half)
    g.pos = np.array(pos)
    g.quat = np.array(quat)
    g.friction = np.array([friction, 0.005, 0.0001])
    g.contype = ENV_CONTYPE
    g.conaffinity = ENV_CONAFFINITY
    g.condim = 4
    return g


def quat_z(angle: float) -> tuple[float, float, float, float]:
    return (math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2))


def quat_mul(a: tuple[float, ...], b: tuple[float, ...]) -> tuple[float, float, float, float]:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    )


def pose_col_major(R: np.ndarray, p: np.ndarray) -> tuple[float, ...]:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return tuple(float(x) for x in T.T.ravel())


#: EE orientation pointing straight down (gripper z axis = -z of the base), fingers along y.
R_DOWN = np.diag([1.0, -1.0, -1.0])


@functools.cache
def ik_down(x: float, y: float, z: float) -> tuple[float, ...]:
    """Arm configuration (7,) with the TCP at (x, y, z) pointing down (cached: scenes reuse it)."""
    from mios.model.panda import Q_READY, PandaModel

    T = np.eye(4)
    T[:3, :3] = R_DOWN
    T[:3, 3] = [x, y, z]
    return tuple(float(v) for v in PandaModel().ik(T, Q_READY))
