"""Plan-file validation: every defect is a ValidationError naming the field (hypothesis), and
``mios-plan`` turns it into exit status 2 with that field in the message."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mios.errors import ValidationError
from mios.planning import parse_problem
from mios.planning.cli import main as cli_main

PLANS = Path(__file__).resolve().parent.parent / "config" / "plans"
VALID: dict[str, Any] = json.loads((PLANS / "thesis_c1.json").read_text())
SIM: dict[str, Any] = json.loads((PLANS / "two_robots_sim.json").read_text())

json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-5, 50) | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=6) | st.sampled_from(["p1", "s12", "a1", "r1", "h", "s1234", "s12345678"]),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=5), inner, max_size=4),
    max_leaves=8,
)  # fmt: skip


def paths(obj: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix]
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += paths(v, (*prefix, k))
    elif isinstance(obj, list):
        for k, v in enumerate(obj):
            out += paths(v, (*prefix, k))
    return out


def mutate(doc: dict[str, Any], path: tuple, value: Any, delete: bool) -> dict[str, Any]:
    d = copy.deepcopy(doc)
    if not path:
        return value if not delete else d
    node = d
    for k in path[:-1]:
        node = node[k]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return d


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_any_mutation_loads_or_names_the_field(data: st.DataObject) -> None:
    base = data.draw(st.sampled_from([VALID, SIM]))
    path = data.draw(st.sampled_from(paths(base)))
    delete = bool(path) and data.draw(st.booleans())
    value = data.draw(json_values)
    doc = mutate(base, path, value, delete)
    try:
        parse_problem(doc)
    except ValidationError as exc:
        assert isinstance(exc.field, str) and exc.field
        assert exc.field in str(exc) and exc.data["field"] == exc.field
        top = exc.field.split(".")[0].split("[")[0]
        assert top in {*VALID, "tasks", "(file)", "hand_over", "reach"} or top in doc, exc.field


@settings(max_examples=100, deadline=None)
@given(st.dictionaries(st.text(max_size=8), json_values, max_size=6) | json_values)
def test_arbitrary_json_is_refused_cleanly(doc: Any) -> None:
    with pytest.raises(ValidationError):
        parse_problem(doc)


def bad(**changes: Any) -> dict[str, Any]:
    d = copy.deepcopy(VALID)
    for k, v in changes.items():
        d[k] = v
    return d


CASES = [
    (bad(goal="nothing"), "goal"),
    (bad(hand_over=-1), "hand_over"),
    (bad(agents=["r1", "r1"]), "agents[1]"),
    (bad(cost={**VALID["cost"], "r9": {}}), "cost.r9"),
    (bad(cost={k: v for k, v in VALID["cost"].items() if k != "h"}), "cost.h"),
    (bad(cost={**VALID["cost"], "r1": {**VALID["cost"]["r1"], "a4": "fast"}}), "cost.r1.a4"),
    (bad(cost={**VALID["cost"], "r1": {**VALID["cost"]["r1"], "a99": 1}}), "cost.r1.a99"),
    (bad(reach={"h": ["p9"]}), "reach.h[0]"),
    (bad(reach={"x": []}), "reach.x"),
    (
        bad(
            actions=[
                *VALID["actions"][:3],
                {**VALID["actions"][3], "inputs": ["s1234", "sXX"]},
                *VALID["actions"][4:],
            ]
        ),
        "actions[3].inputs[1]",
    ),
    (
        bad(actions=[{**VALID["actions"][0], "inputs": ["s1234", "s1234"]}, *VALID["actions"][1:]]),
        "actions[0].inputs[1]",
    ),
    (
        bad(actions=[*VALID["actions"], {"name": "a13", "inputs": ["s12", "p1"], "output": "bad"}]),
        "actions[12].inputs[1]",
    ),
    (bad(actions=[*VALID["actions"], {"name": "a1", "inputs": ["p1"], "output": "x"}]), "actions[12].name"),
    (
        bad(actions=[*VALID["actions"], {"name": "a13", "inputs": ["p1", "p3"], "output": "s12"}]),
        "actions[12].output",
    ),
    (bad(actions=[*VALID["actions"], {"name": "a13", "inputs": ["p1"]}]), "actions[12].output"),
    (bad(tasks={"a4": {"skills": []}}), "tasks.a4.skills"),
    (bad(tasks={"zz": {"skills": [{"skill": "move"}]}}), "tasks.zz"),
    (bad(tasks={"a4": {"skills": [{"objects": {}}]}}), "tasks.a4.skills[0]"),
    (bad(colour="red"), "colour"),
]


@pytest.mark.parametrize(("doc", "field"), CASES)
def test_bad_files_name_the_field(doc: dict[str, Any], field: str) -> None:
    with pytest.raises(ValidationError) as exc:
        parse_problem(doc)
    assert exc.value.field == field


def test_cycles_of_items_are_refused() -> None:
    d = {"parts": ["p1", "p2"], "actions": [
        {"name": "a1", "inputs": ["p1", "p2"], "output": "A"},
        {"name": "a2", "inputs": ["A"], "output": "B"},
        {"name": "a3", "inputs": ["B"], "output": "A"}],
        "goal": "B", "agents": ["r"], "cost": {"r": {"a1": 1, "a2": 1, "a3": 1}}}  # fmt: skip
    with pytest.raises(ValidationError) as exc:
        parse_problem(d)
    assert "cycle" in str(exc.value) and exc.value.field.startswith("actions[")


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "mios.planning.cli", *args], capture_output=True, text=True,
                          timeout=120)  # fmt: skip


def here(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """``mios-plan`` in this process (the subprocess test below covers the console script)."""
    status = cli_main(list(args))
    out = capsys.readouterr()
    return status, out.out, out.err


def test_cli_bad_file_exits_2_naming_the_field(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(bad(cost={**VALID["cost"], "r1": {**VALID["cost"]["r1"], "a4": -3}})))
    status, _, err = here(capsys, str(f))
    assert status == 2
    assert "cost.r1.a4" in err and "≥ 0" in err
    f.write_text("{not json")
    status, _, err = here(capsys, str(f))
    assert status == 2 and "not valid JSON" in err and "line 1" in err
    status, _, err = here(capsys, str(tmp_path / "missing.json"))
    assert status == 2 and "cannot read" in err
    status, _, err = here(
        capsys, str(PLANS / "thesis_c1.json"), "--execute", "--agents", "r7=ws://127.0.0.1:1"
    )
    assert status == 2 and "--agents[0]" in err and "r1" in err
    status, _, err = here(capsys, str(PLANS / "thesis_c1.json"), "--execute")
    assert status == 2 and "--agents" in err


def test_cli_prints_the_plan_and_a_gantt_chart(tmp_path: Path) -> None:
    png = tmp_path / "c2.png"
    r = run_cli(str(PLANS / "thesis_c2.json"), "--gantt", str(png))
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert {"cost", "steps", "expanded", "time_s"} <= set(out)
    assert out["cost"] == 88.0 and out["expanded"] > 0 and out["time_s"] > 0
    assert all(set(a) == {"agent", "action"} for s in out["steps"] for a in s)
    assert "step 1" in r.stdout
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


def test_cli_reports_an_impossible_plan(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "imp.json"
    d = copy.deepcopy(VALID)
    for w in d["cost"]:
        for a in ("a1", "a2", "a3"):
            d["cost"][w][a] = None
    f.write_text(json.dumps(d))
    status, out, err = here(capsys, str(f))
    assert status == 1
    assert "impossible" in err and "a1" in err
    res = json.loads(out.strip().splitlines()[-1])
    assert res["cost"] is None and res["steps"] == [] and res["impossible"]


def test_an_empty_unknown_key_is_named_by_its_place() -> None:
    """Found by the property test above: a file whose only key is '' named the field ''."""
    with pytest.raises(ValidationError) as err:
        parse_problem({"": None})
    assert err.value.field == "(file)" and "unknown key ''" in str(err.value)
