"""Parameter space: skill parameters <-> normalised x, domains, validation errors naming the field."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest

from mios.errors import LearningError, ValidationError
from services.learning.space import ParameterSpace

SKILL = {
    "f_push_N": {"default": 3.0, "min": 0.0, "max": 20.0, "unit": "N", "learnable": True},
    "K": {"default": [2000.0, 500.0, 150.0], "min": 0.0, "max": [3000.0, 3000.0, 300.0], "unit": "N/m"},
    "t_max_s": {"default": 10.0, "min": 0.01, "max": 600.0, "unit": "s", "learnable": False},
    "grasp_required": {"default": True, "min": False, "max": True, "unit": ""},
    "fixed": {"default": 1.0, "min": 1.0, "max": 1.0, "unit": ""},
}


def test_learnable_parameters_map_both_ways_with_the_skills_names_and_shapes() -> None:
    space = ParameterSpace.from_skill(SKILL, skill="insertion")
    assert space.names == ("f_push_N", "K")  # not learnable, boolean and degenerate ones left out
    assert space.dim == 4
    params = space.to_params(np.array([0.5, 0.0, 1.0, 0.5]))
    assert params == {"f_push_N": 10.0, "K": [0.0, 3000.0, 150.0]}
    assert json.loads(json.dumps(params)) == params  # ready to send as start_task parameters
    assert np.allclose(space.to_unit(params), [0.5, 0.0, 1.0, 0.5])
    assert np.allclose(space.to_params(space.default_x())["K"], [2000.0, 500.0, 150.0])
    assert space.default_params()["f_push_N"] == pytest.approx(3.0)


def test_out_of_range_points_are_clipped_into_the_domain() -> None:
    space = ParameterSpace.from_skill(SKILL)
    params = space.to_params([1.7, -0.2, 0.5, 0.5])
    assert params["f_push_N"] == 20.0 and params["K"][0] == 0.0  # type: ignore[index]
    with pytest.raises(ValidationError, match="x"):
        space.to_params([0.5, 0.5])
    with pytest.raises(ValidationError, match="x"):
        space.to_params([np.nan, 0.5, 0.5, 0.5])


def test_a_problem_domain_selects_and_narrows_parameters_and_can_pin_components() -> None:
    domain: dict[str, Any] = {"K": [[1000.0, 500.0, 100.0], [2000.0, 500.0, 200.0]], "t_max_s": [1.0, 5.0]}
    space = ParameterSpace.from_skill(SKILL, domain)
    assert space.names == ("K", "t_max_s")
    assert space.dim == 3  # K's middle component is pinned at 500
    params = space.to_params([0.0, 1.0, 0.5])
    assert params == {"K": [1000.0, 500.0, 200.0], "t_max_s": 3.0}
    assert np.allclose(space.to_unit(params), [0.0, 1.0, 0.5])
    # the skill's default lies outside the narrower domain: clipped to its edge
    assert space.to_params(space.default_x())["t_max_s"] == 5.0


def test_domain_errors_name_the_parameter() -> None:
    with pytest.raises(ValidationError) as err:
        ParameterSpace.from_skill(SKILL, {"stiffness": [0.0, 1.0]}, skill="insertion")
    assert err.value.field == "domain.stiffness" and "f_push_N" in err.value.data["valid"]
    with pytest.raises(ValidationError) as err:
        ParameterSpace.from_skill(SKILL, {"f_push_N": [0.0, 50.0]})
    assert err.value.field == "domain.f_push_N" and "outside the skill's domain" in str(err.value)
    with pytest.raises(ValidationError, match=r"min 5\.0 > max 1\.0"):
        ParameterSpace.from_skill(SKILL, {"f_push_N": [5.0, 1.0]})
    with pytest.raises(ValidationError, match="3 components"):
        ParameterSpace.from_skill(SKILL, {"K": [[0.0, 0.0], [1.0, 1.0]]})
    with pytest.raises(ValidationError, match=r"domain\.f_push_N"):
        ParameterSpace.from_skill(SKILL, {"f_push_N": [1.0]})


def test_bad_skill_descriptions_name_the_parameter_and_key() -> None:
    with pytest.raises(ValidationError) as err:
        ParameterSpace.from_skill({"a": {"default": 5.0, "min": 0.0, "max": 1.0}}, {"a": [0.0, 1.0]})
    assert err.value.field == "parameters.a.default"
    with pytest.raises(ValidationError) as err:
        ParameterSpace.from_skill({"a": {"default": 0.5, "max": 1.0}}, {"a": [0.0, 1.0]})
    assert err.value.field == "parameters.a.min"
    with pytest.raises(ValidationError) as err:
        ParameterSpace.from_skill({"v": {"default": [0.1, 0.2], "min": [0.0], "max": 1.0}}, {"v": [0.0, 1.0]})
    assert err.value.field == "parameters.v.min"
    with pytest.raises(LearningError, match="no learnable parameters"):
        ParameterSpace.from_skill({"t": SKILL["t_max_s"]}, skill="move")


def test_validate_checks_names_shapes_and_bounds() -> None:
    space = ParameterSpace.from_skill(SKILL)
    space.validate({"f_push_N": 3.0, "K": [1.0, 2.0, 3.0]})
    cases: list[tuple[dict[str, Any], str]] = [
        ({"f_push_N": 3.0}, "parameters.K"),
        ({"f_push_N": 3.0, "K": [1.0, 2.0, 3.0], "bogus": 1}, "parameters.bogus"),
        ({"f_push_N": [3.0], "K": [1.0, 2.0, 3.0]}, "parameters.f_push_N"),
        ({"f_push_N": 30.0, "K": [1.0, 2.0, 3.0]}, "parameters.f_push_N"),
        ({"f_push_N": 3.0, "K": [1.0, 2.0, 301.0]}, "parameters.K[2]"),
        ({"f_push_N": "fast", "K": [1.0, 2.0, 3.0]}, "parameters.f_push_N"),
    ]
    for params, fld in cases:
        with pytest.raises(ValidationError) as err:
            space.validate(params)
        assert err.value.field == fld, params


def test_space_round_trips_through_a_dict() -> None:
    space = ParameterSpace.from_skill(SKILL, {"K": [[1000.0, 500.0, 100.0], [2000.0, 500.0, 200.0]]})
    again = ParameterSpace.from_dict(json.loads(json.dumps(space.to_dict())))
    x = np.array([0.25, 0.75])
    assert again.to_params(x) == space.to_params(x) and again.dim == 2
