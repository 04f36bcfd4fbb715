"""``mios-learn run`` as a user runs it: a subprocess against real daemons (fast mode, loopback).

The learner killed with SIGKILL mid-experiment and started again with the same arguments
finishes with exactly N trials, keeps the trials it had, and prints the summary JSON last; bad
problem files and options exit with status 2 and a message naming the field.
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

from services.learning.fleet import Fleet
from services.learning.store import open_store

ROOT = Path(__file__).resolve().parent.parent
PROBLEM = ROOT / "config" / "problems" / "insertion.toml"
SUMMARY_KEYS = {
    "experiment", "algorithm", "seed", "trials", "successes", "best_cost", "best_parameters",
    "wall_s", "trials_per_s", "agents",
}  # fmt: skip


def learn(*args: str, timeout: float = 900.0) -> subprocess.CompletedProcess[str]:
    # generous: a loaded machine simulates slowly (each run is seconds of robot time)
    return subprocess.run(
        [sys.executable, "-m", "services.learning.cli", *args],
        capture_output=True, text=True, timeout=timeout, cwd=ROOT,
    )  # fmt: skip


@pytest.fixture(scope="module")
def fleet(tmp_path_factory: pytest.TempPathFactory) -> Any:
    with Fleet(2, tmp_path_factory.mktemp("fleet")) as f:
        yield f


@pytest.mark.timeout(1500)  # a few minutes idle; the physics runs slower on a loaded machine
def test_learner_killed_mid_run_resumes_to_exactly_n_trials(fleet: Fleet, tmp_path: Path) -> None:
    db = str(tmp_path / "learn.sqlite")
    out = tmp_path / "out"
    args = ["run", str(PROBLEM), "--agents", ",".join(fleet.urls), "--trials", "12", "--seed", "7",
            "--population", "4", "--db", db, "--out", str(out), "--prior", "none",
            "--validation-seeds", "2", "--validation-top-k", "1", "--validation-shrink", "none"]  # fmt: skip
    proc = subprocess.Popen(
        [sys.executable, "-m", "services.learning.cli", *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
    )  # fmt: skip
    assert proc.stdout is not None
    seen: list[str] = []
    deadline = time.monotonic() + 600
    while len(seen) < 5 and time.monotonic() < deadline:
        line = proc.stdout.readline()
        assert line, proc.stderr.read() if proc.stderr else ""
        if line.startswith("trial "):
            seen.append(line)
    proc.kill()  # SIGKILL: no chance to save anything more
    proc.wait(10)
    assert len(seen) == 5
    store = open_store(db)
    key = "insert_cylinder:cmaes:7"
    before = {t["id"]: t for t in store.trials(key) if t["status"] == "done"}
    assert len(before) >= 5
    exp = store.get("experiments", key)
    assert exp is not None and exp["state"] == "running"  # it never got to say otherwise
    store.close()

    again = learn(*args)
    assert again.returncode == 0, again.stderr
    lines = again.stdout.strip().splitlines()
    summary = json.loads(lines[-1])
    assert summary["trials"] == 12 and summary["state"] == "finished"
    # only the missing trials ran again: one progress line per new trial
    assert len([x for x in lines if x.startswith("trial ")]) == 12 - len(before)
    rows = [json.loads(x) for x in (out / "trials.jsonl").read_text().splitlines()]
    assert [r["trial"] for r in rows] == list(range(12))
    for r in rows:  # trials finished before the kill are kept as they were
        if r["trial"] in before:
            assert r["parameters"] == before[r["trial"]]["parameters"]
            assert r["cost"] == before[r["trial"]]["cost"]
    assert json.loads((out / "summary.json").read_text()) == summary
    assert (out / "learning_curve.png").stat().st_size > 5000
    # the validation stage: defaults and one candidate on 2 fresh seeds each, in validation.jsonl only
    runs = [json.loads(x) for x in (out / "validation.jsonl").read_text().splitlines()]
    assert sorted(r["run"] for r in runs) == list(range(4))
    assert {r["label"] for r in runs} >= {"defaults"} and len({r["seed"] for r in runs}) == 2
    assert not {r["seed"] for r in runs} & {r["seed"] for r in rows}, "validation seeds are fresh"
    assert summary["defaults_validation"]["n"] == 2 and summary["validation"]["n"] == 2
    assert summary["best_source"] in ("learned", "defaults")
    assert len([x for x in lines if x.startswith("validation ")]) == 4
    assert [x for x in lines if x.startswith("recommended: ")]

    # a finished experiment run again only reports it
    third = learn(*args)
    assert third.returncode == 0, third.stderr
    assert not [x for x in third.stdout.splitlines() if x.startswith("trial ")]
    assert json.loads(third.stdout.strip().splitlines()[-1])["trials"] == 12


@pytest.mark.timeout(900)
def test_summary_json_shape(fleet: Fleet, tmp_path: Path) -> None:
    r = learn("run", str(PROBLEM), "--agents", ",".join(fleet.urls), "--trials", "4", "--algorithm",
              "random", "--db", str(tmp_path / "l.sqlite"), "--prior", "none", "--validation-seeds", "1",
              "--validation-top-k", "1")  # fmt: skip
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    assert set(summary) >= SUMMARY_KEYS
    assert summary["experiment"] == "insert_cylinder" and summary["algorithm"] == "random"
    assert summary["seed"] == 0 and summary["trials"] == 4 and summary["agents"] == fleet.urls
    assert 0 <= summary["successes"] <= 4
    assert summary["wall_s"] > 0 and summary["trials_per_s"] > 0
    assert summary["best_source"] in ("learned", "defaults")
    for k in ("validation", "defaults_validation"):
        assert set(summary[k]) == {"n", "successes", "success_rate", "ci95", "mean_time", "mean_cost"}
    assert len(summary["success_per_episode"]) == 1 and summary["verdict_mismatch"] >= 0
    if summary["best_source"] == "learned":
        assert isinstance(summary["best_cost"], float)
        assert summary["best_parameters"]["K_insert"][:2] == [2000.0, 2000.0]  # fixed components
    else:
        assert summary["best_parameters"] == {}


BAD = [
    ("trials = 0", "problem.trials"),
    ("t_max = -1.0", "problem.t_max"),
    ('algorithm = "nelder"', "problem.algorithm"),
    ("colour = 3", "problem.colour"),
]


@pytest.mark.parametrize(("line", "field"), BAD)
def test_bad_problem_files_exit_2_naming_the_field(tmp_path: Path, line: str, field: str) -> None:
    key = line.split(" =")[0]
    text = "\n".join(x for x in PROBLEM.read_text().splitlines() if not x.startswith(f"{key} ="))
    text = text.replace("[problem]\n", f"[problem]\n{line}\n", 1)
    p = tmp_path / "bad.toml"
    p.write_text(text)
    r = learn("run", str(p), "--agents", "ws://127.0.0.1:1", "--db", str(tmp_path / "l.sqlite"))
    assert r.returncode == 2
    assert field in r.stderr and r.stdout == ""


def test_bad_domain_and_options_exit_2(fleet: Fleet, tmp_path: Path) -> None:
    text = PROBLEM.read_text().replace("f_push_N = [0.0, 10.0]", "f_push_N = [0.0, 99.0]")
    p = tmp_path / "wide.toml"
    p.write_text(text)
    r = learn("run", str(p), "--agents", fleet.urls[0], "--db", str(tmp_path / "l.sqlite"))
    assert r.returncode == 2 and "problem.domain.f_push_N" in r.stderr, r.stderr
    p.write_text(PROBLEM.read_text().replace('Container = "hole"', 'Bottle = "hole"'))
    r = learn("run", str(p), "--agents", fleet.urls[0], "--db", str(tmp_path / "l.sqlite"))
    assert r.returncode == 2 and "problem.objects.Bottle" in r.stderr, r.stderr
    r = learn("run", str(PROBLEM), "--agents", "http://x", "--db", str(tmp_path / "l.sqlite"))
    assert r.returncode == 2 and "agents" in r.stderr and "ws://HOST:PORT" in r.stderr
    for bad in ("1.5", "0.5,x"):
        r = learn("run", str(PROBLEM), "--agents", fleet.urls[0], "--validation-shrink", bad)
        assert r.returncode == 2 and "validation_shrink" in r.stderr and "(0, 1)" in r.stderr, r.stderr
    r = learn("run", str(tmp_path / "missing.toml"), "--agents", fleet.urls[0])
    assert r.returncode == 2 and "missing.toml" in r.stderr


def test_unreachable_agents_exit_1(tmp_path: Path) -> None:
    r = learn("run", str(PROBLEM), "--agents", "ws://127.0.0.1:9", "--db", str(tmp_path / "l.sqlite"))
    assert r.returncode == 1 and "no agent reachable" in r.stderr, r.stderr


def test_console_script_is_installed() -> None:
    exe = Path(sys.executable).with_name("mios-learn")
    assert exe.exists() and os.access(exe, os.X_OK)
    r = subprocess.run([str(exe), "run", "--help"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and "--agents" in r.stdout and "--prior" in r.stdout
