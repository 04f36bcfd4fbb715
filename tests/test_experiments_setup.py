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

import time
from pathlib import Path
from typing import Any

import pytest

from services.learning.agents import AgentClient, TrialRequest, trial_result
from services.learning.fleet import Fleet

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]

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
