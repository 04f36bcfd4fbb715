"""The experiment harness's checkpoints (scripts/experiments/harness.py): a run stopped part-way
and resumed gives what one uninterrupted run gives; partial results say they are partial.

These drive ``Harness.cell`` in-process with cheap cells (the daemon-backed scripts are run with
``--max-cells`` / ``--resume`` in tests/test_experiments.py); no daemon is needed here.
"""

from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts" / "experiments"))

from harness import EXIT_OK, EXIT_PARTIAL, Harness, cell_seed, common_parser  # noqa: E402


def args(out: Path, *extra: str) -> Any:
    return common_parser("t").parse_args(["--out", str(out), *extra])


def experiment(out: Path, *extra: str, on_cell: Any = None) -> tuple[int, dict[str, Any], list[str]]:
    """A toy experiment of 5 cells whose data derive from the cell seed; (exit, doc, cells run)."""
    ran: list[str] = []
    with Harness("toy", args(out, *extra)) as h:
        cells = {}
        for i in range(5):
            name = f"a/{i}"

            def run(name: str = name) -> dict[str, Any]:
                ran.append(name)
                if on_cell:
                    on_cell(name)
                seed = cell_seed(h.seed, "toy", name)
                return {"seed": seed, "costs": [seed % 97 / 7.0, 0.1 * (seed % 13)]}

            data = h.cell(name, run)
            if data is not None:
                cells[name] = data
        total = sum(sum(c["costs"]) for c in cells.values())
        code = h.finish({"cells": cells, "total": total})
    return code, json.loads((out / "toy.json").read_text()), ran


def test_stopped_then_resumed_equals_uninterrupted(tmp_path: Path) -> None:
    code, whole, ran = experiment(tmp_path / "whole")
    assert code == EXIT_OK and len(ran) == 5
    assert whole["progress"]["complete"] and whole["progress"]["cells_done"] == 5

    part = tmp_path / "part"
    code, doc, ran = experiment(part, "--max-cells", "2")
    assert code == EXIT_PARTIAL and ran == ["a/0", "a/1"]
    p = doc["progress"]
    assert (p["complete"], p["cells_done"], p["cells_total"]) == (False, 2, 5)
    assert p["pending"] == ["a/2", "a/3", "a/4"] and "max-cells" in p["stopped"]
    assert set(doc["cells"]) == {"a/0", "a/1"}  # aggregated over what is done, nothing invented

    code, doc, ran = experiment(part, "--resume", "--max-cells", "2")
    assert code == EXIT_PARTIAL and ran == ["a/2", "a/3"]
    code, doc, ran = experiment(part, "--resume")
    assert code == EXIT_OK and ran == ["a/4"]
    assert doc["cells"] == whole["cells"] and doc["total"] == whole["total"]
    assert doc["progress"]["complete"] and doc["progress"]["cells_done"] == 5
    assert [s["cells_run"] for s in doc["sessions"]] == [2, 2, 1]
    # each session names the code that ran it (this checkout's commit, '+dirty' if edited)
    assert all(isinstance(s["code"], str) and len(s["code"]) >= 7 for s in doc["sessions"])
    assert doc["wall_s"] == pytest.approx(sum(s["wall_s"] for s in doc["sessions"]), abs=0.2)

    # a complete checkpoint resumes to the same result without running anything
    code, again, ran = experiment(part, "--resume")
    assert code == EXIT_OK and ran == [] and again["cells"] == whole["cells"]


def test_sigterm_finishes_the_running_cell_and_stops(tmp_path: Path) -> None:
    def term(name: str) -> None:
        if name == "a/1":
            os.kill(os.getpid(), signal.SIGTERM)

    before = signal.getsignal(signal.SIGTERM)
    code, doc, ran = experiment(tmp_path, on_cell=term)
    assert code == EXIT_PARTIAL and ran == ["a/0", "a/1"]
    assert doc["progress"]["cells_done"] == 2 and "SIGTERM" in doc["progress"]["stopped"]
    assert signal.getsignal(signal.SIGTERM) == before  # the harness puts the handler back
    code, doc, ran = experiment(tmp_path, "--resume")
    assert code == EXIT_OK and ran == ["a/2", "a/3", "a/4"]


def test_a_second_signal_aborts_the_running_cell_unrecorded(tmp_path: Path) -> None:
    def twice(name: str) -> None:
        if name == "a/1":
            os.kill(os.getpid(), signal.SIGINT)
            os.kill(os.getpid(), signal.SIGINT)

    code, doc, ran = experiment(tmp_path, on_cell=twice)
    assert code == EXIT_PARTIAL and ran == ["a/0", "a/1"]
    assert set(doc["cells"]) == {"a/0"} and doc["progress"]["pending"] == ["a/1", "a/2", "a/3", "a/4"]
    lines = [json.loads(x) for x in (tmp_path / "toy.cells.jsonl").read_text().splitlines()]
    assert [x["cell"] for x in lines if "cell" in x] == ["a/0"]
    code, doc, ran = experiment(tmp_path, "--resume")
    assert code == EXIT_OK and ran == ["a/1", "a/2", "a/3", "a/4"]


def test_a_checkpoint_is_never_silently_overwritten_or_mixed(tmp_path: Path) -> None:
    experiment(tmp_path, "--max-cells", "1")
    with pytest.raises(SystemExit, match="--resume to continue it or --fresh"):
        experiment(tmp_path)
    with pytest.raises(SystemExit, match=r"settings differ in seed \(checkpoint 0, now 5\)"):
        experiment(tmp_path, "--resume", "--seed", "5")
    code, doc, ran = experiment(tmp_path, "--fresh")
    assert code == EXIT_OK and len(ran) == 5 and len(doc["sessions"]) == 1


def test_until_ahead_runs_everything_and_a_bad_until_is_named(tmp_path: Path) -> None:
    # cheap cells end long before 23:59 (or, past it, before tomorrow's 23:59)
    code, _, ran = experiment(tmp_path / "a", "--until", "23:59")
    assert code == EXIT_OK and len(ran) == 5
    with pytest.raises(SystemExit, match="--until wants HH:MM"):
        experiment(tmp_path / "b", "--until", "25:00")


def test_report_aggregates_the_checkpoint_without_touching_it(tmp_path: Path) -> None:
    experiment(tmp_path, "--max-cells", "3")
    before = (tmp_path / "toy.cells.jsonl").read_bytes()
    code, doc, ran = experiment(tmp_path, "--report")
    assert code == EXIT_PARTIAL and ran == [] and set(doc["cells"]) == {"a/0", "a/1", "a/2"}
    assert doc["progress"]["cells_done"] == 3 and "--report" in doc["progress"]["stopped"]
    assert (tmp_path / "toy.cells.jsonl").read_bytes() == before
    code, doc, ran = experiment(tmp_path, "--resume")
    assert code == EXIT_OK and ran == ["a/3", "a/4"] and len(doc["sessions"]) == 2
