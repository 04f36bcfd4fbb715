"""The validation stage against real daemons (``mios serve --mode fast`` subprocesses on loopback).

A problem built so that its best single trial is a lucky one: the search learns a lateral
correction of the taught hole pose (``dX_offset``) while every reset moves the hole by a fresh
random offset, so a trial whose correction happened to match its scene's offset is fast, and the
same correction misses on other scenes. The experiment must end with ``best_source: "defaults"`` or
with a candidate whose validation beats the defaults'; validation runs stay out of the trials; and
an agent killed (SIGKILL) during the validation stage loses no run. With shrunk candidates and
racing: candidates that can no longer win stop getting seeds, every run is on the same seed
indices as the defaults', and a learner stopped in the middle of a rung resumes to the same
decision without running anything twice.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from services.learning.engine import EngineConfig
from services.learning.experiment import Experiment, RunOptions
from services.learning.fleet import Fleet
from services.learning.problem import parse_problem
from services.learning.report import write_outputs
from services.learning.space import ParameterSpace
from services.learning.store import open_store
from services.learning.validation import race, run_stats, rungs, wilson

LUCKY = """
[problem]
name = "lucky_offsets"
skill = "insertion"
objects = { Container = "hole", Approach = "hole_approach" }
trials = 8
t_max = 4.0
algorithm = "random"
[problem.scene]
clearance = 0.0004
offset_xy_max = 0.003
[problem.validation]
top_k = 1
seeds = 4
shrink = []
race = false
[problem.domain]
dX_offset = [[-0.004, -0.004, 0.0, 0.0, 0.0, 0.0], [0.004, 0.004, 0.0, 0.0, 0.0, 0.0]]
search_radius_m = [0.0, 0.002]
"""


@pytest.fixture(scope="module")
def fleet(tmp_path_factory: pytest.TempPathFactory) -> Any:
    with Fleet(3, tmp_path_factory.mktemp("fleet")) as f:
        yield f


@pytest.mark.timeout(900)  # ~2 min on an idle machine; a loaded one runs the physics slower
def test_lucky_best_trial_is_not_recommended_and_validation_survives_a_killed_agent(
    fleet: Fleet, tmp_path: Path
) -> None:
    problem = parse_problem(LUCKY)
    store = open_store(str(tmp_path / "learn.sqlite"))
    victim = fleet.daemons[0]
    killed_at: list[float] = []

    def on_validation(doc: dict[str, Any], engine: Any) -> None:
        if len(engine.finished) == 3 and not killed_at:
            victim.kill()  # SIGKILL in the middle of the validation stage
            killed_at.append(time.time())

    opts = RunOptions(seed=2, prior="none", engine=EngineConfig(agent_wait_s=20))
    exp = Experiment(problem, fleet.urls, store, opts, on_validation=on_validation)
    summary = exp.run()
    assert killed_at, "the agent was killed during validation"
    assert summary["state"] == "finished" and summary["trials"] == 8

    # every validation run of the plan finished exactly once: 2 candidates x 4 seeds
    runs = exp.validation_runs
    assert [r["id"] for r in runs] == list(range(8))
    late = [r for r in runs if r["finished_at"] > killed_at[0] + 0.2]
    assert late and all(r["agent"] != victim.ws for r in late), "the killed agent's runs went elsewhere"
    per = {c: [r for r in runs if r["candidate"] == c] for c in range(2)}
    assert all(len(v) == 4 for v in per.values())
    seeds = [sorted(r["seed"] for r in v) for v in per.values()]
    assert seeds[0] == seeds[1], "every candidate on the same fresh scenes"

    # validation runs are not trials: not in the store's trials, not in trials.jsonl
    trials = exp.engine.finished if exp.engine else []
    assert len(store.trials(exp.key)) == 8
    assert not {r["seed"] for r in runs} & {t["seed"] for t in trials}
    paths = write_outputs(tmp_path / "out", summary, trials, validation_runs=runs)
    assert len(paths["trials"].read_text().splitlines()) == 8
    rows = [json.loads(x) for x in paths["validation"].read_text().splitlines()]
    assert sorted(r["run"] for r in rows) == list(range(8)) and {r["label"] for r in rows} >= {"defaults"}
    assert paths["curve"].stat().st_size > 5000

    # the recommendation: the defaults, or a candidate whose validation beats the defaults'
    d, v = summary["defaults_validation"], summary["validation"]
    assert d["n"] == 4 and v["n"] == 4
    assert d["ci95"] == [round(x, 4) for x in wilson(d["successes"], 4)]
    if summary["best_source"] == "defaults":
        assert summary["best_parameters"] == {} and v == d
    else:
        assert v["ci95"][0] > d["ci95"][0] or (
            v["ci95"][0] == d["ci95"][0] and v["mean_cost"] < d["mean_cost"]
        )
        assert set(summary["best_parameters"]) == {"dX_offset", "search_radius_m"}
    # the lucky single best trial is only recommended if it validated better than the defaults
    best_trial = summary["best_trial"]
    if best_trial is not None and summary["best_source"] == "learned":
        assert summary["best_candidate"] != f"trial {best_trial}" or v["successes"] >= d["successes"]
    assert len(summary["candidates"]) == 2 and summary["candidates"][0]["label"] == "defaults"
    # the scene's own verdict (context.physics) judged every trial and run; both verdicts are kept
    assert all(isinstance(t["physics_success"], bool) for t in [*trials, *runs])
    assert all(t["success"] == t["physics_success"] for t in [*trials, *runs])
    mismatch = sum(t["physics_success"] != t["robot_success"] for t in trials)
    assert summary["verdict"] == "physics" and summary["verdict_mismatch"] == mismatch
    assert len(summary["success_per_episode"]) == 1


RACING = LUCKY.replace('name = "lucky_offsets"', 'name = "racing"').replace(
    "top_k = 1\nseeds = 4\nshrink = []\nrace = false", "top_k = 2\nseeds = 4\nshrink = [0.5]\nrace = true"
)


@pytest.mark.timeout(900)
def test_racing_shrunk_candidates_and_a_stop_mid_rung_resume_to_the_same_decision(
    fleet: Fleet, tmp_path: Path
) -> None:
    problem = parse_problem(RACING)
    assert (problem.validation_shrink, problem.validation_race) == ((0.5,), True)
    store = open_store(str(tmp_path / "learn.sqlite"))
    stop_event = threading.Event()
    before: dict[int, dict[str, Any]] = {}

    def on_validation(doc: dict[str, Any], engine: Any) -> None:
        if doc["seed_index"] >= 1 and not stop_event.is_set():  # in the second rung
            stop_event.set()
            before.update({int(r["id"]): dict(r) for r in engine.finished})

    opts = RunOptions(seed=3, prior="none", engine=EngineConfig(agent_wait_s=20))
    first = Experiment(problem, fleet.urls, store, opts, stop=stop_event, on_validation=on_validation)
    s1 = first.run()
    assert stop_event.is_set() and s1["state"] == "interrupted" and s1["validation"] is None

    again = Experiment(problem, fleet.urls, store, opts)
    summary = again.run()
    assert summary["state"] == "finished" and summary["trials"] == 8
    runs = again.validation_runs
    assert [r["id"] for r in runs] == list(range(len(runs))), "no run lost, none twice"
    assert len({(r["candidate"], r["seed_index"]) for r in runs}) == len(runs)
    for r in runs:  # what ran before the stop is kept as it was
        if r["id"] in before and before[r["id"]]["status"] == "done":
            assert (r["cost"], r["agent"], r["seed"]) == tuple(
                before[r["id"]][k] for k in ("cost", "agent", "seed")
            )

    doc = store.get("experiments", again.key)
    assert doc is not None
    plan = doc["validation_plan"]
    assert plan["rungs"] == rungs(4, True) == [1, 2, 4]
    cands = plan["candidates"]
    assert cands[0]["source"] == "defaults" and len(summary["candidates"]) == len(cands)
    # a shrunk candidate is the midpoint between the defaults and the candidate it came from
    space = ParameterSpace.from_dict(doc["space"])
    x_d = space.default_x()
    by_label = {c["label"]: c for c in cands}
    shrunk = [c for c in cands if c["source"] == "shrunk"]
    assert shrunk, "the learned candidates are away from the defaults: their midpoints are validated"
    for c in shrunk:
        src = by_label[c["search"]["from"]]
        assert c["search"]["alpha"] == 0.5
        assert np.allclose(c["x"], space.clip(x_d + 0.5 * (np.asarray(src["x"]) - x_d)))

    # racing: every candidate ran the first seeds of the defaults' (same scenes), a rung's worth
    per = {i: sorted(r["seed_index"] for r in runs if r["candidate"] == i) for i in range(len(cands))}
    assert per[0] == [0, 1, 2, 3]
    for i, idx in per.items():
        assert idx == list(range(len(idx))) and len(idx) in (1, 2, 4), (i, idx)
    seeds = {r["seed_index"]: r["seed"] for r in runs if r["candidate"] == 0}
    assert all(r["seed"] == seeds[r["seed_index"]] for r in runs)
    assert summary["validation_runs"] == len(runs) < 4 * len(cands)
    stats = {c["label"]: c["validation"] for c in summary["candidates"]}
    assert all(stats[c["label"]]["n"] == len(per[i]) for i, c in enumerate(cands))
    # who went on after each rung is race()'s verdict on the runs of the seeds before it
    alive = list(range(len(cands)))
    for rung, nxt, halve in [(1, 2, False), (2, 4, True)]:
        st = [
            run_stats([r for r in runs if r["candidate"] == i and r["seed_index"] < rung])
            for i in range(len(cands))
        ]
        alive = race(st, alive, 0, halve=halve)
        assert alive == [i for i, idx in per.items() if len(idx) >= nxt], (rung, alive, per)
    # the recommendation ran every seed and validates no worse than the defaults
    d, v = summary["defaults_validation"], summary["validation"]
    assert v["n"] == d["n"] == 4
    if summary["best_source"] == "learned":
        assert v["ci95"][0] > d["ci95"][0] or (
            v["ci95"][0] == d["ci95"][0] and v["mean_cost"] < d["mean_cost"]
        )
    else:
        assert summary["best_parameters"] == {}
    assert not {r["seed"] for r in runs} & {
        t["seed"] for t in (again.engine.finished if again.engine else [])
    }
    store.close()
