"""Scene registry: name → scene class."""

from __future__ import annotations

from mios.body.scenes.base import Scene
from mios.body.scenes.battery_case import BatteryCaseScene
from mios.body.scenes.cables import CablesScene
from mios.body.scenes.cutting import CuttingScene
from mios.body.scenes.ethernet import EthernetScene
from mios.body.scenes.insertion import InsertionScene
from mios.body.scenes.panel import PanelScene
from mios.body.scenes.surfaces import ClothSurfaceScene, FoilSurfaceScene, WoodSurfaceScene
from mios.body.scenes.table import TableScene
from mios.body.scenes.tablet import TabletScene
from mios.body.scenes.task_board import TaskBoardScene
from mios.body.scenes.thesis import CylinderScene, KeyScene, PuzzleScene
from mios.errors import ValidationError

SCENES: dict[str, type] = {
    "insertion": InsertionScene,
    "table": TableScene,
    "task_board": TaskBoardScene,
    "cutting": CuttingScene,
    "cylinder": CylinderScene,
    "puzzle": PuzzleScene,
    "key": KeyScene,
    "panel": PanelScene,
    "surface_wood": WoodSurfaceScene,
    "surface_cloth": ClothSurfaceScene,
    "surface_foil": FoilSurfaceScene,
    "tablet": TabletScene,
    "cables": CablesScene,
    "battery_case": BatteryCaseScene,
    "ethernet": EthernetScene,
}


def make_scene(name: str) -> Scene:
    cls = SCENES.get(name)
    if cls is None:
        raise ValidationError("scene", f"unknown scene {name!r}", valid=sorted(SCENES))
    scene: Scene = cls()
    return scene
