"""Compile options shared by every 1 kHz kernel of the simulator, set in one place.

Kernels are numba `njit` functions on plain float64 arrays and numpy records, cached on disk
(the first run compiles for a few tens of seconds; later runs load the cache). numba checks
a cached kernel only against its own file, not against the kernels it calls, so the cache
lives in a directory named after a hash of every kernel source file of `sim` (the files that
use `@kernel`): any change to a kernel compiles them all afresh. `nogil` lets the vehicle's
thread step while the ground station's threads run.
Set NUMBA_DISABLE_JIT=1 to run the kernels as plain Python: the reference the compiled path
is tested against (tests/sim/test_reference.py), and a way to step through them in a debugger.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeAlias

import numba
import numpy as np


def _cache_dir() -> str:
    root = Path(__file__).resolve().parent
    digest = hashlib.sha1()
    for path in sorted(root.rglob("*.py")):
        source = path.read_bytes()
        if b"@kernel" in source or b"@parallel_kernel" in source:
            digest.update(path.relative_to(root).as_posix().encode())
            digest.update(source)
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return str(base / "hummingbird-gcs" / f"numba-{digest.hexdigest()[:16]}")


def cache_ready() -> bool:
    """The 1 kHz loop, alone and batched, is in the disk cache: the simulator will load,
    not compile."""
    root = Path(numba.config.CACHE_DIR)  # type: ignore[attr-defined]
    return all(any(root.rglob(f"{name}-*.nbi")) for name in ("step.run_steps", "batch.run_batch"))


if "NUMBA_CACHE_DIR" not in os.environ:
    # numba's config module makes its settings at run time: the type checker cannot see them
    numba.config.CACHE_DIR = _cache_dir()  # type: ignore[attr-defined]


kernel = numba.njit(cache=True, nogil=True, fastmath=False, error_model="numpy")
"""Decorator for a compiled kernel: deterministic IEEE arithmetic, no GIL, disk cache."""

inline_kernel = numba.njit(
    cache=True, nogil=True, fastmath=False, error_model="numpy", inline="always"
)
"""The same, for a kernel that numba inlines where it is called, so that a loop that calls
it can be compiled to vector instructions (the physics' loop over a tile's vehicles)."""

parallel_kernel: Any = numba.njit(  # numba's types for parallel dispatchers are too narrow
    cache=True, nogil=True, fastmath=False, error_model="numpy", parallel=True
)
"""The same, for a kernel whose `numba.prange` loop is spread over the cores (each iteration
independent, so the result does not depend on the number of threads)."""


def entry_point(dispatcher: Any, *args: Any) -> Callable[..., Any]:
    """The compiled function that kernel `dispatcher` runs for arguments of the types of
    `args` (compiled, or loaded from the cache, now), to call directly: numba's dispatch
    types every argument at every call first (for the 1 kHz loop's arrays about 0.7 µs, a
    tenth of a single vehicle's 20 steps). It must be given arguments of those types only.
    The kernel itself under NUMBA_DISABLE_JIT=1."""
    if numba.config.DISABLE_JIT:  # type: ignore[attr-defined]
        return dispatcher
    return dispatcher.compile(tuple(dispatcher.typeof_pyval(a) for a in args))


def kernel_records(records: np.ndarray) -> np.ndarray:
    """A structured array as the kernels take it: plain when compiled (numba dispatches on
    it faster than on a record array), a record array (same memory) when NUMBA_DISABLE_JIT=1
    runs them as plain Python, so that its elements read fields as attributes as numba's
    records do."""
    if numba.config.DISABLE_JIT:  # type: ignore[attr-defined]
        return records.view(np.recarray)
    return records.view(np.ndarray)


Record: TypeAlias = Any
"""One element of a numpy structured array (a parameter set, the estimate, the controller's
state) that a kernel reads and writes by field name (`c.vel_sp`): numba types the fields,
the type checker cannot."""
