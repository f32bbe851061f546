"""The one place that configures numba for the package.

``FORMFLIGHT_CACHE_DIR`` (or numba's own ``NUMBA_CACHE_DIR``) moves the compiled
cache, e.g. when the package is installed read-only; by default numba keeps it
beside the sources or, where they are not writable, in the user's cache folder.
"""

from __future__ import annotations

import os
import time

if "FORMFLIGHT_CACHE_DIR" in os.environ and "NUMBA_CACHE_DIR" not in os.environ:
    os.environ["NUMBA_CACHE_DIR"] = os.environ["FORMFLIGHT_CACHE_DIR"]

import numba  # noqa: E402
import numba.core.event  # noqa: E402

#: Options of every compiled function. error_model="numpy": a division by zero gives inf/nan
#: (which the divergence scan reports with time, vehicle and state) instead of raising inside
#: the kernel. fastmath="contract" only: fused multiply-adds (round-off of one ulp per
#: operation); no reassociation, no approximate functions, no NaN/inf assumptions.
OPTIONS = {"cache": True, "nogil": True, "error_model": "numpy", "fastmath": {"contract"}}
jit = numba.njit(**OPTIONS)


def jit_parallel(fn):
    """Compile the batch driver: threads over runs (``prange``), cached on disk."""
    return numba.njit(parallel=True, **OPTIONS)(fn)

#: The three large per-stage pieces of the kernel (time cache, controller update, derivative):
#: inlined in numba's IR, so their many array arguments cost no call. Measured: nothing
#: inlined 0.93M vehicle-steps/s on the batch; these inlined 2.0M with a 7.8 s compile;
#: every helper inlined 2.0M but 8.9 s (each inlining deep-copies the callee's IR, nested
#: callees again at every level). Small helpers are plain compiled calls, which LLVM
#: inlines itself: moving eight of them out of IR inlining took about 15% off the compile
#: with no change in speed (docs/performance.md).
jit_inline = numba.njit(inline="always", **OPTIONS)


class CompileNotice(numba.core.event.Listener):
    """Say, once per compilation, that the simulation kernel is being compiled, and how long it took.

    Listens to numba's ``"numba:compile"`` events, which numba broadcasts only when a function
    is not in its cache; the helpers compiled inside the kernel's compilation stay silent.
    ``echo`` takes one line (the CLI passes a writer to stderr).
    """

    DRIVERS = ("run_one", "run_batch")

    def __init__(self, echo) -> None:
        self.echo = echo
        self.current = None
        self.t0 = 0.0

    @staticmethod
    def _dispatcher(event):
        return event.data.get("dispatcher") if isinstance(event.data, dict) else None

    def _is_driver(self, dispatcher) -> bool:
        fn = getattr(dispatcher, "py_func", None)
        return getattr(fn, "__module__", None) == "formflight.kernel" and getattr(fn, "__name__", None) in self.DRIVERS

    def on_start(self, event) -> None:
        d = self._dispatcher(event)
        if self.current is None and self._is_driver(d):
            self.current = d
            self.t0 = time.perf_counter()
            self.echo(f"formflight: compiling the simulation kernel ({self.current.py_func.__name__}) into numba's "
                      "cache: once per install or update, 10-30 s on a 2-core machine ...")

    def on_end(self, event) -> None:
        if self.current is not None and self._dispatcher(event) is self.current:
            self.echo(f"formflight: kernel compiled in {time.perf_counter() - self.t0:.1f} s (cached from now on)")
            self.current = None


def announce_compilation(echo):
    """Context manager: report kernel compilations through ``echo`` while it is active."""
    return numba.core.event.install_listener("numba:compile", CompileNotice(echo))
