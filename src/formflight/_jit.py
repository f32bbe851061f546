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

#: Options of every compiled function. error_model="numpy": a division by zero gives inf/nan
#: (which the divergence scan reports with time, vehicle and state) instead of raising inside
#: the kernel. fastmath="contract" only: fused multiply-adds (round-off of one ulp per
#: operation); no reassociation, no approximate functions, no NaN/inf assumptions.
OPTIONS = {"cache": True, "nogil": True, "error_model": "numpy", "fastmath": {"contract"}}
jit = numba.njit(**OPTIONS)


def jit_parallel(fn):
    """Compile the batch driver: threads over runs (``prange``), cached on disk."""
    return numba.njit(parallel=True, **OPTIONS)(fn)

#: The per-stage pieces of the kernel (time cache, controller update, derivative, state scan,
#: the drift of (5)): inlined in numba's IR, so their many array arguments cost no call.
#: Measured: nothing inlined 0.93M vehicle-steps/s on the batch; these inlined 2.0M with a
#: 7.8 s compile; every helper inlined 2.0M but 8.9 s (each inlining copies the callee's IR).
jit_inline = numba.njit(inline="always", **OPTIONS)
