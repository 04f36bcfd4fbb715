"""The kernels' dispatch-free entry points (mios.jit): same results as numba's dispatcher, and
every call of the 1 kHz path passes the types its entry point was bound for."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

from mios.jit import entry

ROOT = Path(__file__).resolve().parents[1]


@numba.njit(cache=False)
def _axpy(a: float, x: np.ndarray, y: np.ndarray, flag: bool) -> int:
    for i in range(x.shape[0]):
        y[i] += a * x[i]
    return 1 if flag else 0


def test_entry_point_computes_what_the_dispatcher_computes() -> None:
    rng = np.random.default_rng(3)
    x, y1 = rng.normal(size=7), rng.normal(size=7)
    y2 = y1.copy()
    fast = entry(_axpy, 0.5, x, y2, True)
    assert fast is not _axpy  # a compiled entry point, not the dispatcher
    assert _axpy(0.25, x, y1, False) == fast(0.25, x, y2, False) == 0
    np.testing.assert_array_equal(y1, y2)
    with pytest.raises(TypeError):  # a float32 buffer cannot be unboxed as the bound float64
        fast(0.25, x.astype(np.float32), y2, False)


# one run of every library skill's example, in a subprocess with the given environment: the
# final joint state of each, bit for bit (repr of the floats)
_RUN = """
import json
from mios.tasks.examples import ExampleRunner
from mios.skills.registry import default_registry
reg = default_registry()
ex = ExampleRunner(reg)
out = {}
# contact and force control, a grasp (gripper moves), a joint-space motion, a mechanism
for name in ("insertion", "grab", "extraction", "joint_move", "press_mechanism"):
    r = ex.run(name, 1)
    loop = ex.last_loop
    qpos = [repr(float(v)) for v in loop.body.data.qpos]
    out[name] = [str(r.success), str(loop.cycles), str(loop.fault), *qpos]
print(json.dumps(out))
"""


def _run(env_extra: dict[str, str]) -> dict[str, list[str]]:
    env = dict(os.environ, PYTHONPATH=str(ROOT), **env_extra)
    res = subprocess.run(
        [sys.executable, "-c", _RUN], capture_output=True, text=True, env=env, cwd=ROOT, timeout=900
    )
    assert res.returncode == 0, res.stderr[-3000:]
    return json.loads(res.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def test_every_bound_call_passes_its_bound_types_and_changes_nothing() -> None:
    checked = _run({"MIOS_KERNEL_CHECK": "1"})  # a type mismatch raises in the run
    dispatched = _run({"MIOS_KERNEL_DISPATCH": "1"})
    assert len(checked) == 5
    assert all(v[2] == "None" for v in checked.values()), checked  # no cycle failed (a TypeError would)
    assert checked == dispatched  # the entry points compute bit for bit what the dispatcher does


def test_a_percept_keeps_its_own_contiguous_arrays_so_bound_kernels_read_them_right() -> None:
    from mios.control.cartesian import CartesianImpedance
    from mios.control.command import Command
    from mios.errors import ValidationError
    from mios.types import Percept

    rng = np.random.default_rng(7)
    J = rng.normal(size=(7, 6)).T  # a transposed (Fortran-ordered) Jacobian, as users compute one
    M = rng.normal(size=(7, 7))
    fields = {"J": J, "M": M @ M.T + 7 * np.eye(7), "dq": rng.normal(size=14)[::2], "q": rng.normal(size=7)}
    given = Percept(**fields)
    copied = Percept(**{k: np.ascontiguousarray(v) for k, v in fields.items()})
    assert given.J.flags["C_CONTIGUOUS"] and given.J is not J
    np.testing.assert_array_equal(given.J, J)
    c = Command()
    c.hold(copied)
    c.O_T_EE_d[:3, 3] += 0.01  # a set-point 1 cm away: the controller's output depends on J, M, dq
    taus = []
    for p in (given, copied):
        ctrl = CartesianImpedance()
        ctrl.initialize(p)
        taus.append(ctrl.step(p, c).copy())
    np.testing.assert_array_equal(taus[0], taus[1])
    assert np.abs(taus[0]).max() > 0
    with pytest.raises(ValidationError, match="J"):
        Percept(J=np.zeros((7, 6)))
