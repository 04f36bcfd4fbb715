"""Where the Panda description lives: the URDF and meshes of the PyPI package `example-robot-data`.

Both consumers use the same file: Pinocchio builds the controller's model from it and MuJoCo
compiles the plant from it (see :mod:`mios.body.panda_mjcf`).
"""

from __future__ import annotations

import functools
import importlib.metadata
import re
from pathlib import Path

from mios.errors import ModelError

_ROBOTS = "cmeel.prefix/share/example-robot-data/robots"
PANDA_URDF_REL = "panda_description/urdf/panda.urdf"
ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
TCP_FRAME = "panda_hand_tcp"
FLANGE_FRAME = "panda_link8"


@functools.cache
def robots_dir() -> Path:
    """The folder holding `panda_description/` (raises ModelError if the package is missing)."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:
        raise ModelError("the Panda description needs the PyPI package 'example-robot-data'") from exc
    path = Path(str(dist.locate_file(_ROBOTS))).resolve()
    if not (path / PANDA_URDF_REL).is_file():
        raise ModelError(f"panda.urdf not found under {path}")
    return path


def panda_urdf_path() -> Path:
    return robots_dir() / PANDA_URDF_REL


@functools.cache
def panda_urdf_for_mujoco() -> str:
    """The URDF text with `package://` mesh paths made absolute and visual meshes (.dae) dropped.

    MuJoCo cannot read the Collada visual meshes; the collision meshes (STL) and boxes stay.
    """
    text = panda_urdf_path().read_text()
    text = re.sub(r"<visual>.*?</visual>", "", text, flags=re.S)
    return text.replace("package://example-robot-data/robots/", str(robots_dir()) + "/")
