"""The thesis-grade learning problems (config/problems/{cylinder,puzzle,key}.toml and the cylinder
family): every file parses, its scene accepts its overrides, and the parts of the problem that an
engineer derives from the part's geometry and the placement hold (README, "Why 130 CMA-ES trials
fell short")."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from mios.body.scenes import make_scene
from mios.body.scenes.base import resolve_params
from mios.errors import ValidationError
from services.learning.problem import load_problem

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "config" / "problems"
SCENE = {"thesis_cylinder": "cylinder", "thesis_puzzle": "puzzle", "thesis_key": "key"}
FAMILY = sorted((PROBLEMS / "cylinder_family").glob("d*.toml"))
CYLINDERS = [PROBLEMS / "cylinder.toml", PROBLEMS / "cylinder_vgroove.toml", *FAMILY]


def _scene(name: str) -> str:
    cylinder = name.startswith(("cylinder_d", "thesis_cylinder"))
    return SCENE.get(name, "cylinder" if cylinder else "insertion")


@pytest.mark.parametrize(
    "path", [*CYLINDERS, PROBLEMS / "puzzle.toml", PROBLEMS / "key.toml"], ids=lambda p: p.stem
)
def test_problem_parses_and_its_scene_takes_its_overrides(path: Path) -> None:
    pr = load_problem(path)
    assert pr.skill == "insertion" and pr.verdict == "physics" and pr.trials == 130
    params = resolve_params(make_scene(_scene(pr.name)), dict(pr.scene))
    assert params["grasp_force"] == pr.scene["grasp_force"]
    # the cylinders' contact speed is bounded below the impact that trips the skill's 40 N limit
    # (the skill's 20 mm/s default lies outside); the key's and the puzzle's domain is the wide one
    hi = pr.domain["v_contact_mps"][1]
    assert hi <= 0.015 if path in CYLINDERS else hi == 0.05


@pytest.mark.parametrize("path", CYLINDERS, ids=lambda p: p.stem)
def test_cylinder_spiral_covers_the_placement_within_the_chamfers_capture(path: Path) -> None:
    pr = load_problem(path)
    params = resolve_params(make_scene("cylinder"), dict(pr.scene))
    pitch, pitch_hi = pr.domain["search_pitch_m"]
    radius, radius_hi = pr.domain["search_radius_m"]
    assert pitch == pitch_hi and radius == radius_hi  # pinned, not learned
    # the hole lies up to sqrt(2) * offset_xy_max off; the spiral reaches past that
    assert radius >= math.sqrt(2) * params["offset_xy_max"]
    # no point of the search area is farther than pitch / 2 from an arm: within the chamfer's capture
    assert pitch / 2 <= params["peg_chamfer"]
    # the tilt wiggle stays below the moment whose wall friction alone, 2 mu M / l at 10 mm
    # engagement, reaches the skill's 40 N force limit
    wiggle_hi = max(pr.domain["wiggle_a"][1])
    assert 2 * params["friction"] * wiggle_hi / 0.010 < 40.0


def test_family_pegs_weigh_as_aluminium_and_the_scene_takes_the_60_mm_one() -> None:
    for path in FAMILY:
        pr = load_problem(path)
        r = pr.scene["peg_radius"]
        expected = 2700.0 * math.pi * r * r * 0.07
        assert pr.scene["peg_mass"] == pytest.approx(expected, rel=0.01), path.stem
    resolve_params(make_scene("cylinder"), {"peg_radius": 0.03, "peg_mass": 0.534})
    with pytest.raises(ValidationError) as err:
        resolve_params(make_scene("cylinder"), {"peg_mass": 1.5})
    assert err.value.field == "overrides.peg_mass"


def test_the_grooved_problems_differ_from_their_flat_pad_originals_only_by_the_fingertips() -> None:
    """cylinder_vgroove.toml is cylinder.toml held in 90° V-grooved pads; the whole family shares
    that hold (a transfer family varies the part, not the hand)."""
    flat, grooved = load_problem(PROBLEMS / "cylinder.toml"), load_problem(PROBLEMS / "cylinder_vgroove.toml")
    assert grooved.scene == {**flat.scene, "pad_groove_deg": 90.0} and "pad_groove_deg" not in flat.scene
    assert grooved.domain == flat.domain and grooved.t_max == flat.t_max and grooved.cost == flat.cost
    assert grooved.name != flat.name  # its own experiments and knowledge
    assert {load_problem(p).scene["pad_groove_deg"] for p in FAMILY} == {90.0}
