"""The one place that configures numba for the package.

``FORMFLIGHT_CACHE_DIR`` (or numba's own ``NUMBA_CACHE_DIR``) moves the compiled
cache, e.g. when the package is installed read-only; by default numba keeps it
beside the sources or, where they are not writable, in the user's cache folder.
"""

from __future__ import annotations

import os

if "FORMFLIGHT_CACHE_DIR" in os.environ and "NUMBA_CACHE_DIR" not in os.environ:
    os.environ["NUMBA_CACHE_DIR"] = os.environ["FORMFLIGHT_CACHE_DIR"]

import numba  # noqa: E402

#: Scalar helpers: compiled once, cached on disk, inlined by LLVM into the kernel.
FASTMATH = {"contract", "arcp", "nsz", "afn"}  # measured harmless to 1e-11 (speed-notes); not "reassoc", "nnan", "ninf"
#: error_model="numpy": a division by zero gives inf/nan (which the divergence scan catches)
#: instead of a Python exception; without it every division carries a zero test (measured:
#: 2.4 -> 1.5 us per vehicle-step).
OPTIONS = {"cache": True, "nogil": True, "error_model": "numpy", "fastmath": {"contract"}}
jit = numba.njit(**OPTIONS)


def jit_parallel(fn):
    """Compile the batch driver: threads over runs (``prange``), cached on disk."""
    return numba.njit(parallel=True, **OPTIONS)(fn)

#: Small helpers that take arrays: inlined in numba's IR, so the array arguments cost no
#: reference counting at the call (measured: a 6-channel disturbance lookup 280 -> ? ns).
jit_inline = numba.njit(inline="always", **OPTIONS)
