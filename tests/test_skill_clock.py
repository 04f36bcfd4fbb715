"""A skill's clock counts control periods from its start (``Skill.clock``), so the same trial is
bit-for-bit the same whatever the robot's absolute time: before, the difference of two large
float times carried their magnitude's rounding, and the contacts of an insertion amplified it to
~6e-5 rad at the task's end between runs that differed only in how long the robot had run."""

from __future__ import annotations

import numpy as np

from mios.skills.registry import default_registry
from mios.tasks.examples import ExampleRunner
from mios.types import Percept


def test_the_same_trial_is_bit_identical_at_any_robot_time() -> None:
    ex = ExampleRunner(default_registry())
    finals, offsets, durations = [], [], []
    for pause_periods in (0, 2733, 700_001):
        loop = ex.loop("insertion")
        body = loop.body
        body.reset(seed=3)
        body._time_offset += pause_periods * body.dt_s  # as if the robot had run that much longer
        body._tick += pause_periods
        run = ex.run("insertion", 3)
        assert run.success
        finals.append(body.data.qpos.copy())
        offsets.append(body._time_offset)
        durations.append(run.result.duration_s)
    assert len(set(offsets)) == 3  # three different absolute times …
    for q in finals[1:]:
        np.testing.assert_array_equal(q, finals[0])  # … one trajectory, bit for bit
    assert durations[0] == durations[1] == durations[2]


def test_clock_counts_periods_from_the_first_cycle() -> None:
    goal = np.eye(4)
    goal[:3, 3] = (0.5, 0.1, 0.3)
    skill = default_registry().create("move", {"Goal": goal})
    p = Percept()
    p.time_s, p.tick = 1.0e6 + 0.123, 10**9
    assert skill.clock(p) == 0.0
    p.time_s, p.tick = p.time_s + 0.25, p.tick + 250
    assert skill.clock(p) == 250 * 0.001
