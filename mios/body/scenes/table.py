"""The `table` scene: the arm above an empty table (force-control and free-motion tests)."""

from __future__ import annotations

from typing import Any, ClassVar

import mujoco
import numpy as np

from mios.body.scenes.base import InitialState, ParamSpec, SceneObjectPose, add_table
from mios.model.panda import Q_READY


class TableScene:
    name = "table"
    graspable: tuple[str, ...] = ()
    params: ClassVar[dict[str, ParamSpec]] = {"friction": ParamSpec(0.5, 0.05, 1.5, "1")}

    def build(self, spec: mujoco.MjSpec, p: dict[str, float]) -> None:
        add_table(spec, friction=p["friction"])

    def initial(self, p: dict[str, float]) -> InitialState:
        return InitialState(q=tuple(float(v) for v in Q_READY), gripper_width_m=0.0)

    def place(
        self, model: mujoco.MjModel, data: mujoco.MjData, p: dict[str, float], rng: np.random.Generator
    ) -> dict[str, Any]:
        model.geom_friction[model.geom("table").id, 0] = p["friction"]
        return {}

    def objects(self, p: dict[str, float]) -> list[SceneObjectPose]:
        return []

    def metrics(self, model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, float]:
        return {}
