"""Compile every numba kernel of the 1 kHz path into its on-disk cache, ahead of the first start.

    python -m mios.warm            (``make warm``; ``make setup`` and the Docker build run it)

The kernels are compiled with ``cache=True``: numba writes the machine code next to each source
file (``mios/**/__pycache__/*.nbi|*.nbc``) when that directory is writable, else under
``NUMBA_CACHE_DIR`` (or ``~/.cache/numba``). A daemon whose cache is missing or stale still works:
it compiles at start (~20 s on a 2-core machine instead of ~1.5 s) and says so in its log.
"""

from __future__ import annotations

import os
import sys
import time

import numba


def cache_location() -> str:
    """Where the kernels' cache lives for this installation (for the log and the docs)."""
    user = os.environ.get("NUMBA_CACHE_DIR")
    if user:
        return user
    import mios.control.kernels as k

    here = os.path.join(os.path.dirname(k.__file__), "__pycache__")
    parent = os.path.dirname(here)
    if os.access(parent, os.W_OK):
        return os.path.join(os.path.dirname(os.path.dirname(k.__file__)), "**", "__pycache__")
    return os.path.join(os.path.expanduser("~"), ".cache", "numba")


def warm(scene: str = "insertion") -> float:
    """Build a simulated body and a core loop (which loads every kernel of the cycle and of the
    skill engine) and run a few cycles; returns the seconds it took."""
    from mios.body.mujoco_body import MujocoBody
    from mios.core.loop import CoreLoop
    from mios.skills.kernels import warm_up as warm_up_skill_kernels

    t0 = time.perf_counter()
    loop = CoreLoop(MujocoBody(scene), warm_ups=(warm_up_skill_kernels,))
    for _ in range(10):
        loop.step()
    warm_planner()
    return time.perf_counter() - t0


def warm_planner() -> None:
    """The assembly planner's kernels (``mios-plan``): the compiled search and the bound kernel the
    Python engine calls."""
    from mios.planning import generators, parse_problem, plan

    problem = parse_problem(generators.binary(1))
    plan(problem)
    plan(problem, engine="python")  # the Python engine's own bound kernel (mios-plan --engine python)


def main() -> int:
    took = warm()
    print(f"numba kernels ready in {took:.1f} s (numba {numba.__version__}); cache: {cache_location()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
