"""A trial with set-up skills (``[[problem.setup]]``, Table 4.7's task-board problems) over a real
fast-mode daemon: the set-up and the skill under test run as one task, so the trial does not
depend on wall time.

Before, the set-up ran as a task of its own and the trial's task was started after it: in
between, the idle daemon kept stepping the scene in wall time (the arm holding the key in the
lock was not at rest), so the same trial came out 0.804-0.814 s with contact forces of 4.9-14.5 N
depending on how long the ``start_task`` round trip took. Here every ``start_task`` is delayed
by 0 / 0.3 / 1 s and the trial must come out bit for bit the same.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from services.learning.agents import AgentClient, TrialRequest, trial_result
from services.learning.fleet import Fleet

pytestmark = [pytest.mark.slow, pytest.mark.timeout(1500)]

GRAB = {"skill": "grab", "objects": {"Object": "key"}, "parameters": {}}
INSERT = {
    "skill": "insertion",
    "objects": {"Container": "lock", "Approach": "lock_approach"},
    "parameters": {},
}


class SlowStart(AgentClient):
    """A client whose every start_task arrives ``delay_s`` late (a loaded machine, a slow link)."""

    delay_s = 0.0

    def call(self, method: str, params: dict[str, Any] | None = None, timeout: float = 10.0) -> Any:
        if method == "start_task":
            time.sleep(self.delay_s)
        return super().call(method, params, timeout=timeout)


def test_a_set_up_trial_does_not_depend_on_wall_time(tmp_path: Path) -> None:
    with Fleet(1, tmp_path / "fleet", scene="task_board", timeout=300.0) as fleet:
        client = SlowStart(fleet.urls[0])
        try:
            runs = []
            for delay in (0.0, 0.3, 1.0):
                client.delay_s = delay
                req = TrialRequest(
                    trial=0,
                    attempt=0,
                    seed=12345,
                    skill="extraction",
                    objects={"Approach": "lock_approach"},
                    parameters={"t_max_s": 5.0},
                    lease_s=120.0,
                    setup=(GRAB, INSERT),
                )
                runs.append(dict(client.run_trial(req).result))
            bad = dict(req.__dict__, setup=({**GRAB, "parameters": {"t_max_s": 0.05}},))  # runs out of time
            failed = dict(client.run_trial(TrialRequest(**bad)).result)
        finally:
            client.close()
    first = runs[0]
    assert first["success"] is True and first["state"] == "succeeded"
    # the trial's result is the skill under test's own record, the set-up's are kept aside
    assert [s["skill"] for s in first["skills"]] == ["extraction"]
    assert [s["skill"] for s in first["setup"]["skills"]] == ["grab", "insertion"]
    assert first["duration"] == first["skills"][0]["duration"] == first["cost"]["time"]
    assert 0.1 < first["cost"]["time"] < 5.0
    for other in runs[1:]:  # bit for bit, whatever the delay
        assert other["cost"] == first["cost"]
        assert other["duration"] == first["duration"] and other["heuristic"] == first["heuristic"]
        assert other["context"].get("physics") == first["context"].get("physics")
    # a failed set-up is a failed trial that says so (the skill under test never ran)
    assert failed["success"] is False and failed["setup_failed"] is True
    assert failed["state"] == "setup_failed" and failed["cost"] == {} and failed["heuristic"] is None
    assert "setup failed" in failed["error"]["message"]


def test_trial_result_takes_the_last_record() -> None:
    ok = {"success": True, "duration": 1.0, "cost": {"time": 1.0}}
    task = {
        "task_uuid": "u",
        "state": "failed",
        "success": False,
        "error": {"code": "x", "message": "skill 'e' (extraction): stuck"},
        "duration": 9.9,
        "cost": {"time": 9.0},
        "heuristic": 0.5,
        "skills": [ok, {"success": False, "duration": 5.0, "cost": {"time": 5.0}, "heuristic": 0.02}],
        "context": {"physics": {"success": False}},
    }
    r = trial_result(task, 1)
    assert r["success"] is False and r["state"] == "failed" and r["error"] == task["error"]
    assert r["duration"] == 5.0 and r["cost"] == {"time": 5.0} and r["heuristic"] == 0.02
    assert r["context"] == task["context"] and r["setup"] == {"skills": [ok]}
    skipped = {**task, "skills": [{"success": False, "state": "se"}, {"success": False, "state": "skipped"}]}
    r = trial_result(skipped, 1)
    assert r["setup_failed"] is True and r["setup"] == skipped and r["duration"] is None
    assert trial_result({"state": "stopped", "skills": []}, 2) == {"state": "stopped", "skills": []}


def _table_4_7(out: Path, *args: str) -> tuple[int, dict[str, Any]]:
    root = Path(__file__).resolve().parent.parent
    proc = subprocess.run(
        [
            sys.executable,
            str(root / "scripts/experiments/table_4_7.py"),
            "--quick",
            "--skills",
            "extraction",
            "--out",
            str(out),
            *args,
        ],
        cwd=root,
        env={**os.environ, "PYTHONPATH": str(root)},
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    assert proc.returncode in (0, 4), proc.stdout[-2000:] + proc.stderr[-2000:]
    return proc.returncode, json.loads((out / "table_4_7.json").read_text())


def test_two_agents_learn_what_one_does(tmp_path: Path) -> None:
    """CMA-ES on two daemons: a generation's candidates run in parallel, the results are told in
    trial-id order, and every trial is the same whichever daemon ran it, so the learning cell (a
    set-up trial: grab and insertion before the extraction) and the measurements are bit for bit
    those of one agent; a run may be resumed with another number of agents."""
    _, one = _table_4_7(tmp_path / "one", "--agents", "1")
    code, part = _table_4_7(tmp_path / "two", "--agents", "2", "--max-cells", "3")
    # skill by skill: the task's and the skill's defaults, then its learning, on two agents
    assert code == 4 and list(part["cells"]) == [
        "measure/task/defaults",
        "measure/extraction/defaults",
        "extraction/0",
    ]
    code, two = _table_4_7(tmp_path / "two", "--agents", "1", "--resume")  # accepted: same results
    assert code == 0 and two["progress"]["complete"]
    a, b = one["cells"]["extraction/0"], two["cells"]["extraction/0"]
    assert a["trials"] == b["trials"] == 2
    assert a["costs"] == b["costs"] and a["successes"] == b["successes"]
    assert a["best_parameters"] == b["best_parameters"]
    for cell in ("measure/task/defaults", "measure/extraction/defaults", "measure/extraction/learned"):
        assert one["cells"][cell] == two["cells"][cell]
    # the number of agents is not part of the checkpoint's identity, every other setting is
    bad = subprocess.run(
        [
            sys.executable,
            "scripts/experiments/table_4_7.py",
            "--quick",
            "--skills",
            "extraction,press",
            "--out",
            str(tmp_path / "two"),
            "--resume",
            "--report",
        ],
        cwd=Path(__file__).resolve().parent.parent,
        env={**os.environ, "PYTHONPATH": "."},
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert bad.returncode != 0 and "skills" in bad.stdout + bad.stderr


def _trial_time(root: Path, args: list[str], timeout: float) -> subprocess.CompletedProcess[str]:
    """``scripts/experiments/trial_time.py ARGS`` from the repository root."""
    return subprocess.run(
        [sys.executable, "scripts/experiments/trial_time.py", *args],
        cwd=root,
        env={**os.environ, "PYTHONPATH": "."},
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def test_trial_time_script_splits_a_trials_wall_time(tmp_path: Path) -> None:
    """``scripts/experiments/trial_time.py`` over real daemons: per problem the reset, the task and
    the robot time; one against two daemons on the same trials, with the same results."""
    root = Path(__file__).resolve().parent.parent
    args = ["--trials", "2", "--problems", "board-move,key", "--parallel", "key", "--out", str(tmp_path)]
    proc = _trial_time(root, args, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    doc = json.loads((tmp_path / "trial_time.json").read_text())
    for name in ("board-move", "key"):
        m = doc["problems"][name]
        assert m["trials"] == 2 == len(m["rows"])
        assert m["successes"] == sum(bool(r["success"]) for r in m["rows"])
        assert 0 < m["reset_s_mean"] < m["total_s_mean"] and m["run_s_mean"] > 0
        assert 0.5 < m["robot_s_mean"] < 10 and m["us_per_robot_ms"] > 0
    # the task board's move succeeds with its defaults; the key's defaults succeed on ~30 % of seeds
    # since issue 12 made it a hard problem (40 N grasp, where it can slip): either outcome times
    assert doc["problems"]["board-move"]["successes"] == 2
    assert doc["parallel"]["same_results"] is True and doc["parallel"]["throughput_ratio"] > 0
    bad = _trial_time(root, ["--problems", "nope"], timeout=60)
    assert bad.returncode != 0 and "nope" in bad.stderr and "board-move" in bad.stderr
