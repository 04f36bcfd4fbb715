"""Calling the 1 kHz path's compiled kernels without numba's per-call type dispatch.

A call of a numba dispatcher first works out the numba type of every argument (``typeof``, ~40 ns
an argument) to pick the compiled overload; the cycle's kernels take 6–22 arguments each, so this
dispatch alone cost ~5 µs of a ~55 µs insertion cycle (measured: 3.2 → 2.2 µs for the 22-argument
safety stage 1). :func:`entry` picks the overload once, for the types of the buffers an owner
will always pass, and returns its machine-code entry point, which only unboxes the arguments.

The contract (what the dispatcher would otherwise check on every call): every later call passes
arguments of exactly the numba types of the ones given here — the owner's own preallocated
buffers (float64, same shape rank, same layout) and plain scalars of the same kind. The entry
point does not check array layouts: a strided view where a contiguous array was bound would be
read as contiguous. So bind only buffers that the owner allocates once and never rebinds (the
percept's and the command's arrays, views of MuJoCo's and Pinocchio's data); tests compare every
bound kernel with its dispatcher on the same inputs. Two switches in the environment, read at
import: ``MIOS_KERNEL_DISPATCH=1`` turns it off (every call goes through the dispatcher again);
``MIOS_KERNEL_CHECK=1`` checks the contract on every call (the numba type of each argument
against the bound one; a TypeError names the kernel and the argument) — slow, for tests.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import numba

# the compile options of every kernel module (one place: the on-disk cache is keyed on them)
JIT_OPTIONS: dict[str, Any] = {"cache": True, "nogil": True, "fastmath": False, "error_model": "numpy"}

DISPATCH_ALWAYS = os.environ.get("MIOS_KERNEL_DISPATCH", "") == "1"
CHECK_TYPES = os.environ.get("MIOS_KERNEL_CHECK", "") == "1"


def entry(kernel: Any, *args: Any) -> Callable[..., Any]:
    """``kernel``'s compiled entry point for the numba types of ``args`` (compiled, or loaded from
    numba's on-disk cache, now); the dispatcher itself where there is none (numba's JIT disabled,
    or ``MIOS_KERNEL_DISPATCH=1``)."""
    if DISPATCH_ALWAYS or not hasattr(kernel, "overloads"):
        return kernel  # type: ignore[no-any-return]
    sig = tuple(numba.typeof(a) for a in args)
    if sig not in kernel.overloads:
        kernel.compile(sig)
    fast = kernel.overloads[sig].entry_point
    if CHECK_TYPES:
        return _checked(kernel, sig, fast)
    return fast  # type: ignore[no-any-return]


def _checked(kernel: Any, sig: tuple[Any, ...], fast: Callable[..., Any]) -> Callable[..., Any]:
    name = getattr(kernel, "__name__", repr(kernel))

    def call(*args: Any) -> Any:
        if len(args) != len(sig):
            raise TypeError(f"{name}: bound for {len(sig)} arguments, called with {len(args)}")
        for i, (a, t) in enumerate(zip(args, sig, strict=True)):
            got = numba.typeof(a)
            # a Python int where a float was bound unboxes exactly (as the dispatcher converts)
            if got != t and not (isinstance(t, numba.types.Float) and isinstance(got, numba.types.Integer)):
                raise TypeError(f"{name}: argument {i} is {got}, the entry point was bound for {t}")
        return fast(*args)

    return call
